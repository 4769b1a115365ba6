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

from .factory import run_scenario
from .scenarios import PAPER_TABLES, Scenario, scenario, scenario_names
from .simulation import SimulationResult, write_json_atomic

TABLES_SCHEMA = "lmpc-cvx/tables/1"
AXES = ("x", "y", "psi")
UNITS = {"x": "m^2", "y": "m^2", "psi": "rad^2"}
TABLE_NUMBER = {"paper-case1-disturbed": "I", "paper-case2-disturbed": "II"}


def default_backend() -> str:
    """The first installed backend in the registry's preference order."""
    import solvers

    names = solvers.available_backends()
    if not names:
        raise RuntimeError('no QP backend is installed: pip install "lmpc-cvx[all]"')
    return names[0]


def improvement(baseline: float, value: float) -> float:
    """Relative improvement over the baseline in percent, as the paper's tables print it."""
    return 100.0 * (baseline - value) / baseline


def _progress_factory(enabled: bool) -> Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None]:
    def make(desc: str, total: int) -> Callable[[Iterable[int]], Iterable[int]] | None:
        if not enabled:
            return None
        from tqdm import tqdm

        return lambda it: tqdm(it, total=total, desc=desc, leave=False, file=sys.stderr, dynamic_ncols=True)

    return make


def run_all(
    scenarios: Iterable[str],
    controllers: dict[str, dict[str, Any]],
    *,
    steps: int | None = None,
    progress: bool = True,
) -> dict[str, dict[str, SimulationResult]]:
    """Run every controller (name -> options) on every scenario."""
    make_bar = _progress_factory(progress)
    out: dict[str, dict[str, SimulationResult]] = {}
    for name in scenarios:
        sc = scenario(name)
        out[name] = {}
        for ctrl, options in controllers.items():
            n = sc.steps if steps is None else steps
            out[name][ctrl] = run_scenario(sc, ctrl, steps=n, progress=make_bar(f"{name} {ctrl}", n), **options)
    return out


def tables(results: dict[str, dict[str, SimulationResult]], backend: str | None) -> dict[str, Any]:
    """Tables I-II (and the nominal runs' MSE) as a JSON-ready object."""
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
    """The tables as text (a screen table, or Markdown)."""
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


def write_figures(results: dict[str, dict[str, SimulationResult]], out: Path) -> list[Path]:
    """Figs. 2-11 as PNG files."""
    from .plots import plot_plane, plot_states, plot_thrusts

    paths: list[Path] = []
    for name, runs in results.items():
        sc: Scenario = scenario(name)
        case = "case2" if "case2" in name else "case1"
        tag = case + ("_disturbed" if name.endswith("disturbed") else "")
        label = sc.description
        fig_plane, fig_states, *rest = sc.figures
        paths.append(plot_plane(runs, out / f"fig{fig_plane:02d}_{tag}_plane.png", f"Fig. {fig_plane}. {label}"))
        paths.append(plot_states(runs, out / f"fig{fig_states:02d}_{tag}_states.png", f"Fig. {fig_states}. {label}"))
        for fig in rest:
            paths.append(
                plot_thrusts(runs, out / f"fig{fig:02d}_{tag}_thrusts.png", f"Fig. {fig}. {label}", sc.model.u_max)
            )
    return paths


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
    """Run the paper's scenarios, write runs, figures and tables; return the tables object."""
    out_dir = Path(out)
    backend = backend or default_backend()
    controllers: dict[str, dict[str, Any]] = {"backstepping": {}, "lmpc": {"backend": backend}}
    if nmpc:
        controllers["nmpc"] = {}
    names = list(scenarios) if scenarios is not None else scenario_names()
    start = time.perf_counter()
    results = run_all(names, controllers, steps=steps, progress=progress)
    for name, runs in results.items():
        for ctrl, res in runs.items():
            res.to_json(out_dir / f"{name}-{ctrl}.json")
    data = tables(results, backend)
    data["wall_time_s"] = time.perf_counter() - start
    write_json_atomic(out_dir / "tables.json", data)
    (out_dir / "tables.md").write_text(format_tables(data, markdown=True), encoding="utf-8")
    if figures:
        data["figures"] = [p.name for p in write_figures(results, out_dir)]
        write_json_atomic(out_dir / "tables.json", data)
    echo(f"LMPC backend: {backend}")
    echo(format_tables(data))
    echo(f"wrote {out_dir}/tables.json, tables.md, {len(data.get('figures', []))} figures and the runs' JSON")
    return data
