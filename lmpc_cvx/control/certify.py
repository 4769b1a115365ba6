"""Certified application of an optimizer's first thrust (bounds (12d), contraction (12e)).

An MPC answer is applied only if it satisfies ``lower_i <= u_i <= upper_i`` exactly and
``g(x) (u_0 - h_aux(x)) <= 0`` to a relative ``1e-9``; otherwise the auxiliary law
``h_sat(x)`` is applied, which satisfies both by construction when ``h_aux = h_sat``
(the default), and the reason is recorded (with the paper's unsaturated ``h_aux = h``,
see :func:`fallback_thrust`). Shared by the LMPC and the nonlinear reference.
"""

from __future__ import annotations

import numpy as np

from .._validation import FloatArray, all_finite
from ..formulation.problem import Contraction
from ..thrust import ThrustBox, as_box

#: relative tolerance of the contraction check: g (u - h) <= CONTRACTION_RTOL * sum|g_i| reach_i
#: (``reach_i = max(|lower_i|, upper_i)``, ``u_max,i`` for a symmetric box)
CONTRACTION_RTOL = 1e-9
#: a bound violation up to this fraction of the box's half-width is projected away; more is rejected
BOUND_PROJECTION_RTOL = 1e-5
#: a contraction violation up to this fraction of sum|g_i| reach_i is projected away; more is rejected
REPAIR_RTOL = 1e-4


class FallbackReason:
    """Why a step applied ``h_sat(x)`` instead of the optimizer's answer."""

    SOLVER_ERROR = "solver-error"
    INFEASIBLE = "infeasible"
    NOT_SOLVED = "not-solved"  #: max iterations, time limit, numerical trouble, unknown status
    NON_FINITE = "non-finite"
    WRONG_SIZE = "wrong-size"
    BOUNDS = "bounds"
    CONTRACTION = "contraction"
    TIME_BUDGET = "time-budget"
    PREDICTION = "prediction"  #: the warm-start rollout or its linearization overflowed
    MALFORMED = "malformed"  #: the backend's answer is not a well-formed QPSolution


def certify(
    thrust: FloatArray,
    contraction: Contraction | None,
    h_sat: FloatArray,
    bounds: ThrustBox | FloatArray,
) -> tuple[FloatArray, str | None, bool]:
    """Return ``(thrust, fallback_reason, repaired)`` for a candidate first thrust.

    A bound excess up to ``BOUND_PROJECTION_RTOL`` of the box's half-width (solver
    tolerance) is clipped; a contraction excess up to ``REPAIR_RTOL`` (relative) is removed
    by the Euclidean projection onto the box intersected with (12e) (never empty when
    ``h_aux = h_sat``, which lies in it). ``repaired`` tells whether either happened. A
    rejected candidate is replaced by :func:`fallback_thrust`.
    ``contraction=None`` skips (12e) (the plain MPC).

    Parameters
    ----------
    thrust : ndarray, shape (n,)
        The optimizer's first thrust ``u_0`` [N], the candidate; any array is accepted (one of the wrong
        shape or with non-finite entries is rejected).
    contraction : Contraction or None
        (12e) at the measured state, ``g (u_0 - h_aux) <= 0``; ``None`` skips it.
    h_sat : ndarray, shape (n,)
        ``h_sat(x) = clip(h(x), lower, upper)`` at the measured state [N].
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].

    Returns
    -------
    thrust : ndarray, shape (n,)
        The thrust to apply [N]: the candidate (possibly repaired) or the fallback.
    fallback_reason : str or None
        A :class:`FallbackReason` value when the candidate was rejected, ``None`` when accepted.
    repaired : bool
        Whether an accepted candidate was clipped onto the box or projected onto (12e).
    """
    box = as_box(bounds)
    u0 = np.asarray(thrust, dtype=float)
    if u0.shape != h_sat.shape:
        return fallback_thrust(contraction, h_sat, box), FallbackReason.WRONG_SIZE, False
    if not all_finite(u0):
        return fallback_thrust(contraction, h_sat, box), FallbackReason.NON_FINITE, False
    excess = box.excess(u0)
    if (excess > BOUND_PROJECTION_RTOL * box.radius).any():
        return fallback_thrust(contraction, h_sat, box), FallbackReason.BOUNDS, False
    repaired = bool((excess > 0).any())
    u = box.clip(u0)
    if contraction is None:
        return u, None, repaired
    tol = CONTRACTION_RTOL * contraction.scale(box)
    violation = contraction.violation(u)
    if violation <= tol:
        return u, None, repaired
    if violation > REPAIR_RTOL * max(contraction.scale(box), 1e-300):
        return fallback_thrust(contraction, h_sat, box), FallbackReason.CONTRACTION, False  # not rounding
    u = _project(u, contraction, box, 0.5 * tol)
    if contraction.violation(u) <= tol and box.contains(u):
        return u, None, True
    return fallback_thrust(contraction, h_sat, box), FallbackReason.CONTRACTION, False


def fallback_thrust(contraction: Contraction | None, h_sat: FloatArray, bounds: ThrustBox | FloatArray) -> FloatArray:
    """The thrust applied when the optimizer's answer is rejected.

    ``h_sat(x)``, which satisfies the bounds and, with the default auxiliary law
    ``h_aux = h_sat``, (12e) by construction. With the paper's unsaturated
    ``h_aux = h`` it may violate (12e); then the projection of ``h_sat`` onto the box
    intersected with (12e), or, if that set is empty, the box vertex that makes
    ``dV2/dt`` as negative as the thrusters can (:meth:`ThrustBox.most_contracting_vertex`,
    ``-u_max sign(g)`` for a symmetric box).

    Parameters
    ----------
    contraction : Contraction or None
        (12e) at the measured state; ``None`` (no contraction constraint) returns ``h_sat``.
    h_sat : ndarray, shape (n,)
        ``h_sat(x) = clip(h(x), lower, upper)`` at the measured state [N].
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].

    Returns
    -------
    ndarray, shape (n,)
        The fallback thrust [N] (a new array), inside the box.
    """
    if contraction is None:
        return h_sat.copy()
    box = as_box(bounds)
    tol = CONTRACTION_RTOL * contraction.scale(box)
    if contraction.violation(h_sat) <= tol:
        return h_sat.copy()
    vertex = box.most_contracting_vertex(contraction.g)
    if contraction.violation(vertex) > tol:
        return vertex
    u = _project(h_sat, contraction, box, 0.5 * tol)
    return u if contraction.violation(u) <= tol else vertex


def _project(u: FloatArray, contraction: Contraction, box: ThrustBox, slack: float) -> FloatArray:
    """Euclidean projection of ``u`` onto ``{lower <= v <= upper, g (v - h_aux) <= slack}``.

    The projection is ``v(lam) = clip(u - lam g, lower, upper)`` for the smallest
    ``lam >= 0`` that satisfies the half-space; ``g v(lam)`` is non-increasing in
    ``lam``, so bisection finds it. Used only for violations within solver tolerance.
    """
    g = contraction.g

    def excess(lam: float) -> float:
        return contraction.violation(box.clip(u - lam * g)) - slack

    gg = float(g @ g)
    if gg == 0.0:
        return u
    hi = 2.0 * contraction.scale(box) / gg  # moves g v across the whole box
    for _ in range(60):
        if excess(hi) <= 0.0:
            break
        hi *= 2.0
    lo = 0.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return box.clip(u - hi * g)
