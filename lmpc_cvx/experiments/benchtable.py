"""The benchmark as text: the screen table and the README's speed table.

The object of :func:`lmpc_cvx.experiments.bench.bench` is printed for the screen by
:func:`format_bench`. The README's speed table is regenerated from a ``bench --json`` file
(``lmpc-cvx bench-table FILE --readme README.md``): :func:`speed_table` writes it,
:func:`update_readme` puts it between the markers :data:`START` and :data:`END`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from solvers.daqp_ import LDP_MIN_VARIABLES

from ..errors import InvalidArgumentError
from .horizontable import ratio
from .summary import backend_label, fastest_nmpc, ipopt_entry

START = "<!-- speed-table:start -->"
END = "<!-- speed-table:end -->"


#: the schemas whose native backends' QPs were replayed (the whole sequence, in order)
_REPLAYED = ("lmpc-cvx/bench/7", "lmpc-cvx/bench/8", "lmpc-cvx/bench/9", "lmpc-cvx/bench/10")


def _how(data: dict[str, Any]) -> str:
    """How the run's QPs were solved again, by the schema of ``data`` (bench/6: in the rounds; bench/7 on: replays)."""
    schema = data.get("schema")
    if schema in _REPLAYED:
        return "in order, the whole sequence, timed in turns with the closed loops"
    when = ", timed in turns with the closed loops" if schema == "lmpc-cvx/bench/6" else ""
    return f"each right after the QP of the step before{when}"


def _floor(data: dict[str, Any]) -> str:
    """What stands for the bare call of a cvxpy backend, by the schema of ``data``."""
    sample = ", on a sample of the QPs, each right after the QP of the step before"
    return "cvxpy's floor, its smallest problem of that size" + (sample if data.get("schema") in _REPLAYED else "")


def _us(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * 1e6:.0f}"


def _label(e: dict[str, Any], entries: list[dict[str, Any]] | None = None) -> str:
    """The entry's backend or method (with its form when the run has the backend in two forms)."""
    return backend_label(e, entries or [e])


def _times(speed: float | None, suffix: str = "") -> str:
    """A speed-up as text, ``"-"`` without one."""
    return f"{speed:.1f}{suffix}" if speed else "-"


def _fastest(entries: list[dict[str, Any]]) -> str:
    """The fastest NMPC's median step and method, ``"-"`` without an NMPC."""
    e = fastest_nmpc(entries)
    return "-" if e is None else f"{_us(e['step_time_s']['median'])} ({_label(e, entries)})"


def format_bench(data: dict[str, Any]) -> str:
    """The benchmark as tables for the screen, one per scenario, each with its targets.

    Parameters
    ----------
    data : dict
        The object of :func:`lmpc_cvx.experiments.bench.bench`.

    Returns
    -------
    str
        The tables.
    """
    head = (
        f"{'controller':13s} {'backend':15s} {'form':9s} {'median':>8s} {'mean':>8s} {'p95':>8s} {'max':>8s} "
        f"{'first':>9s} "
        f"{'x NMPC':>7s} {'x fNMPC':>7s} "
        f"{'x BSC':>6s} {'warm+lin':>8s} {'build':>6s} {'solve':>6s} {'b.solve':>7s} {'bare':>6s} "
        f"{'iters':>6s} {'fallb':>5s} {'MSE x':>8s} {'MSE y':>8s} {'MSE psi':>8s}"
    )
    lines: list[str] = []
    for run in data["scenarios"]:
        n = f"N = {run['horizon']}, " if run.get("horizon") is not None else ""
        lines.append(f"benchmark on {run['scenario']} ({n}{run['steps']} steps); times per step in microseconds")
        lines.append(head)
        for e in run["controllers"]:
            st, ph = e["step_time_s"], e["phases_s"]
            warm = ph.get("warm_start", 0.0) + ph.get("linearize", 0.0) + ph.get("law", 0.0)
            it = e["iterations"]["median"] if e["iterations"] else float("nan")
            speed = e["speedup_vs_nmpc"]
            calls = e.get("solver_calls") or {}
            bare = calls.get("bare") if calls.get("bare") is not None else calls.get("cvxpy_floor")
            lines.append(
                f"{e['controller']:13s} {_label(e, run['controllers']):15s} {e.get('form') or '-':9s} "
                f"{st['median'] * 1e6:8.0f} {st.get('mean', float('nan')) * 1e6:8.0f} "
                f"{st['p95'] * 1e6:8.0f} {st['max'] * 1e6:8.0f} {st['first'] * 1e6:9.0f} "
                f"{speed if speed else float('nan'):7.1f} {e.get('speedup_vs_fastest_nmpc') or float('nan'):7.1f} "
                f"{e['ratio_to_backstepping']:6.1f} {warm * 1e6:8.0f} {ph.get('build', 0.0) * 1e6:6.0f} "
                f"{ph.get('solve', 0.0) * 1e6:6.0f} {_us(calls.get('backend_solve')):>7s} {_us(bare):>6s} "
                f"{it:6.1f} {e['fallbacks']:5d} "
                f"{e['mse']['x']:8.4f} {e['mse']['y']:8.4f} {e['mse']['psi']:8.4f}"
            )
        for t in run["targets"]:
            mark = "met" if t["met"] else "MISSED"
            lines.append(f"  [{mark}] {t['target']}: {ratio(t['ratio'])} (required {t['required']})")
        lines.append("")
    across = [t for t in data["targets"] if "horizon" in t and t["horizon"] is None]
    for t in across:  # the targets across the horizons of a scenario
        mark = "met" if t["met"] else "MISSED"
        lines.append(f"  [{mark}] {t['scenario']}: {t['target']}: {ratio(t['ratio'])} (required {t['required']})")
    if across:
        lines.append("")
    lines.append(
        "median, mean, p95, max: steps after the first; form: the LMPC's QP form; "
        "'first': the first step (compilation, cache load, solver setup); "
        "'x NMPC': speed-up over the IPOPT reference; 'x fNMPC': over the fastest NMPC (any NLP method); "
        "'x BSC': step time over the backstepping step; "
        f"'b.solve': the backend's solve on the run's QPs again, outside the loop, {_how(data)}; "
        f"'bare': the native solver's update and solve alone on them, the QP as it is (for a cvxpy backend: "
        f"{_floor(data)})"
    )
    lines.append(f"peak resident memory of the process: {data.get('peak_rss_mb', float('nan')):.0f} MB")
    met = sum(bool(t["met"]) for t in data["targets"])
    lines.append(f"targets met: {met} of {len(data['targets'])}")
    return "\n".join(lines)


def _row(e: dict[str, Any], entries: list[dict[str, Any]]) -> str:
    calls = e.get("solver_calls") or {}
    bare = calls.get("bare") if calls.get("bare") is not None else calls.get("cvxpy_floor")
    step = e["step_time_s"]["median"]
    speed = e["speedup_vs_nmpc"]
    solve = e["phases_s"].get("solve") if e["controller"].startswith(("lmpc", "nmpc")) else None
    cells = [
        e["controller"],
        _label(e, entries),
        _us(step),
        _us(solve),
        _us(bare),
        f"{step / bare:.1f}" if bare else "-",
        _times(speed, "x"),
        _times(e.get("speedup_vs_fastest_nmpc"), "x"),
        f"{e['ratio_to_backstepping']:.1f}",
    ]
    return "| " + " | ".join(cells) + " |"


def _kind(target: dict[str, Any], backends: set[str]) -> str:
    """A target's text with its backend replaced by ``<backend>``: the targets of one kind alike."""
    words = str(target["target"]).replace("(", "( ").replace(")", " )").split(" ")
    return " ".join("<backend>" if w in backends else w for w in words).replace("( ", "(").replace(" )", ")")


def _sqp_table(runs: list[dict[str, Any]]) -> list[str]:
    """The LMPC's SQP next to the NMPC's methods: step, QPs a step, time a QP (no lines without it)."""
    rows = []
    for run in runs:
        entries = run["controllers"]
        sqp = next((e for e in entries if e["controller"] == "lmpc-sqp"), None)
        if sqp is None or not sqp.get("subproblems"):
            continue
        ipopt = ipopt_entry(entries)
        method = next((e for e in entries if e["controller"] == "nmpc-sqp"), None)
        fatrop = next((e for e in entries if e["controller"] == "nmpc" and e.get("method") == "fatrop"), None)
        step, qps = sqp["step_time_s"]["median"], sqp["subproblems"]["mean"]
        nlp = [_us(None if e is None else e["step_time_s"]["median"]) for e in (ipopt, method, fatrop)]
        cells = [run["scenario"], str(sqp["backend"]), _us(step), f"{qps:.2f}", _us(step / qps), *nlp]
        rows.append("| " + " | ".join(cells) + " |")
    if not rows:
        return []
    return [
        "The LMPC's SQP (`max_iterations = 10`, a line search on the nonlinear cost) and the NMPC's NLP methods:",
        "",
        "| scenario | backend | SQP step [us] | QPs a step | per QP [us] | IPOPT [us] | sqpmethod [us] | fatrop [us] |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def speed_table(data: dict[str, Any]) -> str:
    """The README's speed section body (markdown), computed from a benchmark object.

    Parameters
    ----------
    data : dict
        The object of :func:`lmpc_cvx.experiments.bench.bench` (or its JSON file, read back).

    Returns
    -------
    str
        A paragraph naming the machine; the first scenario's table (every contender: step time,
        solve phase, the bare solver call, the ratios); one line per scenario for the others
        (backstepping, the fastest native LMPC, IPOPT); the targets, one line per kind with how
        many scenarios and backends meet it and the worst ratio.
    """
    from .horizontable import horizon_table, is_horizon_sweep

    if is_horizon_sweep(data):
        return horizon_table(data)
    m = data["machine"]
    runs = data["scenarios"]
    out = [
        f"Measured by `lmpc-cvx bench --scenario all --json bench.json` on {m.get('cpus')} CPUs "
        f"({m.get('processor') or 'unknown processor'}, {m.get('platform')}, Python {m.get('python')}); "
        "medians per step after the first, in microseconds. 'solve' is the solve phase of the closed loop "
        "(the backend's call and the check of its answer); 'bare' the native solver's own update and solve "
        f"on the run's QPs as they are, solved again {_how(data)} (for a cvxpy backend: {_floor(data)}; "
        f"DAQP's backend gives DAQP a QP of {LDP_MIN_VARIABLES} variables or more in its least-distance form, "
        "factored by compiled kernels, so that its solve phase can be below DAQP's own call).",
        "",
    ]
    if not runs:
        return "\n".join(out)
    first = runs[0]
    out.append(f"**{first['scenario']}** ({first['steps']} steps)")
    out.append("")
    out.append(
        "| controller | backend | step [us] | solve [us] | bare [us] | step / bare | vs IPOPT | vs fastest NMPC "
        "| vs backstepping |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|")
    out.extend(_row(e, first["controllers"]) for e in first["controllers"])
    out.append("")
    out.extend(_sqp_table(runs))
    if len(runs) > 1:
        out.append(
            "| scenario | backstepping [us] | fastest native LMPC [us] | its bare call [us] | IPOPT [us] | vs IPOPT "
            "| fastest NMPC [us] | vs fastest NMPC |"
        )
        out.append("|---|---|---|---|---|---|---|---|")
        for run in runs:
            entries = run["controllers"]
            bs = next((e for e in entries if e["controller"] == "backstepping"), None)
            natives = [e for e in entries if e["controller"] == "lmpc" and not str(e["backend"]).startswith("cvxpy-")]
            ipopt = ipopt_entry(entries)
            best = min(natives, key=lambda e: e["step_time_s"]["median"]) if natives else None
            bare = ((best or {}).get("solver_calls") or {}).get("bare")
            cells = [
                run["scenario"],
                _us(bs["step_time_s"]["median"]) if bs else "-",
                f"{_us(best['step_time_s']['median'])} ({best['backend']})" if best else "-",
                _us(bare),
                _us(ipopt["step_time_s"]["median"]) if ipopt else "-",
                _times((best or {}).get("speedup_vs_nmpc"), "x"),
                _fastest(entries),
                _times((best or {}).get("speedup_vs_fastest_nmpc"), "x"),
            ]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    backends = {str(e["backend"]) for run in runs for e in run["controllers"] if e["backend"]}
    kinds: dict[str, list[dict[str, Any]]] = {}
    for t in data["targets"]:
        kinds.setdefault(_kind(t, backends), []).append(t)
    met = sum(bool(t["met"]) for t in data["targets"])
    out.append(f"Targets met: {met} of {len(data['targets'])} (over {len(runs)} scenarios).")
    out.append("")
    out.append("| target | required | met | worst ratio |")
    out.append("|---|---|---|---|")
    for kind, ts in kinds.items():
        worst = (
            min(ts, key=lambda t: t["ratio"])
            if ts[0]["required"].startswith(">=")
            else max(ts, key=lambda t: t["ratio"])
        )
        where = f" ({worst['scenario']}" + (f", {b})" if (b := _backend_of(worst, backends)) else ")")
        out.append(
            f"| {kind} | {ts[0]['required']} | {sum(bool(t['met']) for t in ts)} of {len(ts)} | "
            f"{worst['ratio']:.2f}{where} |"
        )
    return "\n".join(out)


def _backend_of(target: dict[str, Any], backends: set[str]) -> str | None:
    words = str(target["target"]).replace("(", " ").replace(")", " ").split()
    return next((w for w in words if w in backends), None)


def update_readme(path: str | Path, data: dict[str, Any]) -> Path:
    """Replace the speed table between :data:`START` and :data:`END` in a README by :func:`speed_table`.

    A benchmark over horizons (:func:`~lmpc_cvx.experiments.horizontable.is_horizon_sweep`)
    replaces the table between :data:`lmpc_cvx.experiments.horizontable.START` and ``END``
    instead, so that the README holds both.

    Parameters
    ----------
    path : str or Path
        The README.
    data : dict
        The benchmark object.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InvalidArgumentError
        If the file does not hold the two markers, in order.
    """
    from . import horizontable

    start, end = (horizontable.START, horizontable.END) if horizontable.is_horizon_sweep(data) else (START, END)
    p = Path(path)
    text = p.read_text()
    pattern = re.compile(re.escape(start) + r".*?" + re.escape(end), re.DOTALL)
    if not pattern.search(text):
        raise InvalidArgumentError(f"{p} has no speed table between {start!r} and {end!r}")
    new = pattern.sub(lambda _: f"{start}\n{speed_table(data)}\n{end}", text, count=1)
    from ..io import write_atomic

    return write_atomic(p, new)
