"""Reproduce the paper: Cases I and II, nominal and disturbed, backstepping vs LMPC.

Writes, under the output directory:

- ``<scenario>-<controller>.json``: each closed-loop run (:class:`SimulationResult` schema);
- ``fig02_case1_plane.png`` .. ``fig11_case2_disturbed_states.png``: Figs. 2-11;
- ``tables.json`` (schema :data:`TABLES_SCHEMA`) and ``tables.md``: Tables I and II,
  computed next to the values the paper prints.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BackendUnavailableError, LmpcError
from ..factory import run_scenario
from ..io import check_output_dir, check_output_path, write_atomic, write_json_atomic
from ..scenarios import PAPER_SCENARIOS, PAPER_TABLES, Scenario, scenario
from ..sim import SimulationResult
from ..thrust import ThrustBox

TABLES_SCHEMA = "lmpc-cvx/tables/1"
AXES = ("x", "y", "psi")
UNITS = {"x": "m^2", "y": "m^2", "psi": "rad^2"}
TABLE_NUMBER = {"paper-case1-disturbed": "I", "paper-case2-disturbed": "II"}


def default_backend() -> str:
    """The first installed backend in the registry's preference order."""
    import solvers

    names = solvers.available_backends()
    if not names:
        raise BackendUnavailableError('no QP backend is installed: pip install "lmpc-cvx[all]"')
    return names[0]


def improvement(baseline: float, value: float) -> float:
    """Relative improvement over the baseline in percent, as the paper's tables print it.

    Parameters
    ----------
    baseline : float
        The baseline's value (backstepping's MSE).
    value : float
        The compared value (the LMPC's MSE).

    Returns
    -------
    float
        ``100 (baseline - value) / baseline``.
    """
    return 100.0 * (baseline - value) / baseline


def progress_factory(enabled: bool) -> Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None]:
    """A maker of progress bars: ``make(description, total)`` returns a wrapper of a step iterator.

    Parameters
    ----------
    enabled : bool
        Whether to show bars (tqdm on stderr); ``False`` makes every wrapper ``None``.

    Returns
    -------
    callable
        ``make(desc, total) -> wrapper or None``, for the ``progress`` argument of
        :func:`~lmpc_cvx.simulate`.
    """

    def make(desc: str, total: int) -> Callable[[Iterable[int]], Iterable[int]] | None:
        if not enabled:
            return None
        from tqdm import tqdm

        # no bar where stderr is not a terminal (a log file, a pipe): tqdm's disable=None
        return lambda it: tqdm(
            it, total=total, desc=desc, leave=False, file=sys.stderr, dynamic_ncols=True, disable=None
        )

    return make


def run_all(
    scenarios: Iterable[str],
    controllers: dict[str, dict[str, Any]],
    *,
    steps: int | None = None,
    progress: bool = True,
) -> dict[str, dict[str, SimulationResult]]:
    """Run every controller (name -> options) on every scenario.

    Parameters
    ----------
    scenarios : iterable of str
        Scenario names.
    controllers : dict of str to dict
        Controller name -> its options.
    steps : int or None
        Number of steps of every run (default: each scenario's).
    progress : bool
        Show progress bars.

    Returns
    -------
    dict
        Scenario -> controller -> :class:`SimulationResult`.
    """
    make_bar = progress_factory(progress)
    out: dict[str, dict[str, SimulationResult]] = {}
    for name in scenarios:
        sc = scenario(name)
        out[name] = {}
        for ctrl, options in controllers.items():
            n = sc.steps if steps is None else steps
            out[name][ctrl] = run_scenario(sc, ctrl, steps=n, progress=make_bar(f"{name} {ctrl}", n), **options)
    return out


def tables(results: dict[str, dict[str, SimulationResult]], backend: str | None) -> dict[str, Any]:
    """Tables I-II (and the nominal runs' MSE) as a JSON-ready object.

    Parameters
    ----------
    results : dict
        Scenario -> controller -> :class:`SimulationResult`, as :func:`run_all` returns.
    backend : str or None
        The LMPC's backend, recorded in the object.

    Returns
    -------
    dict
        The object of schema :data:`TABLES_SCHEMA`.
    """
    data: dict[str, Any] = {"schema": TABLES_SCHEMA, "backend": backend, "scenarios": {}}
    for name, runs in results.items():
        rows = []
        paper = PAPER_TABLES.get(name, {})
        for axis in AXES:
            row: dict[str, Any] = {"axis": axis, "unit": UNITS[axis]}
            for ctrl, res in runs.items():
                row[ctrl] = res.mse[axis]
            if "backstepping" in runs and "lmpc" in runs:
                row["improvement_pct"] = improvement(runs["backstepping"].mse[axis], runs["lmpc"].mse[axis])
            if paper:
                row["paper"] = {
                    "backstepping": paper["backstepping"][axis],
                    "lmpc": paper["lmpc"][axis],
                    "improvement_pct": improvement(paper["backstepping"][axis], paper["lmpc"][axis]),
                }
            rows.append(row)
        data["scenarios"][name] = {
            "table": TABLE_NUMBER.get(name),
            "steps": next(iter(runs.values())).steps,
            "rows": rows,
            "controllers": {
                ctrl: {
                    "backend": res.backend,
                    "mse": res.mse,
                    "max_abs_thrust": res.max_abs_thrust,
                    "fallbacks": res.fallbacks,
                    "step_time_s": {
                        "median": float(np.median(res.step_times())),
                        "max": float(np.max(res.step_times())),
                    },
                }
                for ctrl, res in runs.items()
            },
        }
    return data


def format_tables(data: dict[str, Any], *, markdown: bool = False) -> str:
    """The tables as text (a screen table, or Markdown).

    Parameters
    ----------
    data : dict
        The object of :func:`tables`.
    markdown : bool
        Markdown tables instead of aligned text.

    Returns
    -------
    str
        The text.
    """
    lines: list[str] = []
    for name, entry in data["scenarios"].items():
        controllers = list(entry["controllers"])
        number = entry["table"]
        title = f"Table {number}: MSE with disturbances" if number else "MSE"
        title += f" - {name} ({entry['steps']} steps)"
        cols = [*controllers, "improvement"]
        has_paper = "paper" in entry["rows"][0]
        if has_paper:
            cols += ["paper BSC", "paper LMPC", "paper impr."]
        header = ["MSE", *cols]
        body = []
        for row in entry["rows"]:
            cells = [f"{row['axis']} [{row['unit']}]"]
            cells += [f"{row[c]:.4f}" for c in controllers]
            cells.append(f"{row['improvement_pct']:.1f} %" if "improvement_pct" in row else "")
            if has_paper:
                p = row["paper"]
                cells += [f"{p['backstepping']:.4f}", f"{p['lmpc']:.4f}", f"{p['improvement_pct']:.1f} %"]
            body.append(cells)
        if markdown:
            lines.append(f"### {title}\n")
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "---|" * len(header))
            lines += ["| " + " | ".join(cells) + " |" for cells in body]
        else:
            widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(header)]
            lines.append(title)
            lines.append("  ".join(h.rjust(w) for h, w in zip(header, widths)))
            lines += ["  ".join(c.rjust(w) for c, w in zip(cells, widths)) for cells in body]
        lines.append("")
    return "\n".join(lines)


def _figure_files(name: str) -> list[tuple[str, int, str]]:
    """``(kind, figure number, file name)`` of the figures of scenario ``name``."""
    sc: Scenario = scenario(name)
    if not sc.figures:  # a scenario the paper has no figure of: named after the scenario
        return [(kind, 0, f"{name}_{kind}.png") for kind in ("plane", "states", "thrusts")]
    case = "case2" if "case2" in name else "case1"
    tag = case + ("_disturbed" if name.endswith("disturbed") else "")
    fig_plane, fig_states, *rest = sc.figures
    files = [
        ("plane", fig_plane, f"fig{fig_plane:02d}_{tag}_plane.png"),
        ("states", fig_states, f"fig{fig_states:02d}_{tag}_states.png"),
    ]
    files += [("thrusts", fig, f"fig{fig:02d}_{tag}_thrusts.png") for fig in rest]
    return files


def write_figures(results: dict[str, dict[str, SimulationResult]], out: Path) -> list[Path]:
    """Figs. 2-11 as PNG files.

    Parameters
    ----------
    results : dict
        Scenario -> controller -> :class:`SimulationResult`.
    out : Path
        The output directory.

    Returns
    -------
    list of Path
        The files written.
    """
    from ..plots import plot_plane, plot_states, plot_thrusts

    paths: list[Path] = []
    for name, runs in results.items():
        sc: Scenario = scenario(name)
        label = sc.description
        for kind, fig, filename in _figure_files(name):
            title = f"Fig. {fig}. {label}" if fig else f"{name}: {label}"
            if kind == "plane":
                paths.append(plot_plane(runs, out / filename, title))
            elif kind == "states":
                paths.append(plot_states(runs, out / filename, title))
            else:
                paths.append(plot_thrusts(runs, out / filename, title, ThrustBox.of_model(sc.model)))
    return paths


def _check_outputs(out_dir: Path, names: list[str], controllers: Iterable[str], figures: bool) -> None:
    """Refuse, before any run, an output directory or file that could not be written."""
    check_output_dir(out_dir)
    files = [f"{name}-{ctrl}.json" for name in names for ctrl in controllers] + ["tables.json", "tables.md"]
    if figures:
        files += [filename for name in names for _, _, filename in _figure_files(name)]
    for filename in files:
        check_output_path(out_dir / filename)


def reproduce(
    out: str | Path = "results",
    *,
    backend: str | None = None,
    progress: bool = True,
    nmpc: bool = False,
    figures: bool = True,
    scenarios: Iterable[str] | None = None,
    steps: int | None = None,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the paper's scenarios, write runs, figures and tables; return the tables object.

    Every argument and every output file is checked before the first run.

    Parameters
    ----------
    out : str or Path
        The output directory (created if missing).
    backend : str or None
        The LMPC's QP backend (default: :func:`default_backend`).
    progress : bool
        Show progress bars.
    nmpc : bool
        Include the nonlinear MPC reference (needs CasADi).
    figures : bool
        Draw Figs. 2-11 (needs matplotlib).
    scenarios : iterable of str or None
        The scenarios (default: all of them).
    steps : int or None
        Number of steps of every run (default: each scenario's).
    echo : callable
        Where the tables are printed.

    Returns
    -------
    dict
        The tables object (schema :data:`TABLES_SCHEMA`).

    Raises
    ------
    lmpc_cvx.errors.OutputFileError
        If ``out`` or a file in it cannot be written (``out`` is a regular file, ...).
    """
    import importlib.util

    from .checks import check_backends, check_nmpc_available, check_steps

    out_dir = Path(out)
    backend = backend or default_backend()
    check_backends([backend])
    steps = check_steps(steps)
    if nmpc:
        check_nmpc_available()
    if figures and importlib.util.find_spec("matplotlib") is None:
        raise LmpcError('figures need matplotlib: pip install "lmpc-cvx[plots]" (or leave the figures out)')
    controllers: dict[str, dict[str, Any]] = {"backstepping": {}, "lmpc": {"backend": backend}}
    if nmpc:
        controllers["nmpc"] = {}
    names = list(scenarios) if scenarios is not None else list(PAPER_SCENARIOS)
    for name in names:
        scenario(name)  # an unknown name fails here, before any run
    _check_outputs(out_dir, names, controllers, figures)
    start = time.perf_counter()
    results = run_all(names, controllers, steps=steps, progress=progress)
    for name, runs in results.items():
        for ctrl, res in runs.items():
            res.to_json(out_dir / f"{name}-{ctrl}.json")
    data = tables(results, backend)
    data["wall_time_s"] = time.perf_counter() - start
    write_json_atomic(out_dir / "tables.json", data)
    write_atomic(out_dir / "tables.md", format_tables(data, markdown=True))
    if figures:
        data["figures"] = [p.name for p in write_figures(results, out_dir)]
        write_json_atomic(out_dir / "tables.json", data)
    echo(f"LMPC backend: {backend}")
    echo(format_tables(data))
    echo(f"wrote {out_dir}/tables.json, tables.md, {len(data.get('figures', []))} figures and the runs' JSON")
    return data
