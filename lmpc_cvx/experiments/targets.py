"""The speed and accuracy targets of the benchmark, evaluated on the ratios measured in one run.

Each target compares two numbers of one scenario and horizon measured in the same run (so that
the machine's speed cancels): the fastest native LMPC's step against the IPOPT reference's, the
fatrop NMPC's and the backstepping step, each native LMPC step and solve phase against the bare
solver call, a cvxpy backend's step against cvxpy's floor plus the native non-solve phases, the
LMPC's MSE against the nonlinear reference's and, on the paper's disturbed cases at their
horizon, the default route's MSE against Tables I-II as reproduced. :func:`horizon_targets`
compares horizons of one scenario: the step of the fastest native LMPC at N = 100 against its
step at N = 20.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .probe import _is_cvxpy
from .summary import backend_label, ipopt_entry

#: the speed and accuracy targets, as ratios measured in one run
TARGET_NATIVE_VS_IPOPT = 30.0
TARGET_NATIVE_VS_FATROP = 10.0
TARGET_NATIVE_VS_BACKSTEPPING = 10.0
TARGET_STEP_VS_BARE = 3.0
TARGET_SOLVE_VS_BARE = 2.0
TARGET_CVXPY_VS_FLOOR = 1.3
TARGET_MSE_VS_NMPC = 1.05
#: the horizons (short, long) of the scaling target and the most the step of the fastest native
#: LMPC at the long one may have grown from its step at the short one (5: linear growth)
SCALING_HORIZONS = (20, 100)
TARGET_SCALING = 6.0
#: the largest relative change of an MSE from Tables I-II as reproduced that counts as unchanged:
#: tests/test_falcon_regression.py's tolerance (room for the last bits of other BLAS builds)
TARGET_TABLES_UNCHANGED = 1e-9
#: the LMPC's MSE (x, y, psi) in Tables I-II as ``lmpc-cvx reproduce`` prints them (DAQP on the
#: condensed form, N = 5), to every digit: the closed loops tests/test_falcon_regression.py holds
#: the code to
TABLES_MSE: dict[str, tuple[str, tuple[float, float, float]]] = {
    "paper-case1-disturbed": ("I", (0.0035270582991022317, 0.0006014955261255433, 0.01895067889580469)),
    "paper-case2-disturbed": ("II", (0.005142395314440714, 0.0003157120692265736, 0.24646323462550312)),
}


def _target(scenario_name: str, target: str, ratio: float, op: str, bound: float) -> dict[str, Any]:
    met = ratio >= bound if op == ">=" else ratio <= bound
    return {"scenario": scenario_name, "target": target, "ratio": ratio, "required": f"{op} {bound:g}", "met": met}


def evaluate_targets(
    entries: list[dict[str, Any]],
    scenario_name: str = "",
    *,
    horizon: int | None = None,
    own: bool = True,
    full: bool = True,
) -> list[dict[str, Any]]:
    """The speed and accuracy targets, evaluated on the measured ratios of one scenario at one horizon.

    Parameters
    ----------
    entries : list of dict
        The entries of :func:`summarize` (with ``solver_calls`` for the LMPC entries).
    scenario_name : str
        The scenario, recorded with each target.
    horizon : int or None
        The horizon of the entries, recorded with each target.
    own : bool
        Whether it is the scenario's own horizon: the targets against the backstepping step
        (which has no horizon) and against Tables I-II are evaluated there only.
    full : bool
        Whether the runs took the scenario's own number of steps (the Tables I-II target's
        MSE is over all of them).

    Returns
    -------
    list of dict
        One ``{"scenario", "horizon", "target", "ratio", "required", "met"}`` per target.
    """
    by_key = {(e["controller"], e["backend"]): e for e in entries if e["controller"] != "nmpc"}
    ipopt = ipopt_entry(entries)
    fatrop = next((e for e in entries if e["controller"] == "nmpc" and e.get("method") == "fatrop"), None)
    bs = by_key.get(("backstepping", None)) if own else None
    lmpcs = [e for e in entries if e["controller"] == "lmpc"]
    natives = [e for e in lmpcs if not _is_cvxpy(e["backend"])]
    targets = _native_targets(scenario_name, natives, (ipopt, fatrop, bs), entries)
    targets += _cvxpy_targets(scenario_name, lmpcs, natives, by_key)
    if ipopt is not None:
        for e in lmpcs:
            worst = max(e["mse"][a] / ipopt["mse"][a] for a in ("x", "y", "psi"))
            name = f"LMPC {backend_label(e, entries)} MSE vs nonlinear reference (worst axis)"
            targets.append(_target(scenario_name, name, worst, "<=", TARGET_MSE_VS_NMPC))
    if own and full and scenario_name in TABLES_MSE and horizon in (None, 5):
        targets += _tables_target(scenario_name, lmpcs, entries)
    return [{"scenario": t["scenario"], "horizon": horizon, **t} for t in targets]


def _tables_target(sc: str, lmpcs: list[dict[str, Any]], entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The default route's MSE (no backend named, ``form="auto"``) against Tables I-II as reproduced."""
    from ..control.route import auto_backend
    from ..errors import BackendUnavailableError

    try:
        backend, form = auto_backend(5, 4)  # the paper's horizon, the Falcon's four thrusters
    except BackendUnavailableError:
        return []
    e = next((e for e in lmpcs if e["backend"] == backend and e.get("form") in (None, form)), None)
    if e is None:
        return []
    table, recorded = TABLES_MSE[sc]
    change = max(abs(e["mse"][a] / r - 1.0) for a, r in zip(("x", "y", "psi"), recorded))
    name = f"LMPC {backend_label(e, entries)} MSE vs Table {table} as reproduced (largest relative change)"
    return [_target(sc, name, change, "<=", TARGET_TABLES_UNCHANGED)]


def horizon_targets(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The targets across the horizons of a scenario: the fastest native LMPC step's growth.

    Parameters
    ----------
    runs : sequence of dict
        The ``scenarios`` entries of a benchmark (``"scenario"``, ``"horizon"``, ``"controllers"``).

    Returns
    -------
    list of dict
        For each scenario run at both :data:`SCALING_HORIZONS`: the median step of the fastest
        native LMPC at the long one over the same contender's (its backend, and its form when
        the run has the backend in two) at the short one, ``<=`` :data:`TARGET_SCALING`
        (``"horizon": None``: it belongs to no single horizon).
    """
    short, long = SCALING_HORIZONS
    steps: dict[tuple[str, Any], dict[str, dict[str, Any]]] = {}
    for run in runs:
        natives = [e for e in run["controllers"] if e["controller"] == "lmpc" and not _is_cvxpy(e["backend"])]
        key = (run["scenario"], run.get("horizon"))
        steps[key] = {backend_label(e, run["controllers"]): e for e in natives}
    targets = []
    for name in dict.fromkeys(run["scenario"] for run in runs):
        at_short, at_long = steps.get((name, short), {}), steps.get((name, long), {})
        if not at_long:
            continue
        label = min(at_long, key=lambda k: _median(at_long[k]))
        if label not in at_short:
            continue
        ratio = _median(at_long[label]) / _median(at_short[label])
        what = f"fastest native LMPC ({label}) step at N = {long} vs its step at N = {short}"
        targets.append({"scenario": name, "horizon": None, **_target(name, what, ratio, "<=", TARGET_SCALING)})
    return targets


def _median(e: dict[str, Any]) -> float:
    return float(e["step_time_s"]["median"])


def _solve_phase(e: dict[str, Any]) -> float:
    return float(e["phases_s"].get("solve", 0.0))


def _native_targets(
    sc: str,
    natives: list[dict[str, Any]],
    others: tuple[dict[str, Any] | None, dict[str, Any] | None, dict[str, Any] | None],
    entries: list[dict[str, Any]],
) -> list[dict[str, Any]]:
    """The fastest native LMPC against IPOPT, fatrop and the backstepping law (``others``, None: absent),
    each native one against its bare solver."""
    ipopt, fatrop, bs = others
    targets: list[dict[str, Any]] = []
    if natives:
        fastest = min(natives, key=_median)
        name = backend_label(fastest, entries)
        if ipopt is not None:
            ratio = _median(ipopt) / _median(fastest)
            targets.append(
                _target(sc, f"fastest native LMPC ({name}) vs IPOPT step", ratio, ">=", TARGET_NATIVE_VS_IPOPT)
            )
        if fatrop is not None:
            ratio = _median(fatrop) / _median(fastest)
            targets.append(
                _target(sc, f"fastest native LMPC ({name}) vs fatrop step", ratio, ">=", TARGET_NATIVE_VS_FATROP)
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
            step, solve, label = _median(e) / bare, _solve_phase(e) / bare, backend_label(e, entries)
            targets.append(_target(sc, f"LMPC {label} step vs bare solver call", step, "<=", TARGET_STEP_VS_BARE))
            targets.append(
                _target(sc, f"LMPC {label} solve phase vs bare solver call", solve, "<=", TARGET_SOLVE_VS_BARE)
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
