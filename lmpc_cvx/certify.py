"""Certified application of an optimizer's first thrust (bounds (12d), contraction (12e)).

An MPC answer is applied only if it satisfies ``|u_i| <= u_max,i`` exactly and
``g(x) (u_0 - h_aux(x)) <= 0`` to a relative ``1e-9``; otherwise the auxiliary law
``h_sat(x)`` is applied, which satisfies both by construction, and the reason is
recorded. Shared by the LMPC and the nonlinear reference.
"""

from __future__ import annotations

import numpy as np

from ._validation import FloatArray
from .formulation import Contraction

#: relative tolerance of the contraction check: g (u - h) <= CONTRACTION_RTOL * sum|g_i| u_max,i
CONTRACTION_RTOL = 1e-9
#: a bound violation up to this fraction of u_max is projected away; more is rejected
BOUND_PROJECTION_RTOL = 1e-5


class FallbackReason:
    """Why a step applied ``h_sat(x)`` instead of the optimizer's answer."""

    SOLVER_ERROR = "solver-error"
    INFEASIBLE = "infeasible"
    NOT_SOLVED = "not-solved"  #: max iterations, time limit, numerical trouble, unknown status
    NON_FINITE = "non-finite"
    WRONG_SIZE = "wrong-size"
    BOUNDS = "bounds"
    CONTRACTION = "contraction"


def certify(
    u0: FloatArray,
    contraction: Contraction | None,
    h_sat: FloatArray,
    u_max: FloatArray,
) -> tuple[FloatArray, str | None, bool]:
    """Return ``(thrust, fallback_reason, repaired)`` for a candidate first thrust ``u0``.

    A bound excess up to ``BOUND_PROJECTION_RTOL * u_max`` (solver tolerance) is clipped;
    a contraction excess within solver tolerance is removed by a few alternating
    projections onto the half-space (12e) and the box. ``repaired`` tells whether either
    happened. ``contraction=None`` skips (12e) (the plain MPC).
    """
    u0 = np.asarray(u0, dtype=float)
    if u0.shape != h_sat.shape:
        return h_sat.copy(), FallbackReason.WRONG_SIZE, False
    if not np.all(np.isfinite(u0)):
        return h_sat.copy(), FallbackReason.NON_FINITE, False
    excess = np.abs(u0) - u_max
    if np.any(excess > BOUND_PROJECTION_RTOL * u_max):
        return h_sat.copy(), FallbackReason.BOUNDS, False
    repaired = bool(np.any(excess > 0))
    u = np.clip(u0, -u_max, u_max)
    if contraction is None:
        return u, None, repaired
    tol = CONTRACTION_RTOL * contraction.scale(u_max)
    g = contraction.g
    gg = float(g @ g)
    for _ in range(4):
        violation = contraction.violation(u)
        if violation <= tol:
            return u, None, repaired
        if gg == 0.0 or violation > 1e-4 * max(contraction.scale(u_max), 1e-300):
            break  # zero row, or far beyond any solver tolerance: not a rounding issue
        repaired = True
        u = np.clip(u - (violation + 0.5 * tol) / gg * g, -u_max, u_max)
    return h_sat.copy(), FallbackReason.CONTRACTION, False


def contraction_satisfied(thrust: FloatArray, contraction: Contraction, u_max: FloatArray) -> bool:
    """Whether ``thrust`` satisfies (12e) to the relative tolerance :data:`CONTRACTION_RTOL`."""
    return contraction.violation(thrust) <= CONTRACTION_RTOL * contraction.scale(u_max)
