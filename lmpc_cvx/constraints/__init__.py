"""Your own constraints of problem (12), as cvxpy expressions in its variables.

A constraint is given to the LMPC (``LMPC(..., constraints=[...])``) and added to problem (12)
as the cvxpy problem of :meth:`lmpc_cvx.LMPC.cvxpy_problem` builds it
(:mod:`lmpc_cvx.formulation.dpp`). It is either one of the ready ones below or any callable
that takes the :class:`HorizonVariables` and returns a list of cvxpy constraints (DPP: affine
in the variables, parameters only in products with constants)::

    import lmpc_cvx.constraints as lc

    lmpc = LMPC(model, trajectory, "cvxpy-osqp", constraints=[
        lc.thrust_rate(5.0),                          # |u_k - u_{k-1}| <= 5 N per step
        lc.half_plane([0.0, 1.0], 2.5),               # y <= 2.5 m at every stage 1..N
        lambda v: [v.u[:, 0] >= -10.0],               # any cvxpy constraint on the plan
    ])

The ready ones on the state (:func:`velocity_bounds`, :func:`half_plane`) are soft by default:
a nonnegative slack per row with the exact L1 penalty ``penalty * sum(slack)`` in the cost
(units of (12a) per unit of violation, by default :data:`PENALTY_FACTOR` times the largest
eigenvalue of ``Q + P``), so that the QP stays feasible when the measured state
already violates them; with a penalty above the constraint's multiplier the soft optimum is
the hard one whenever that is feasible. :func:`thrust_rate` is hard (a thrust step that cannot
be met leaves the QP infeasible and the certified fallback is applied).

Whatever the constraints, the certification keeps its meaning: the box (12d) and (12e) are
checked on the applied thrust, else the auxiliary law is applied. Each step's record says
whether each user constraint held on the plan and on the applied thrust
(:attr:`lmpc_cvx.control.base.SolverInfo.constraints`).
"""

from __future__ import annotations

from .base import (
    PENALTY_FACTOR,
    STATE_ATOL,
    THRUST_RTOL,
    Built,
    Constraint,
    HorizonVariables,
    as_constraint,
    unique_names,
)
from .ready import HalfPlane, ThrustRate, VelocityBounds, half_plane, thrust_rate, velocity_bounds

__all__ = [
    "PENALTY_FACTOR",
    "STATE_ATOL",
    "THRUST_RTOL",
    "Built",
    "Constraint",
    "HalfPlane",
    "HorizonVariables",
    "ThrustRate",
    "VelocityBounds",
    "as_constraint",
    "half_plane",
    "thrust_rate",
    "unique_names",
    "velocity_bounds",
]
