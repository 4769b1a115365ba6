"""The statistics, text report and figures of a campaign table (one row per finished run).

A *group* is the set of runs of one controller configuration (``label``) under one condition
(``scenario`` and ``grid`` values). :func:`summarize` sorts the groups by scenario, condition
values (in ``grid`` order) and label: numbers, then strings, then missing values.

- MSE (``mse_x``, ``mse_y``, ``mse_psi``): over the *finite* values of the ok runs (failed runs
  count in ``runs`` only): ``numpy.mean``, ``numpy.median``, ``p95 = numpy.percentile(.., 95)``.
- CI: percentile bootstrap over the runs of one group: the ``n`` values are resampled with
  replacement ``resamples`` times (a matrix of indices from ``numpy.random.default_rng(seed)``,
  shared by the statistics of an axis); the interval is the ``(1 - level) / 2`` and
  ``(1 + level) / 2`` percentiles of the statistic over the resamples; NaN for ``n < 2``.
- ``fallback_rate``: total ``fallbacks`` / total ``steps_done`` of the ok runs (NaN without steps).
- Over every run, ok or failed, NaN ignored: ``worst_box_excess`` and ``worst_contraction_margin``
  (maxima; the margin is None when all are NaN, e.g. backstepping, which has no (12e)),
  ``violations`` (sum: zero in a correct library; reported, never asserted), ``step_time_s``
  (``median``: the median over runs of each run's median step time; ``run_p95_median``: the
  median over runs of each run's 95th percentile; ``max``: the longest step of any run; the
  per-step times themselves are not kept, so a pooled percentile is not available).

Non-finite floats stay float NaN (:func:`lmpc_cvx.io.dumps` writes ``"NaN"``); None marks a value
that does not exist; statistics without values are NaN. The layout is :data:`REPORT_SCHEMA`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import as_count
from ..errors import InvalidArgumentError
from ..io import NON_FINITE, check_output_dir

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

REPORT_SCHEMA = "lmpc-cvx/campaign-report/1"
AXES = ("x", "y", "psi")
_FIGURE_COLUMNS = ("scenario", "label", "status", "mse_x", "mse_y", "mse_psi")
_COLUMNS = (*_FIGURE_COLUMNS, *"controller backend fallbacks steps_done max_box_excess violations".split())
_COLUMNS += ("max_contraction_margin", "step_time_median_s", "step_time_p95_s", "step_time_max_s")
_HEADER = ("scenario", "condition", "label", "ok/runs", "mse x", "mse y", "mse psi", "fallback", "viol", "step us")
_CHUNK = 1 << 22  # resampled values held in memory at once


def p95(values: Any, axis: int | None = None) -> Any:
    """The 95th percentile, ``numpy.percentile(values, 95, axis=axis)``: a statistic for :func:`bootstrap_ci`.

    Parameters
    ----------
    values : array_like
        The values.
    axis : int or None
        The axis along which the percentile is taken (None: the flattened array).

    Returns
    -------
    float or ndarray
        The percentile (an array when ``axis`` is given).
    """
    return np.percentile(values, 95, axis=axis)


_STATS: dict[str, Callable[..., Any]] = {"mean": np.mean, "median": np.median, "p95": p95}
_TIMES = (("median", "median", np.median), ("run_p95_median", "p95", np.median), ("max", "max", np.max))


def bootstrap_ci(
    values: Any, statistic: Callable[..., Any], *, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic`` over the finite ``values``.

    Parameters
    ----------
    values : array_like
        The sample (NaN and infinite values are dropped).
    statistic : callable
        ``np.mean``, ``np.median``, :func:`p95` or any function of an array; it is called
        as ``statistic(matrix, axis=1)`` on a matrix of resamples, else row by row.
    level : float
        The confidence level, in ``(0, 1)``.
    resamples : int
        The number of bootstrap resamples (>= 1).
    seed : int
        Seed of the :func:`numpy.random.default_rng` that draws the resamples (>= 0).

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(nan, nan)`` for fewer than 2 finite values.
    """
    return _bootstrap(_finite(values), (statistic,), *_options(level, resamples, seed))[0]


def summarize(
    table: pd.DataFrame, grid: Sequence[str], *, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> dict[str, Any]:
    """The report object of a campaign table: one entry per (scenario, condition, label).

    Parameters
    ----------
    table : pandas.DataFrame
        The campaign table, one row per run (the columns of the campaign contract).
    grid : sequence of str
        The names of the condition columns (may be empty).
    level : float
        The confidence level of the bootstrap intervals, in ``(0, 1)``.
    resamples : int
        The number of bootstrap resamples (>= 1).
    seed : int
        The bootstrap seed (>= 0); every group and axis uses it.

    Returns
    -------
    dict
        ``{"schema", "runs", "failed", "level", "groups"}``, JSON-serializable; the module's
        documentation describes the statistics of each group.
    """
    names = _check_table(table, grid, _COLUMNS)
    options = _options(level, resamples, seed)
    groups = [_group(g, key, names, *options) for key, g in _groups(table, names)]
    failed = int(len(table) - np.count_nonzero(_ok(table)))
    return {"schema": REPORT_SCHEMA, "runs": len(table), "failed": failed, "level": options[0], "groups": groups}


def format_report(report: Mapping[str, Any]) -> str:
    """A text table of a report, one line per group, for the terminal.

    Parameters
    ----------
    report : mapping
        A report of :func:`summarize` (or the same object read back from its JSON file).

    Returns
    -------
    str
        A title line, a header and one line per group: scenario, condition, label, ok/runs,
        mean MSE ``[CI]`` for x, y and psi, fallback rate, violations, median step time in µs.
    """
    level = _num(report.get("level"))
    head = f"{report.get('schema')}: {report.get('runs')} runs, {report.get('failed')} failed"
    head += f"; MSE mean [{level:.0%} bootstrap CI]" if math.isfinite(level) else ""
    rows: list[tuple[str, ...]] = [_HEADER]
    for g in report.get("groups", []):
        rate, step = _num(g.get("fallback_rate")), _num((g.get("step_time_s") or {}).get("median")) * 1e6
        text: tuple[str, ...] = (str(g.get("scenario")), _condition(g.get("condition") or {}), str(g.get("label")))
        text += (f"{g.get('ok')}/{g.get('runs')}", *(_mean_ci((g.get("mse") or {}).get(a) or {}) for a in AXES))
        text += (f"{rate:.2%}" if math.isfinite(rate) else "-", str(g.get("violations")))
        rows.append((*text, f"{step:.0f}" if math.isfinite(step) else "-"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in rows]
    return "\n".join([head, *(line.rstrip() for line in lines), _LEGEND]) + "\n"


#: what the columns of :func:`format_report` that are not self-explanatory count
_LEGEND = (
    "fallback: the share of steps whose thrust came from the auxiliary law; viol: the steps whose applied "
    "thrust left the box or broke (12e) (zero for the LMPC and the NMPC; the unsaturated backstepping law "
    "may leave the box); step us: the median over runs of each run's median step time"
)


def write_figures(
    table: pd.DataFrame, grid: Sequence[str], out_dir: str | Path, *, level: float = 0.95, seed: int = 0
) -> list[Path]:
    """PNG figures of a campaign table (needs matplotlib), written atomically into ``out_dir``.

    Per scenario (in file names, characters other than letters, digits, ``.``, ``_``, ``-`` become ``_``):

    - ``mse_vs_hydro_error_{scenario}.png`` (if ``"hydro_error"`` is in ``grid``): per axis, mean
      MSE (log scale) versus ``hydro_error`` per label (and other grid values), CI of the mean as a band;
    - ``boxplots_{scenario}.png``: box plots of each MSE (log scale) of the ok runs per condition
      and label (the tick shows ok/runs);

    then ``success_rate.png``: the share of ok runs per condition (bars) and label. Failed runs are
    left out of the MSE figures; a group without an ok run has an empty box and no point.

    Parameters
    ----------
    table : pandas.DataFrame
        The campaign table, one row per run.
    grid : sequence of str
        The names of the condition columns (may be empty).
    out_dir : str or Path
        The output directory (created if missing).
    level : float
        The confidence level of the bands, in ``(0, 1)`` (2000 resamples).
    seed : int
        The bootstrap seed (>= 0).

    Returns
    -------
    list of Path
        The files written, in the order above.
    """
    from ..plots import _pyplot, _save

    names = _check_table(table, grid, _FIGURE_COLUMNS)
    level, _, seed = _options(level, 2000, seed)
    directory = check_output_dir(out_dir)
    plt = _pyplot()
    groups = [(key, _ok(g), _mse(g)) for key, g in _groups(table, names)]
    labels = sorted({key[-1] for key, _, _ in groups}, key=_order)
    color = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    written: list[Path] = []
    for sc in sorted({key[0] for key, _, _ in groups}, key=_order):
        mine = [group for group in groups if group[0][0] == sc]
        if "hydro_error" in names:
            fig = _mse_versus_hydro_error(plt, mine, names, color, level, seed)
            written.append(_save(fig, directory / f"mse_vs_hydro_error_{_safe(sc)}.png"))
        written.append(_save(_boxplots(plt, mine, names, color), directory / f"boxplots_{_safe(sc)}.png"))
    conditions = sorted({key[:-1] for key, _, _ in groups}, key=lambda c: tuple(map(_order, c)))
    fig, ax = plt.subplots(figsize=(min(40.0, max(6.4, 2.0 + 0.25 * len(groups))), 4.8))
    width = 0.8 / max(1, len(labels))
    for j, label in enumerate(labels):
        at = [(conditions.index(key[:-1]), np.count_nonzero(ok) / ok.size) for key, ok, _ in groups if key[-1] == label]
        xs = [c - 0.4 + (j + 0.5) * width for c, _ in at]
        ax.bar(xs, [r for _, r in at], width, color=color[label], label=str(label))
    ax.set_xticks(np.arange(len(conditions)))
    ax.set_xticklabels([f"{c[0]}\n{_condition(dict(zip(names, c[1:])))}" for c in conditions], rotation=30, ha="right")
    ax.set(ylim=(0.0, 1.05), ylabel="success rate")
    ax.grid(True, axis="y", alpha=0.3)
    if labels:
        ax.legend(fontsize=8)
    written.append(_save(fig, directory / "success_rate.png"))
    return written


def _mse_versus_hydro_error(plt: Any, groups: list[Any], names: list[str], color: dict, level: float, seed: int) -> Any:
    """Mean MSE versus hydro_error per (label, other grid values) of one scenario, with CI bands."""
    h, others = names.index("hydro_error"), [n for n in names if n != "hydro_error"]
    series: dict[tuple[Any, str], list[tuple[float, dict[str, np.ndarray]]]] = {}
    for key, _, mse in groups:
        rest = [f"{n}={_show(v)}" for n, v in zip(others, key[1:-1][:h] + key[1:-1][h + 1 :])]
        series.setdefault((key[-1], ", ".join([str(key[-1]), *rest])), []).append((_num(key[1 + h]), mse))
    fig, axes = plt.subplots(1, len(AXES), figsize=(12.8, 4.2), squeeze=False)
    for ax, axis in zip(axes[0], AXES):
        for (label, name), points in series.items():
            points.sort(key=lambda p: p[0])
            xs = np.array([x for x, _ in points])
            mean = np.array([_point(np.mean, m[axis]) for _, m in points])
            lo, hi = np.array([bootstrap_ci(m[axis], np.mean, level=level, seed=seed) for _, m in points]).T
            ax.plot(xs, mean, marker="o", lw=1.2, color=color[label], label=name)
            ax.fill_between(xs, lo, hi, color=color[label], alpha=0.2, lw=0)
            if xs.size == 1 and np.isfinite(lo[0]):  # a single condition: the band has no width
                ax.vlines(xs, lo, hi, color=color[label], lw=3, alpha=0.4)
        if any(np.any(m[axis] > 0) for _, _, m in groups):
            ax.set_yscale("log")
        ax.set(xlabel="hydro_error", ylabel=f"MSE {axis}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{groups[0][0][0]}: mean MSE, {level:.0%} bootstrap CI", fontsize=10)
    return fig


def _boxplots(plt: Any, groups: list[Any], names: list[str], color: dict) -> Any:
    """Box plots of the MSE of the ok runs per condition and label of one scenario, one panel per axis."""
    fig, axes = plt.subplots(len(AXES), 1, figsize=(min(40.0, max(6.4, 2.0 + 0.5 * len(groups))), 9.0), sharex=True)
    for ax, axis in zip(axes, AXES):
        boxes = ax.boxplot([mse[axis] for _, _, mse in groups], patch_artist=True, medianprops={"color": "black"})
        for patch, (key, _, _) in zip(boxes["boxes"], groups):
            patch.set(facecolor=color[key[-1]], alpha=0.5)
        if any(np.any(mse[axis] > 0) for _, _, mse in groups):
            ax.set_yscale("log")
        ax.set_ylabel(f"MSE {axis}")
        ax.grid(True, which="both", alpha=0.3)
    ticks = [f"{_condition(dict(zip(names, k[1:-1])))}\n{k[-1]} ({ok.sum()}/{ok.size})" for k, ok, _ in groups]
    axes[-1].set_xticks(np.arange(1, len(groups) + 1))
    axes[-1].set_xticklabels(ticks, rotation=60, ha="right", fontsize=7)
    fig.suptitle(f"{groups[0][0][0]}: MSE of the ok runs per condition and label", fontsize=10)
    return fig


def _check_table(table: Any, grid: Any, columns: Sequence[str]) -> list[str]:
    names = [] if isinstance(grid, str) else list(grid)
    bad = isinstance(grid, str) or not all(isinstance(n, str) for n in names) or len(set(names)) != len(names)
    if bad or {"scenario", "label"} & set(names):
        raise InvalidArgumentError(f"grid must be distinct condition columns (not scenario/label), got {grid!r}")
    if missing := [c for c in (*columns, *names) if c not in table.columns]:
        raise InvalidArgumentError(f"the campaign table lacks the columns {missing}")
    return names


def _options(level: Any, resamples: Any, seed: Any) -> tuple[float, int, int]:
    if isinstance(level, bool) or not isinstance(level, (int, float, np.number)) or not 0 < float(level) < 1:
        raise InvalidArgumentError(f"level must be a number in (0, 1), got {level!r}")
    return float(level), as_count("resamples", resamples), as_count("seed", seed, minimum=0)


def _bootstrap(
    v: np.ndarray, statistics: Sequence[Callable[..., Any]], level: float, resamples: int, seed: int
) -> list[tuple[float, float]]:
    """One interval per statistic, all from the same resamples of ``v`` (finite values)."""
    if v.size < 2:
        return [(math.nan, math.nan) for _ in statistics]
    rng = np.random.default_rng(seed)
    out, rows = np.empty((len(statistics), resamples)), max(1, _CHUNK // v.size)  # rows resampled at once
    for start in range(0, resamples, rows):
        stop = min(resamples, start + rows)
        sample = v[rng.integers(0, v.size, size=(stop - start, v.size))]
        for k, statistic in enumerate(statistics):
            try:
                out[k, start:stop] = statistic(sample, axis=1)
            except TypeError:  # a statistic without ``axis``
                out[k, start:stop] = np.apply_along_axis(statistic, 1, sample)
    alpha = 100.0 * (1.0 - level) / 2.0
    return [(float(lo), float(hi)) for lo, hi in np.percentile(out, [alpha, 100.0 - alpha], axis=1).T]


def _groups(table: Any, names: list[str]) -> list[tuple[tuple[Any, ...], Any]]:
    """(key, rows) per (scenario, *grid, label), keys as Python values, in report order."""
    by = table.groupby(["scenario", *names, "label"], dropna=False, sort=False)
    return sorted(((tuple(map(_plain, key)), g) for key, g in by), key=lambda item: tuple(map(_order, item[0])))


def _group(g: Any, key: tuple[Any, ...], names: list[str], level: float, resamples: int, seed: int) -> dict[str, Any]:
    ok, mse = _ok(g), dict[str, dict[str, Any]]()
    for axis, v in _mse(g).items():
        cis = _bootstrap(v, list(_STATS.values()), level, resamples, seed)
        mse[axis] = {n: _point(f, v) for n, f in _STATS.items()} | {f"{n}_ci": list(c) for n, c in zip(_STATS, cis)}
    margin = _point(np.max, _present(g, "max_contraction_margin"))
    steps = float(np.nansum(_floats(g, "steps_done")[ok]))
    return {
        "scenario": key[0],
        "condition": dict(zip(names, key[1:-1])),
        "label": key[-1],
        "controller": _plain(g["controller"].iloc[0]),
        "backend": None if _missing(backend := _plain(g["backend"].iloc[0])) else backend,
        "runs": len(g),
        "ok": int(np.count_nonzero(ok)),
        "success_rate": float(np.count_nonzero(ok) / len(g)),
        "mse": mse,
        "fallback_rate": float(np.nansum(_floats(g, "fallbacks")[ok]) / steps) if steps > 0 else math.nan,
        "worst_box_excess": _point(np.max, _present(g, "max_box_excess")),
        "worst_contraction_margin": None if math.isnan(margin) else margin,
        "violations": int(np.nansum(_floats(g, "violations"))),
        "step_time_s": {k: _point(f, _present(g, f"step_time_{col}_s")) for k, col, f in _TIMES},
    }


def _ok(table: Any) -> np.ndarray:
    return np.asarray(table["status"].to_numpy() == "ok", dtype=bool)


def _floats(table: Any, column: str) -> np.ndarray:
    return np.asarray(table[column].to_numpy(dtype=float, na_value=np.nan), dtype=float)


def _mse(g: Any) -> dict[str, np.ndarray]:
    return {axis: _finite(_floats(g, f"mse_{axis}")[_ok(g)]) for axis in AXES}


def _present(table: Any, column: str) -> np.ndarray:
    return (v := _floats(table, column))[~np.isnan(v)]


def _finite(values: Any) -> np.ndarray:
    return (v := np.asarray(values, dtype=float).ravel())[np.isfinite(v)]


def _point(statistic: Callable[..., Any], v: np.ndarray) -> float:
    return float(statistic(v)) if v.size else math.nan


def _missing(value: Any) -> bool:
    try:
        return value is None or bool(value != value)  # None or NaN
    except (TypeError, ValueError):  # pandas.NA
        return True


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return None if _missing(value) and not isinstance(value, float) else value  # None, pandas.NA; NaN stays


def _order(value: Any) -> tuple[int, float, str]:
    if _missing(value):  # numbers, then strings, then missing values
        return (2, 0.0, "")
    return (0, float(value), "") if isinstance(value, (bool, int, float, np.number)) else (1, 0.0, str(value))


def _num(value: Any) -> float:
    """A float of a report (also as read back from JSON: ``"NaN"``, ...); NaN for None."""
    return NON_FINITE.get(value, math.nan) if isinstance(value, str) else math.nan if value is None else float(value)


def _show(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _condition(condition: Mapping[str, Any]) -> str:
    return ",".join(f"{k}={_show(v)}" for k, v in condition.items()) or "-"


def _mean_ci(stats: Mapping[str, Any]) -> str:
    mean, (lo, hi) = _num(stats.get("mean")), [_num(b) for b in stats.get("mean_ci") or [None, None]]
    text = f"{mean:.3g}" if math.isfinite(mean) else "-"
    return f"{text} [{lo:.3g}, {hi:.3g}]" if math.isfinite(mean + lo + hi) else text


def _safe(name: Any) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)) or "_"
