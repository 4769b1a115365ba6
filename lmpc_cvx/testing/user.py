"""Checks of the user's constraints (:mod:`lmpc_cvx.constraints`) over a run, for your own tests.

The margins come from the step records (``record.solver.constraints``, measured by the
controller on the plan and on the applied thrust, see
:class:`~lmpc_cvx.control.base.ConstraintCheck`); a thrust-rate limit is also recomputed
from the recorded thrusts themselves, independently of the controller.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._validation import FloatArray
from ..constraints import Constraint, ThrustRate
from ..errors import InvalidArgumentError
from ..sim.result import SimulationResult
from .violation import ConstraintViolation

__all__ = ["PLACES", "STEPS", "assert_constraints", "recorded_constraints", "user_margins"]

#: Where a constraint is measured: on the applied thrust or on the plan.
PLACES = ("applied", "plan")
#: Which steps are checked: those whose QP answer the certification accepted, or all.
STEPS = ("accepted", "all")


def _name(item: Constraint | str) -> str:
    if isinstance(item, Constraint):
        return item.name
    if isinstance(item, str):
        return item
    raise InvalidArgumentError(f"constraints must be Constraint objects or names, got {item!r}")


def recorded_constraints(result: SimulationResult) -> list[str]:
    """The names of the user constraints the run's records measured, in order.

    Parameters
    ----------
    result : SimulationResult
        The run.

    Returns
    -------
    list of str
        The names (empty for a run without user constraints).
    """
    names: dict[str, None] = {}
    for record in result.records:
        for check in (record.solver.constraints if record.solver is not None else None) or ():
            names.setdefault(check.name)
    return list(names)


def user_margins(result: SimulationResult, name: str, on: str = "applied") -> FloatArray:
    """One user constraint's largest violation at each step, from the step records.

    Parameters
    ----------
    result : SimulationResult
        The run (of an LMPC with user constraints).
    name : str
        The constraint's name.
    on : str
        ``"applied"`` or ``"plan"``.

    Returns
    -------
    ndarray, shape (steps,)
        The violation (units of the constraint); NaN at a step without a check (nothing solved,
        or no plan for ``on="plan"``).

    Raises
    ------
    InvalidArgumentError
        If no step recorded the constraint.
    """
    if on not in PLACES:
        raise InvalidArgumentError(f"on must be one of {PLACES}, got {on!r}")
    margins = np.full(len(result.records), np.nan)
    seen = False
    for k, record in enumerate(result.records):
        checks = record.solver.constraints if record.solver is not None else None
        for check in checks or ():
            if check.name == name:
                margins[k] = (check.applied if on == "applied" else check.plan) - check.tolerance
                seen = True
    if not seen:
        raise InvalidArgumentError(f"no step of the run recorded a user constraint named {name!r}")
    return margins


def assert_constraints(
    result: SimulationResult, constraints: Sequence[Constraint | str], *, on: str = "applied", steps: str = "accepted"
) -> None:
    """Every given user constraint holds at every checked step of the run.

    Parameters
    ----------
    result : SimulationResult
        The run.
    constraints : sequence of Constraint or str
        The constraints (or their names), as given to the LMPC.
    on : str
        ``"applied"`` (the default: the thrust that was applied) or ``"plan"``.
    steps : str
        ``"accepted"`` (the default: the steps whose QP answer the certification accepted; a
        fallback thrust is the auxiliary law's and need not meet them) or ``"all"``.

    Raises
    ------
    ConstraintViolation
        At the first step where one fails (its violation beyond the record's tolerance),
        naming the constraint, the step, its time and its margin.
    """
    if steps not in STEPS:
        raise InvalidArgumentError(f"steps must be one of {STEPS}, got {steps!r}")
    if not isinstance(result, SimulationResult):
        raise InvalidArgumentError(f"result must be a SimulationResult, got {type(result).__name__}")
    chosen = np.array([steps == "all" or r.status == "ok" for r in result.records], dtype=bool)
    for item in constraints:
        name = _name(item)
        margins = user_margins(result, name, on)
        if isinstance(item, ThrustRate) and on == "applied":  # and from the recorded thrusts themselves
            margins = np.fmax(margins, _rate_margins(result, item, _tolerance(result, name)))
        failing = np.flatnonzero(chosen & ~(margins <= 0.0))  # NaN fails too
        if failing.size:
            k = int(failing[0])
            raise ConstraintViolation(name, k, float(result.t[k]), float(margins[k]), 0.0, int(failing.size))


def _tolerance(result: SimulationResult, name: str) -> float:
    """The tolerance the records give the constraint ``name``."""
    for record in result.records:
        for check in (record.solver.constraints if record.solver is not None else None) or ():
            if check.name == name:
                return float(check.tolerance)
    return 0.0


def _rate_margins(result: SimulationResult, rate: ThrustRate, tolerance: float) -> FloatArray:
    """``max_i |u_k - u_{k-1}|_i - max_step_i - tolerance`` from the recorded thrusts; ``-inf`` at step 0."""
    u = np.asarray(result.thrust, dtype=float)
    margins = np.full(len(u), -np.inf)
    if len(u) > 1:
        margins[1:] = (np.abs(np.diff(u, axis=0)) - rate.max_step).max(axis=1) - tolerance
    return margins
