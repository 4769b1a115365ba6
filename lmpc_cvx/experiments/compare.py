"""Solver comparison on the QPs met along a paper run, and the LMPC-QP vs NLP gap.

1. A closed loop of the LMPC with an accurate reference backend (Clarabel at 1e-10)
   records the states; the QP of every ``stride``-th step is rebuilt from them.
2. Every backend solves that sequence of QPs (one backend object, so the update path
   is what is timed): agreement of ``u_0`` with the reference, objective gap,
   constraint residual, solve time, status.
3. The nonlinear reference solves problem (12) at the same states, with each of its NLP
   methods (IPOPT, and fatrop where CasADi has it): the gap between the nonlinear cost of
   the LMPC's plan and the NLP optimum, the methods' first thrusts against IPOPT's, their
   step times, and the closed-loop MSE of every controller (``nonlinear_gap``: IPOPT's, as
   before; ``nmpc``: one row per method, ``"controller": "nmpc"`` with its ``"method"``).

The JSON layout is :data:`COMPARE_SCHEMA`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._validation import as_count
from ..control.lmpc import LMPC
from ..factory import run_scenario
from ..formulation.problem import horizon_cost
from ..scenarios import scenario
from .checks import check_backends, check_methods, check_nmpc_available, check_steps, default_methods

COMPARE_SCHEMA = "lmpc-cvx/compare/1"
REFERENCE_BACKEND = "clarabel"


def compare(
    scenario_name: str = "paper-case2-disturbed",
    *,
    backends: Sequence[str] | None = None,
    steps: int | None = None,
    stride: int = 3,
    nmpc: bool = True,
    methods: Sequence[str] | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Compare every backend on the QPs of a paper run; return the comparison object.

    Every argument is checked before the first run.

    Parameters
    ----------
    scenario_name : str
        A scenario (see :func:`~lmpc_cvx.scenarios.scenario_names`).
    backends : sequence of str or None
        The backends to compare (default: every installed one).
    steps : int or None
        Number of steps of the closed loop (default: the scenario's).
    stride : int
        Use the QP of every ``stride``-th step (an integer >= 1).
    nmpc : bool
        Also compare with the nonlinear reference.
    methods : sequence of str or None
        Its NLP methods, one ``nmpc`` row each (default
        :func:`~lmpc_cvx.experiments.checks.default_methods`: IPOPT and fatrop); IPOPT, the
        reference of ``nonlinear_gap`` and of the others' rows, always runs (first).
    progress : bool
        Show a progress bar over the backends.

    Returns
    -------
    dict
        The object of schema :data:`COMPARE_SCHEMA`.
    """
    import solvers

    sc = scenario(scenario_name)
    steps = check_steps(steps)
    stride = as_count("stride", stride, minimum=1)
    if backends is not None:
        backends = check_backends(backends)
    nlp = ["ipopt", *(check_methods(methods) if methods is not None else default_methods())] if nmpc else []
    nlp = list(dict.fromkeys(nlp))
    if nmpc:
        check_nmpc_available(nlp)
    n = sc.steps if steps is None else steps
    accurate = solvers.get_backend(REFERENCE_BACKEND, eps_abs=1e-10, eps_rel=1e-10)
    lmpc = LMPC(sc.model, sc.trajectory, backend=accurate, **sc.controller_options("lmpc"))
    run = run_scenario(sc, lmpc, steps=n)
    samples = list(range(0, n, stride))
    qps = [_rebuilt(lmpc, run, k) for k in samples]
    reference = [accurate.solve(qp) for qp, _ in qps]
    for sol in reference:
        if not sol.status.is_optimal:
            raise RuntimeError(f"the reference backend did not solve a QP: {sol.status} {sol.message}")

    names = list(solvers.available_backends() if backends is None else backends)
    if progress:
        from tqdm import tqdm

        names = tqdm(names, desc="backends", leave=False, file=sys.stderr, disable=None)  # no bar off a terminal
    rows = [_row(name, solvers.get_backend(name), lmpc, qps, reference) for name in names]

    out: dict[str, Any] = {
        "schema": COMPARE_SCHEMA,
        "scenario": sc.name,
        "steps": n,
        "stride": stride,
        "reference_backend": f"{REFERENCE_BACKEND} (eps 1e-10)",
        "backends": rows,
        "lmpc_mse": run.mse,
    }
    if nmpc:
        rows = [_nmpc_row(sc, method, (lmpc, run), samples, reference, n) for method in nlp]
        _against_ipopt(rows)
        keys = ("states", "objective_rel_gap", "nmpc_mse", "lmpc_mse", "mse_ratio_lmpc_over_nmpc")
        out["nonlinear_gap"] = {key: rows[0][key] for key in keys}
        out["nmpc"] = rows
    return out


def _rebuilt(lmpc: LMPC, run: Any, k: int) -> tuple[Any, Any]:
    """Step ``k``'s QP of the run, rebuilt at its recorded state, and its initial point."""
    x, t = run.x[k], float(run.t[k])
    ref = lmpc.reference(t)
    contraction, _ = lmpc.contraction_at(x, t, ref)
    lin = lmpc.linearization(x, ref)
    qp = lmpc.build(x, lin, contraction)
    return qp, lmpc.builder.initial_point(lin)


def _row(name: str, backend: Any, lmpc: LMPC, qps: list[tuple[Any, Any]], reference: list[Any]) -> dict[str, Any]:
    """One backend's row: the QPs solved in order, compared with the reference's solutions."""
    du: list[float] = []
    du_rel: list[float] = []
    gaps: list[float] = []
    residuals: list[float] = []
    times: list[float] = []
    statuses: dict[str, int] = {}
    for (qp, start), ref_sol in zip(qps, reference):
        tic = time.perf_counter()
        sol = backend.solve(qp, warm_start=start)
        times.append(time.perf_counter() - tic)
        statuses[sol.status.value] = statuses.get(sol.status.value, 0) + 1
        if sol.x is None or not sol.status.is_usable or ref_sol.x is None or ref_sol.objective is None:
            continue
        u0 = lmpc.builder.thrusts(sol.x)[0]
        u0_ref = lmpc.builder.thrusts(ref_sol.x)[0]
        du.append(float(np.max(np.abs(u0 - u0_ref))))
        du_rel.append(float(np.max(np.abs(u0 - u0_ref) / lmpc.box.radius)))
        gaps.append(abs(qp.objective(sol.x) - ref_sol.objective) / max(1.0, abs(ref_sol.objective)))
        residuals.append(qp.primal_residual(sol.x))
    return {
        "backend": name,
        "qps": len(qps),
        "solved": len(du),
        "statuses": statuses,
        "u0_max_abs_diff_N": max(du) if du else None,
        "u0_median_abs_diff_N": float(np.median(du)) if du else None,
        "u0_max_rel_diff": max(du_rel) if du_rel else None,
        "objective_rel_gap_max": max(gaps) if gaps else None,
        "primal_residual_max": max(residuals) if residuals else None,
        "solve_time_s": {"median": float(np.median(times)), "max": float(np.max(times))},
    }


def _stats(values: list[float], keys: tuple[str, ...] = ("median", "max", "min")) -> dict[str, float]:
    """Median, max and min (or those of ``keys``) of ``values``; NaN for none."""
    a = np.asarray(values, dtype=float)
    ops: dict[str, Any] = {"median": np.median, "max": np.max, "min": np.min}
    return {key: float(ops[key](a)) if a.size else float("nan") for key in keys}


def _nmpc_row(
    sc: Any, method: str, lmpc_run: tuple[LMPC, Any], samples: list[int], reference: list[Any], n: int
) -> dict[str, Any]:
    """One NLP method of the NMPC at the sampled states (cold, as a first step) and in its own closed loop.

    The LMPC-QP plan's nonlinear cost against this method's optimum, its step times, iterations
    and statuses, and both closed loops' MSE; ``_thrusts`` and ``_objectives`` (by step, taken
    out by :func:`_against_ipopt`) for the comparison with IPOPT.
    """
    from ..control.nmpc import NMPC

    lmpc, run = lmpc_run
    nlp = NMPC(sc.model, sc.trajectory, method=method, **sc.controller_options("nmpc"))
    rel, times, iterations = [], [], []
    statuses: dict[str, int] = {}
    thrusts, objectives = {}, {}
    for k, sol in zip(samples, reference):
        x, t = run.x[k], float(run.t[k])
        nlp.reset()
        thrust, record = nlp.control(t, x)
        times.append(record.time_s)
        status = str(record.solver.status if record.solver is not None else None)
        statuses[status] = statuses.get(status, 0) + 1
        if record.status != "ok" or record.solver is None or record.solver.objective is None:
            continue
        iterations.append(float(record.solver.iterations))
        thrusts[k], objectives[k] = thrust, float(record.solver.objective)
        j_nlp = objectives[k]
        plan = lmpc.builder.thrusts(sol.x)
        j_lmpc = horizon_cost(sc.model, x, plan, lmpc.reference(t).state, lmpc.weights, lmpc.dt, lmpc.integrator)
        rel.append((j_lmpc - j_nlp) / max(abs(j_nlp), 1e-12))
    closed = run_scenario(sc, "nmpc", steps=n, method=method)
    return {
        "controller": "nmpc",
        "method": method,
        "states": len(rel),
        "statuses": statuses,
        "step_time_s": _stats(times, ("median", "max")),
        "iterations": _stats(iterations, ("median", "max")),
        "objective_rel_gap": _stats(rel),
        "nmpc_mse": closed.mse,
        "lmpc_mse": run.mse,
        "mse_ratio_lmpc_over_nmpc": {a: run.mse[a] / closed.mse[a] for a in ("x", "y", "psi")},
        "fallbacks": int(sum(closed.fallbacks.values())),
        "_thrusts": thrusts,
        "_objectives": objectives,
    }


def _against_ipopt(rows: list[dict[str, Any]]) -> None:
    """Each row's first thrusts and optima against IPOPT's (the first row) at the states both solved."""
    ipopt = rows[0]
    for row in rows:
        common = sorted(set(row["_thrusts"]) & set(ipopt["_thrusts"]))
        du = [float(np.max(np.abs(row["_thrusts"][k] - ipopt["_thrusts"][k]))) for k in common]
        dj = [abs(row["_objectives"][k] / ipopt["_objectives"][k] - 1.0) for k in common]
        row["u0_max_abs_diff_vs_ipopt_N"] = max(du) if du else None
        row["objective_max_rel_diff_vs_ipopt"] = max(dj) if dj else None
    for row in rows:
        del row["_thrusts"], row["_objectives"]


def format_compare(data: dict[str, Any]) -> str:
    """The comparison as a table for the screen.

    Parameters
    ----------
    data : dict
        The object of :func:`compare`.

    Returns
    -------
    str
        The table.
    """
    lines = [
        f"solver comparison on {data['scenario']}: {data['backends'][0]['qps']} QPs ({_every(data['stride'])} "
        f"of {data['steps']}), reference {data['reference_backend']}",
        f"{'backend':16s} {'solved':>7s} {'max|du0| [N]':>13s} {'max|du0|/r':>10s} {'obj gap':>9s} {'residual':>9s} "
        f"{'median [us]':>12s} {'max [us]':>9s}",
    ]

    def num(v: float | None, fmt: str) -> str:
        return format(v, fmt) if v is not None else "-"

    for r in data["backends"]:
        lines.append(
            f"{r['backend']:16s} {r['solved']:3d}/{r['qps']:<3d} {num(r['u0_max_abs_diff_N'], '13.2e')} "
            f"{num(r.get('u0_max_rel_diff'), '10.1e')} "
            f"{num(r['objective_rel_gap_max'], '9.1e')} {num(r['primal_residual_max'], '9.1e')} "
            f"{r['solve_time_s']['median'] * 1e6:12.0f} {r['solve_time_s']['max'] * 1e6:9.0f}"
        )
    gap = data.get("nonlinear_gap")
    if gap:
        g = gap["objective_rel_gap"]
        lines.append(
            f"LMPC-QP plan vs NLP optimum (IPOPT), nonlinear cost, {gap['states']} states: relative gap "
            f"median {g['median']:.2e}, max {g['max']:.2e}"
        )
        for label, mse in (("LMPC", gap["lmpc_mse"]), ("NMPC", gap["nmpc_mse"])):
            lines.append(f"  closed-loop MSE {label}: x {mse['x']:.4f}  y {mse['y']:.4f}  psi {mse['psi']:.4f}")
    for row in data.get("nmpc", []):
        du = row["u0_max_abs_diff_vs_ipopt_N"]
        mse = row["nmpc_mse"]
        lines.append(
            f"  NMPC {row['method']:9s} step median {row['step_time_s']['median'] * 1e6:7.0f} us, "
            f"iterations {row['iterations']['median']:4.1f}, max|du0| vs IPOPT "
            f"{'-' if du is None else format(du, '.1e')} N, closed-loop MSE x {mse['x']:.4f}  y {mse['y']:.4f}  "
            f"psi {mse['psi']:.4f}, fallbacks {row['fallbacks']}"
        )
    return "\n".join(lines)


def _every(stride: int) -> str:
    """``"every step"``, ``"every 2nd step"``, ``"every 3rd step"``, ``"every 11th step"``, ..."""
    if stride == 1:
        return "every step"
    suffix = "th" if 10 <= stride % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(stride % 10, "th")
    return f"every {stride}{suffix} step"
