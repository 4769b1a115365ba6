"""Checks of constraint satisfaction for your own tests, at every step of a run.

The thrust box (12d) and the contraction constraint (12e) are recomputed from the recorded
states and thrusts of a :class:`~lmpc_cvx.SimulationResult` with the NumPy backstepping law
(:class:`~lmpc_cvx.Backstepping`, batch evaluation), independently of the controller and of
its records::

    from lmpc_cvx.testing import assert_contraction, assert_thrust_within_box

    result = simulate(plant, lmpc, trajectory, x0, steps=300)
    assert_thrust_within_box(result, lmpc.model, lmpc.box)
    assert_contraction(result, lmpc.model, trajectory)
    assert_constraints(result, lmpc.constraints)      # your own (lmpc_cvx.constraints)

A failure is an :class:`AssertionError` (:class:`ConstraintViolation`) naming the first step
that fails, its time and its margin. :func:`constraint_report` gives the margins of every
step as a table. The pytest plugin (:mod:`lmpc_cvx.testing.plugin`, loaded by pytest
wherever lmpc-cvx is installed) adds ``--lmpc-backends`` and the fixture ``lmpc_backend``,
which runs a test once per QP backend.

The margins are relative, as the certification's (:mod:`lmpc_cvx.control.certify`):

- box: ``max_i max(lower_i - u_i, u_i - upper_i) / half-width_i``, ``<= 0`` inside;
- (12e): ``g(x) (u_0 - h_aux(x)) / sum_i |g_i| reach_i``, at most
  :data:`~lmpc_cvx.control.certify.CONTRACTION_RTOL` (1e-9) where (12e) holds, with
  ``h_aux = h_sat`` (``auxiliary="saturated"``, the LMPC's default) or ``h``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray
from ..backstepping import Backstepping
from ..control.certify import CONTRACTION_RTOL
from ..errors import InvalidArgumentError
from ..sim.result import SimulationResult
from ..thrust import ThrustBox, as_box
from ..trajectory import Trajectory
from ..vehicles.model import as_vehicle_model
from .user import assert_constraints, recorded_constraints, user_margins
from .violation import ConstraintViolation

__all__ = [
    "AUXILIARIES",
    "ConstraintReport",
    "ConstraintViolation",
    "assert_constraints",
    "assert_contraction",
    "assert_thrust_within_box",
    "box_margins",
    "constraint_report",
    "contraction_margins",
    "user_margins",
]

#: what (12e) compares the thrust with: ``h_sat(x)`` (the LMPC's default) or the law ``h(x)``
AUXILIARIES = ("saturated", "unsaturated")


def _result(result: Any) -> SimulationResult:
    if not isinstance(result, SimulationResult):
        raise InvalidArgumentError(f"result must be a SimulationResult, got {type(result).__name__}")
    return result


def _box(model: Any, box: ThrustBox | ArrayLike | None) -> ThrustBox:
    model = as_vehicle_model("model", model)
    return ThrustBox.of_model(model) if box is None else as_box(box, model.n_thrusters)


def box_margins(result: SimulationResult, model: Any, box: ThrustBox | ArrayLike | None = None) -> FloatArray:
    """The relative excess of each applied thrust over the box (12d), ``<= 0`` inside.

    Parameters
    ----------
    result : SimulationResult
        The run.
    model : VehicleModel
        The controller's model (its thrust bounds, unless ``box`` is given).
    box : ThrustBox or array_like, optional
        The controller's box (``lmpc.box``), or a symmetric bound ``u_max`` [N].

    Returns
    -------
    ndarray, shape (steps,)
        ``max_i max(lower_i - u_i, u_i - upper_i) / half-width_i`` per step.
    """
    result, bounds = _result(result), _box(model, box)
    u = np.asarray(result.thrust, dtype=float)
    if u.ndim != 2 or u.shape[1] != bounds.lower.size:
        raise InvalidArgumentError(f"result.thrust has shape {u.shape}, the box {bounds.lower.size} thrusters")
    excess = np.maximum(bounds.lower - u, u - bounds.upper) / bounds.radius
    return excess.max(axis=1) if len(u) else np.zeros(0)


def contraction_margins(
    result: SimulationResult,
    model: Any,
    trajectory: Trajectory,
    *,
    Kp: ArrayLike = 1.0,
    Kd: ArrayLike = 1.0,
    auxiliary: str = "saturated",
    box: ThrustBox | ArrayLike | None = None,
) -> FloatArray:
    """The relative margin of (12e) at each step, from the recorded states with the NumPy law.

    Parameters
    ----------
    result : SimulationResult
        The run.
    model : VehicleModel
        The controller's (nominal) model, which (12e) is written with.
    trajectory : Trajectory
        The reference.
    Kp, Kd : array_like
        The law's gains (the controller's; default 1).
    auxiliary : str
        ``"saturated"`` (``h_aux = h_sat``, the LMPC's default) or ``"unsaturated"`` (``h``).
    box : ThrustBox or array_like, optional
        The controller's box (for ``h_sat`` and the scale), default the model's bounds.

    Returns
    -------
    ndarray, shape (steps,)
        ``g(x_k) (u_k - h_aux(x_k)) / sum_i |g_i| reach_i``: at most ``CONTRACTION_RTOL``
        where (12e) holds.
    """
    result, bounds = _result(result), _box(model, box)
    if auxiliary not in AUXILIARIES:
        raise InvalidArgumentError(f"auxiliary must be one of {AUXILIARIES}, got {auxiliary!r}")
    steps = result.steps
    if steps == 0:
        return np.zeros(0)
    law = Backstepping(as_vehicle_model("model", model), trajectory, Kp, Kd)
    h, g = law.auxiliary(np.asarray(result.x[:steps], dtype=float), np.asarray(result.t[:steps], dtype=float))
    h_aux = bounds.clip(h) if auxiliary == "saturated" else h
    u = np.asarray(result.thrust, dtype=float)
    scale = np.abs(g) @ bounds.reach
    violation = np.einsum("ki,ki->k", g, u - h_aux)
    return np.divide(violation, scale, out=np.zeros(steps), where=scale > 0.0)


def _first_failure(constraint: str, result: SimulationResult, margins: FloatArray, bound: float) -> None:
    failing = np.flatnonzero(~(margins <= bound))  # NaN fails too
    if failing.size:
        k = int(failing[0])
        raise ConstraintViolation(constraint, k, float(result.t[k]), float(margins[k]), bound, int(failing.size))


def assert_thrust_within_box(result: SimulationResult, model: Any, box: ThrustBox | ArrayLike | None = None) -> None:
    """Every applied thrust lies in the box (12d), exactly (the certification clips to it).

    Parameters
    ----------
    result : SimulationResult
        The run.
    model : VehicleModel
        The controller's model (its thrust bounds, unless ``box`` is given).
    box : ThrustBox or array_like, optional
        The controller's box (``lmpc.box``), or a symmetric bound ``u_max`` [N].

    Raises
    ------
    ConstraintViolation
        At the first step whose thrust leaves the box, with its time and relative excess.
    """
    _first_failure("the thrust box (12d)", result, box_margins(result, model, box), 0.0)


def assert_contraction(
    result: SimulationResult,
    model: Any,
    trajectory: Trajectory,
    *,
    Kp: ArrayLike = 1.0,
    Kd: ArrayLike = 1.0,
    auxiliary: str = "saturated",
    box: ThrustBox | ArrayLike | None = None,
    rtol: float = CONTRACTION_RTOL,
) -> None:
    """(12e) holds at every step: ``g (u_0 - h_aux) <= rtol sum_i |g_i| reach_i``.

    Parameters
    ----------
    result : SimulationResult
        The run.
    model : VehicleModel
        The controller's (nominal) model.
    trajectory : Trajectory
        The reference.
    Kp, Kd : array_like
        The law's gains (the controller's; default 1).
    auxiliary : str
        ``"saturated"`` (``h_sat``, the LMPC's default) or ``"unsaturated"`` (``h``).
    box : ThrustBox or array_like, optional
        The controller's box, default the model's bounds.
    rtol : float
        The relative tolerance, the certification's by default (1e-9).

    Raises
    ------
    ConstraintViolation
        At the first step where (12e) fails, with its time and margin.
    """
    margins = contraction_margins(result, model, trajectory, Kp=Kp, Kd=Kd, auxiliary=auxiliary, box=box)
    _first_failure("the contraction constraint (12e)", result, margins, float(rtol))


@dataclass(frozen=True)
class ConstraintReport:
    """The margins of a run's constraints at every step (:func:`constraint_report`).

    Attributes
    ----------
    t : ndarray, shape (steps,)
        The times [s].
    margins : dict of str to ndarray
        Constraint -> its relative margin per step (``box``, ``contraction``), and for each
        user constraint (:mod:`lmpc_cvx.constraints`) its violation on the applied thrust
        beyond its tolerance (NaN at a step that solved nothing).
    bounds : dict of str to float
        Constraint -> the largest margin that satisfies it.
    """

    t: FloatArray
    margins: dict[str, FloatArray]
    bounds: dict[str, float]

    def failures(self) -> dict[str, int]:
        """Constraint -> the number of steps where it fails."""
        return {name: int(np.sum(~(m <= self.bounds[name]))) for name, m in self.margins.items()}

    def rows(self) -> list[dict[str, float]]:
        """One dictionary a step: ``step``, ``t`` and each margin."""
        return [
            {"step": k, "t": float(t), **{name: float(m[k]) for name, m in self.margins.items()}}
            for k, t in enumerate(self.t)
        ]

    def table(self, every: int = 1) -> str:
        """The margins as a text table, every ``every``-th step and every failing one.

        Parameters
        ----------
        every : int
            The stride of the steps shown (failing steps are always shown).

        Returns
        -------
        str
            A header line and a line a step shown.
        """
        names = list(self.margins)
        lines = [f"{'step':>6} {'t [s]':>9} " + " ".join(f"{n:>12}" for n in names)]
        failing = np.zeros(len(self.t), dtype=bool)
        for name, m in self.margins.items():
            failing |= ~(m <= self.bounds[name])
        for k, t in enumerate(self.t):
            if k % max(int(every), 1) == 0 or failing[k]:
                cells = " ".join(f"{self.margins[n][k]:12.3e}" for n in names)
                lines.append(f"{k:6d} {t:9.3f} {cells}" + ("  FAILS" if failing[k] else ""))
        return "\n".join(lines)


def constraint_report(
    result: SimulationResult,
    model: Any,
    trajectory: Trajectory,
    *,
    Kp: ArrayLike = 1.0,
    Kd: ArrayLike = 1.0,
    auxiliary: str = "saturated",
    box: ThrustBox | ArrayLike | None = None,
) -> ConstraintReport:
    """The margins of (12d) and (12e) at every step of ``result``.

    Parameters
    ----------
    result : SimulationResult
        The run.
    model : VehicleModel
        The controller's (nominal) model.
    trajectory : Trajectory
        The reference.
    Kp, Kd : array_like
        The law's gains.
    auxiliary : str
        ``"saturated"`` or ``"unsaturated"``.
    box : ThrustBox or array_like, optional
        The controller's box, default the model's bounds.

    Returns
    -------
    ConstraintReport
        ``print(report.table(every=10))`` shows them; ``report.failures()`` counts the
        failing steps.
    """
    result = _result(result)
    margins = {
        "box": box_margins(result, model, box),
        "contraction": contraction_margins(result, model, trajectory, Kp=Kp, Kd=Kd, auxiliary=auxiliary, box=box),
    }
    bounds = {"box": 0.0, "contraction": CONTRACTION_RTOL}
    for name in recorded_constraints(result):  # the user's, on the applied thrust, beyond their tolerance
        margins[name] = user_margins(result, name, "applied")
        bounds[name] = 0.0
    return ConstraintReport(t=np.asarray(result.t[: result.steps], dtype=float), margins=margins, bounds=bounds)
