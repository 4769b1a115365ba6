"""The speed and accuracy targets of the benchmark, evaluated on the ratios measured in one run.

Each target compares two numbers of one scenario measured in the same run (so that the
machine's speed cancels): the fastest native LMPC's step against the IPOPT reference's and
the backstepping step, each native LMPC step and solve phase against the bare solver call, a
cvxpy backend's step against cvxpy's floor plus the native non-solve phases, and the LMPC's
MSE against the nonlinear reference's.
"""

from __future__ import annotations

from typing import Any

from .probe import _is_cvxpy
from .summary import ipopt_entry

#: the speed and accuracy targets, as ratios measured in one run
TARGET_NATIVE_VS_IPOPT = 30.0
TARGET_NATIVE_VS_BACKSTEPPING = 10.0
TARGET_STEP_VS_BARE = 3.0
TARGET_SOLVE_VS_BARE = 2.0
TARGET_CVXPY_VS_FLOOR = 1.3
TARGET_MSE_VS_NMPC = 1.05


def _target(scenario_name: str, target: str, ratio: float, op: str, bound: float) -> dict[str, Any]:
    met = ratio >= bound if op == ">=" else ratio <= bound
    return {"scenario": scenario_name, "target": target, "ratio": ratio, "required": f"{op} {bound:g}", "met": met}


def evaluate_targets(entries: list[dict[str, Any]], scenario_name: str = "") -> list[dict[str, Any]]:
    """The speed and accuracy targets, evaluated on the measured ratios of one scenario.

    Parameters
    ----------
    entries : list of dict
        The entries of :func:`summarize` (with ``solver_calls`` for the LMPC entries).
    scenario_name : str
        The scenario, recorded with each target.

    Returns
    -------
    list of dict
        One ``{"scenario", "target", "ratio", "required", "met"}`` per target.
    """
    by_key = {(e["controller"], e["backend"]): e for e in entries if e["controller"] != "nmpc"}
    ipopt = ipopt_entry(entries)
    bs = by_key.get(("backstepping", None))
    lmpcs = [e for e in entries if e["controller"] == "lmpc"]
    natives = [e for e in lmpcs if not _is_cvxpy(e["backend"])]
    targets = _native_targets(scenario_name, natives, ipopt, bs)
    targets += _cvxpy_targets(scenario_name, lmpcs, natives, by_key)
    if ipopt is not None:
        for e in lmpcs:
            worst = max(e["mse"][a] / ipopt["mse"][a] for a in ("x", "y", "psi"))
            name = f"LMPC {e['backend']} MSE vs nonlinear reference (worst axis)"
            targets.append(_target(scenario_name, name, worst, "<=", TARGET_MSE_VS_NMPC))
    return targets


def _median(e: dict[str, Any]) -> float:
    return float(e["step_time_s"]["median"])


def _solve_phase(e: dict[str, Any]) -> float:
    return float(e["phases_s"].get("solve", 0.0))


def _native_targets(
    sc: str, natives: list[dict[str, Any]], ipopt: dict[str, Any] | None, bs: dict[str, Any] | None
) -> list[dict[str, Any]]:
    """The fastest native LMPC against IPOPT and the backstepping law, each native one against its bare solver."""
    targets: list[dict[str, Any]] = []
    if natives:
        fastest = min(natives, key=_median)
        name = fastest["backend"]
        if ipopt is not None:
            ratio = _median(ipopt) / _median(fastest)
            targets.append(
                _target(sc, f"fastest native LMPC ({name}) vs IPOPT step", ratio, ">=", TARGET_NATIVE_VS_IPOPT)
            )
        if bs is not None:
            ratio = _median(fastest) / _median(bs)
            targets.append(
                _target(
                    sc, f"fastest native LMPC ({name}) vs backstepping step", ratio, "<=", TARGET_NATIVE_VS_BACKSTEPPING
                )
            )
    for e in natives:
        bare = (e.get("solver_calls") or {}).get("bare")
        if bare:
            step, solve = _median(e) / bare, _solve_phase(e) / bare
            targets.append(
                _target(sc, f"LMPC {e['backend']} step vs bare solver call", step, "<=", TARGET_STEP_VS_BARE)
            )
            targets.append(
                _target(sc, f"LMPC {e['backend']} solve phase vs bare solver call", solve, "<=", TARGET_SOLVE_VS_BARE)
            )
    return targets


def _cvxpy_targets(
    sc: str,
    lmpcs: list[dict[str, Any]],
    natives: list[dict[str, Any]],
    by_key: dict[tuple[Any, Any], dict[str, Any]],
) -> list[dict[str, Any]]:
    """Each cvxpy LMPC against cvxpy's floor plus the native non-solve phases."""
    targets: list[dict[str, Any]] = []
    for e in lmpcs:
        if not _is_cvxpy(e["backend"]):
            continue
        floor = (e.get("solver_calls") or {}).get("cvxpy_floor")
        native = by_key.get(("lmpc", str(e["backend"]).removeprefix("cvxpy-")))
        if native is None and natives:
            native = min(natives, key=_median)
        if floor and native is not None:
            rest = _median(native) - _solve_phase(native)
            ratio = _median(e) / (floor + rest)
            name = f"LMPC {e['backend']} step vs cvxpy floor + native non-solve"
            targets.append(_target(sc, name, ratio, "<=", TARGET_CVXPY_VS_FLOOR))
    return targets
