"""The benchmark over horizons as markdown: step time per contender and N, the targets per N.

A ``bench --horizons`` file (schema bench/9 on) holds one entry of ``scenarios`` per scenario and
horizon. :func:`horizon_table` writes, per scenario, the median step of every contender at
every horizon, the fastest native LMPC's ratios to the NMPCs and the targets at each horizon;
``lmpc-cvx bench-table FILE --readme README.md`` puts it between :data:`START` and :data:`END`
(:func:`lmpc_cvx.experiments.benchtable.update_readme`).
"""

from __future__ import annotations

from typing import Any

from .summary import backend_label, ipopt_entry

START = "<!-- horizon-table:start -->"
END = "<!-- horizon-table:end -->"


def is_horizon_sweep(data: dict[str, Any]) -> bool:
    """Whether a benchmark object ran some scenario at several horizons.

    Parameters
    ----------
    data : dict
        A benchmark object (any readable schema).

    Returns
    -------
    bool
        True when two entries of ``scenarios`` have the same scenario and different horizons.
    """
    seen: dict[str, set[Any]] = {}
    for run in data.get("scenarios", []):
        seen.setdefault(run["scenario"], set()).add(run.get("horizon"))
    return any(len(h) > 1 for h in seen.values())


def _own_steps(name: str) -> int | None:
    """The named scenario's own number of steps (None for a scenario this version does not know)."""
    from ..errors import UnknownNameError
    from ..scenarios import scenario

    try:
        return scenario(name).steps
    except UnknownNameError:
        return None


def ratio(value: float) -> str:
    """A target's ratio as text: two decimals, or two significant digits below 0.01 (0 stays 0.00).

    Parameters
    ----------
    value : float
        The ratio.

    Returns
    -------
    str
        ``"1.04"``, ``"3.2e-12"``.
    """
    return f"{value:.2f}" if value == 0 or abs(value) >= 0.01 else f"{value:.1e}"


def _us(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e6:.0f}"


def _rows(runs: list[dict[str, Any]]) -> dict[tuple[str, str], dict[int, dict[str, Any]]]:
    """Per contender (controller, label), its entry at each horizon, in the order first seen."""
    rows: dict[tuple[str, str], dict[int, dict[str, Any]]] = {}
    for run in runs:
        for e in run["controllers"]:
            label = backend_label(e, run["controllers"])  # with the form when a backend runs in two
            rows.setdefault((e["controller"], label), {})[int(run["horizon"])] = e
    return rows


def _cell(e: dict[str, Any] | None, forms: set[Any]) -> str:
    """A median step [us], with the form's initial when the contender's form changes with N."""
    if e is None:
        return "-"
    form = e.get("form")
    return _us(e["step_time_s"]["median"]) + (f" ({form[0]})" if form and len(forms) > 1 else "")


def _scenario_table(name: str, runs: list[dict[str, Any]]) -> list[str]:
    """One scenario's table: a row per contender, a column per horizon, then the ratios of the fastest."""
    hs = [int(run["horizon"]) for run in runs]
    head = "| controller | backend | " + " | ".join(f"N = {h}" for h in hs) + " |"
    out = [f"**{name}** ({runs[0]['steps']} steps), median step in microseconds", "", head]
    out.append("|---|---|" + "---|" * len(hs))
    for (controller, label), by_n in _rows(runs).items():
        forms = {e.get("form") for e in by_n.values()}
        out.append(f"| {controller} | {label} | " + " | ".join(_cell(by_n.get(h), forms) for h in hs) + " |")
    fastest: list[str] = []
    vs_ipopt: list[str] = []
    vs_fatrop: list[str] = []
    for run in runs:
        natives = [
            e for e in run["controllers"] if e["controller"] == "lmpc" and not str(e["backend"]).startswith("cvxpy-")
        ]
        best = min(natives, key=lambda e: e["step_time_s"]["median"]) if natives else None
        ipopt = ipopt_entry(run["controllers"])
        fatrop = next(
            (e for e in run["controllers"] if e["controller"] == "nmpc" and e.get("method") == "fatrop"), None
        )
        fastest.append(
            f"{_us(best['step_time_s']['median'])} ({backend_label(best, run['controllers'])})" if best else "-"
        )
        for col, nlp in ((vs_ipopt, ipopt), (vs_fatrop, fatrop)):
            ratio = nlp["step_time_s"]["median"] / best["step_time_s"]["median"] if best and nlp else None
            col.append(f"{ratio:.1f}x" if ratio else "-")
    out.append("| **fastest native LMPC** | | " + " | ".join(fastest) + " |")
    out.append("| its speed-up over IPOPT | | " + " | ".join(vs_ipopt) + " |")
    out.append("| its speed-up over fatrop | | " + " | ".join(vs_fatrop) + " |")
    out.append("")
    return out


def _kind(t: dict[str, Any], runs: list[dict[str, Any]]) -> str:
    """A target's text with its backend in parentheses dropped: the same target at every N alike."""
    text = str(t["target"])
    for run in runs:
        for e in run["controllers"]:
            label = backend_label(e, run["controllers"])
            text = text.replace(f"fastest native LMPC ({label})", "fastest native LMPC")
    return text


def _targets(data: dict[str, Any], name: str, runs: list[dict[str, Any]]) -> list[str]:
    """The scenario's targets, a row per kind, the ratio and verdict at each horizon."""
    hs = [int(run["horizon"]) for run in runs]
    kinds: dict[str, dict[int, dict[str, Any]]] = {}
    required: dict[str, str] = {}
    for t in data["targets"]:
        if t["scenario"] == name and t.get("horizon") is not None:
            kind = _kind(t, runs)
            kinds.setdefault(kind, {})[int(t["horizon"])] = t
            required[kind] = t["required"]
    out = ["| target | required | " + " | ".join(f"N = {h}" for h in hs) + " |", "|---|---|" + "---|" * len(hs)]
    for kind, by_n in kinds.items():
        cells = [f"{ratio(by_n[h]['ratio'])} {'met' if by_n[h]['met'] else 'MISSED'}" if h in by_n else "-" for h in hs]
        out.append(f"| {kind} | {required[kind]} | " + " | ".join(cells) + " |")
    out.append("")
    for t in data["targets"]:
        if t["scenario"] == name and "horizon" in t and t["horizon"] is None:
            verdict = "met" if t["met"] else "MISSED"
            out += [
                f"Across the horizons: {t['target']}: {ratio(t['ratio'])} (required {t['required']}), {verdict}.",
                "",
            ]
    return out


def horizon_table(data: dict[str, Any]) -> str:
    """The markdown of a benchmark over horizons: per scenario, the steps and the targets per N.

    Parameters
    ----------
    data : dict
        The object of :func:`~lmpc_cvx.experiments.bench.bench` with ``horizons`` (bench/9 on).

    Returns
    -------
    str
        A paragraph naming the machine and the command; per scenario a table of every
        contender's median step at each horizon (``(c)``/``(s)``: the form, where it changes
        with N), the fastest native LMPC and its speed-ups over IPOPT and fatrop; a table of
        the targets at each horizon; how many targets were met.
    """
    m = data["machine"]
    hs = data.get("horizons") or sorted({run.get("horizon") for run in data["scenarios"]})
    names = list(dict.fromkeys(run["scenario"] for run in data["scenarios"]))
    steps = {run["steps"] for run in data["scenarios"]}
    own = {_own_steps(name) for name in names}
    options = f" --steps {steps.pop()}" if len(steps) == 1 and steps != own else ""
    entries = [e for run in data["scenarios"] for e in run["controllers"]]
    backends = list(dict.fromkeys(str(e["backend"]) for e in entries if e["controller"] == "lmpc"))
    options += f" --backends {','.join(backends)}" if backends else ""
    options += "" if any(e["controller"] == "nmpc" for e in entries) else " --no-nmpc"
    out = [
        f"Measured by `lmpc-cvx bench --scenario {','.join(names)} --horizons {','.join(map(str, hs))}"
        f"{options} --rounds {data.get('rounds')}` on {m.get('cpus')} CPUs "
        f"({m.get('processor') or 'unknown processor'}, {m.get('platform')}, Python {m.get('python')}): "
        "every contender at every horizon, the closed loops of "
        "each horizon in turns; medians per step after the first, over every round, in microseconds. "
        + (
            'Each LMPC backend runs in the form `form="auto"` gives it at that N '
            "((c) condensed, (s) sparse, marked where it changes with N)."
            if not data.get("forms")
            else f"Each LMPC backend runs in each of the forms {', '.join(data['forms'])} it takes."
        ),
        "",
    ]
    if data.get("forms"):
        out[0] = out[0].replace("` on", f" --forms {','.join(data['forms'])}` on", 1)
    hpipm = str((m.get("versions") or {}).get("hpipm") or "")
    if "hpipm" in backends and ";" in hpipm:  # not CasADi's own libraries: which ones
        out[0] += f" HPIPM's library: {hpipm.split(';', 1)[1].strip()}."
    for name in names:
        runs = [run for run in data["scenarios"] if run["scenario"] == name]
        out += _scenario_table(name, runs)
        out += _targets(data, name, runs)
    met = sum(bool(t["met"]) for t in data["targets"])
    out.append(f"Targets met: {met} of {len(data['targets'])}.")
    return "\n".join(out)
