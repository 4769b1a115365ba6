"""The figure of a benchmark over horizons: step time against N per contender, log-log.

``lmpc-cvx bench --horizons 5,10,20,50,100 --plot FILE`` draws it from the benchmark object:
one panel per scenario, one line per contender (its median step after the first, at every
horizon it ran), both axes logarithmic, with a dotted line of slope 1 (time proportional to N)
for reading the growth. Needs matplotlib (``pip install "lmpc-cvx[plots]"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import LmpcError
from .summary import backend_label

#: how each kind of contender's line is drawn (keyword arguments of ``Axes.plot``); an LMPC's
#: points are marked by form (:data:`_FORM_MARKERS`), the others' by kind
_KINDS: dict[str, dict[str, Any]] = {
    "backstepping": {"color": "black", "linestyle": ":", "marker": "."},
    "lmpc": {"linestyle": "-"},
    "nmpc": {"linestyle": "--", "marker": "D"},
    "nmpc-sqp": {"linestyle": "--", "marker": "^", "color": "0.55"},
    "lmpc-sqp": {"linestyle": "-.", "marker": "v", "color": "darkgoldenrod"},
}
#: the NMPC's lines in shades of grey, apart from the LMPC's colours (by method; others: mid grey)
_METHOD_COLORS = {"ipopt": "black", "fatrop": "0.35", "sqpmethod": "0.55"}
#: the marker of an LMPC's point by its QP form (hollow squares: sparse)
_FORM_MARKERS: dict[str, dict[str, Any]] = {
    "condensed": {"marker": "o"},
    "sparse": {"marker": "s", "markerfacecolor": "white"},
}


def check_plotting() -> None:
    """Raise before a benchmark whose figure could not be drawn (matplotlib missing).

    Raises
    ------
    LmpcError
        Naming the pip extra.
    """
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        raise LmpcError('--plot needs matplotlib: pip install "lmpc-cvx[plots]"')


#: a contender's points: ``(N, median step [s], form or None)``
Points = list[tuple[int, float, Any]]


def _series(data: dict[str, Any]) -> dict[str, dict[str, Points]]:
    """Per scenario, per contender label: its points, in the order run."""
    out: dict[str, dict[str, Points]] = {}
    for run in data["scenarios"]:
        horizon = run.get("horizon")
        if horizon is None:
            continue
        lines = out.setdefault(run["scenario"], {})
        for e in run["controllers"]:
            label = f"{e['controller']} {backend_label(e, run['controllers'])}".replace(" -", "")
            point = (int(horizon), float(e["step_time_s"]["median"]), e.get("form"))
            lines.setdefault(label, []).append(point)
    return out


def _draw(ax: Any, lines: dict[str, Points]) -> None:
    """Every contender's line on ``ax`` (times in microseconds), an LMPC's points marked by form."""
    from matplotlib import colormaps

    palette = colormaps["tab20"]  # the dark hues first, then the light ones
    # one colour per backend (its two forms alike, the sparse one dashed)
    backends = list(dict.fromkeys(label.split(" ")[1] for label in lines if label.startswith("lmpc ")))
    hues = [(2 * i) % 20 + (2 * i) // 20 for i in range(20)]
    for label, points in lines.items():
        points = sorted(points)
        kind = label.split(" ")[0]
        style = dict(_KINDS.get(kind, {}))
        if kind == "lmpc":
            style["color"] = palette(hues[backends.index(label.split(" ")[1]) % 20])
            style["linestyle"] = "--" if label.endswith(" sparse") else "-"
        elif kind == "nmpc":
            style["color"] = _METHOD_COLORS.get(label.split(" ")[-1], "0.5")
        ns, ts = [n for n, _, _ in points], [t * 1e6 for _, t, _ in points]
        (line,) = ax.plot(ns, ts, label=label, lw=1.2, ms=4, **style)
        if kind == "lmpc":
            for form, marker in _FORM_MARKERS.items():
                picked = [(n, t * 1e6) for n, t, f in points if f == form]
                if picked:
                    ax.plot(*zip(*picked), linestyle="none", ms=5, color=line.get_color(), **marker)
    for form, marker in _FORM_MARKERS.items():  # the legend of the markers
        ax.plot([], [], linestyle="none", color="grey", label=f"LMPC, {form} form", **marker)


def plot_horizons(data: dict[str, Any], path: str | Path) -> Path:
    """Draw the step time against N per contender (log-log) and write it as PNG.

    Parameters
    ----------
    data : dict
        The object of :func:`~lmpc_cvx.experiments.bench.bench` (bench/9 on, with horizons).
    path : str or Path
        The PNG file.

    Returns
    -------
    Path
        The file, written atomically.

    Raises
    ------
    LmpcError
        Without matplotlib, or when no scenario ran at two horizons or more.
    """
    from ..plots import _figure, _save

    series = {name: lines for name, lines in _series(data).items() if any(len(p) > 1 for p in lines.values())}
    if not series:
        raise LmpcError("the step-time figure needs a scenario run at two horizons or more (bench --horizons)")
    from matplotlib.ticker import NullFormatter

    fig = _figure(figsize=(7.0 * len(series), 7.2), layout="constrained")
    axes = fig.subplots(1, len(series), squeeze=False)[0]
    for ax, (name, lines) in zip(axes, series.items()):
        times = [t for p in lines.values() for _, t, _ in p]
        low, high = min(times), max(times)
        _draw(ax, lines)
        ns = sorted({n for p in lines.values() for n, _, _ in p})
        lmpc = [t for label, p in lines.items() if label.startswith("lmpc ") for n, t, _ in p if n == ns[0]]
        start = min(lmpc) if lmpc else low
        ref = [start * 1e6 * n / ns[0] for n in ns]  # slope 1 from the fastest LMPC step at the shortest N
        ax.plot(ns, ref, color="grey", lw=0.8, linestyle=(0, (1, 3)), label="proportional to N")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(low * 1e6 / 1.5, high * 1e6 * 1.5)
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("horizon N")
        ax.set_ylabel("median step time [us]")
        ax.set_title(f"{name}, {data.get('rounds', '?')} rounds", fontsize=10)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.legend(fontsize=7, ncols=3, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    return _save(fig, path)
