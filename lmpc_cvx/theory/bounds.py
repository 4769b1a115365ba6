"""Assumption 1, Proposition 1, Proposition 2 and Lemma 1 of the paper as numbers.

* :func:`trajectory_bounds` -- Assumption 1's bounds of ``p`` and its derivatives, numerically;
* :func:`reference_bounds` -- Proposition 1, eq. (11a)-(11c), next to the sampled maxima
  (with the corrected bounds of ``|psi_d'|`` and ``|psi_d''|``, :func:`psi_d_bounds`);
* :func:`force_limit` -- Proposition 2, eq. (26), for per-thruster (asymmetric) bounds;
* :func:`coriolis_damping_bounds` -- Lemma 1, eq. (29)-(30), for any planar vehicle.

The corrections to the printed formulas, and what the proofs assume of a general vehicle, are
described in :mod:`lmpc_cvx.theory`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from .._validation import FloatArray, as_count, as_interval, as_positive
from ..errors import AssumptionViolationError, InvalidArgumentError
from ..reference import MIN_REFERENCE_SPEED, Trajectory, as_trajectory, augmented_reference
from ..vehicles import FalconModel, VehicleModel
from ..vehicles.model import as_vehicle_model

#: ``sqrt(2)``: in the plane ``||a||_inf <= ||a||_2 <= sqrt(2) ||a||_inf``, the factor of the paper's bounds
SQRT2 = math.sqrt(2.0)

#: relative threshold below which ``min ||p'(t)||_inf`` counts as zero (Assumption 1)
_SPEED_RTOL = 1e-6


def _check_samples(samples: Any, t0: float, t1: float) -> int:
    if samples is None:
        return max(4001, math.ceil(100.0 * (t1 - t0)) + 1)
    return as_count("samples", samples, minimum=3)


# --- numerical extrema on a grid, refined ---------------------------------------------------------
def _extremum(
    fun: Callable[[FloatArray], FloatArray], t0: float, t1: float, samples: int, *, maximize: bool, refine: int = 8
) -> tuple[float, float]:
    """Extremum of a vectorized scalar function of time on ``[t0, t1]``: ``(value, time)``.

    The function is sampled on ``samples`` equidistant points; the ``refine`` best local
    extrema of the grid are then polished by a bounded scalar minimizer on the bracket of
    their two neighbours. The result is never worse than the best grid sample.
    """
    grid = np.linspace(t0, t1, samples)
    sign = -1.0 if maximize else 1.0
    g = sign * np.asarray(fun(grid), dtype=float)
    left = np.concatenate(([True], g[1:] <= g[:-1]))
    right = np.concatenate((g[:-1] <= g[1:], [True]))
    local = np.flatnonzero(left & right)
    best = local[np.argsort(g[local], kind="stable")[:refine]]
    k = int(np.argmin(g))
    value, when = float(g[k]), float(grid[k])
    for i in best:
        lo, hi = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, samples - 1)])

        # in the offset from the bracket's left end, so that the minimizer's relative
        # tolerance (sqrt(eps) |x|) acts on the bracket's width, not on the time itself
        def scalar(tau: float, lo: float = lo) -> float:
            return float(sign * np.asarray(fun(np.array([lo + tau])), dtype=float)[0])

        res = minimize_scalar(scalar, bounds=(0.0, hi - lo), method="bounded", options={"xatol": 1e-12 * (hi - lo)})
        if res.fun < value:
            value, when = float(res.fun), lo + float(res.x)
    return sign * value, when


def _linf(a: FloatArray) -> FloatArray:
    return np.abs(a).max(axis=-1)


# --- Assumption 1 ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrajectoryBounds:
    """Assumption 1's bounds of a trajectory on ``[t0, t1]``, all in the infinity norm.

    Attributes
    ----------
    t0, t1 : float
        The span [s].
    p_bar : float
        ``max ||p(t)||_inf``.
    p1_lo, p1_hi : float
        ``min`` and ``max`` of ``||p'(t)||_inf``; Assumption 1 requires ``p1_lo > 0``.
    p2_hi, p3_hi : float
        ``max ||p''(t)||_inf`` and ``max ||p'''(t)||_inf``.
    t_p1_lo : float
        A time at which ``||p'||_inf`` is smallest.
    samples : int
        The size of the sampling grid.
    """

    t0: float
    t1: float
    p_bar: float
    p1_lo: float
    p1_hi: float
    p2_hi: float
    p3_hi: float
    t_p1_lo: float
    samples: int


def trajectory_bounds(trajectory: Trajectory, t0: float, t1: float, samples: int | None = None) -> TrajectoryBounds:
    """Assumption 1's bounds ``p_bar``, ``p1_lo``, ``p1_hi``, ``p2_hi``, ``p3_hi`` on ``[t0, t1]``.

    Computed numerically: ``||p^(k)(t)||_inf`` is sampled on a grid of ``samples`` points and
    refined near its extrema with a bounded scalar minimizer (a sampled maximum of a smooth
    function is then exact to the minimizer's tolerance).

    Parameters
    ----------
    trajectory : Trajectory
        The planar reference ``p(t)``.
    t0, t1 : float
        The time span, ``t1 > t0``.
    samples : int or None
        Grid size; default ``max(4001, 100 (t1 - t0) + 1)``.

    Returns
    -------
    TrajectoryBounds

    Raises
    ------
    AssumptionViolationError
        If ``||p'(t)||_inf`` vanishes in the span (``p1_lo = 0``): the heading ``psi_d`` of
        eq. (7) is then undefined. The message names the time.
    """
    trajectory = as_trajectory("trajectory", trajectory)
    t0, t1 = as_interval(t0, t1)
    n = _check_samples(samples, t0, t1)
    p_bar, _ = _extremum(lambda t: _linf(trajectory.p(t)), t0, t1, n, maximize=True)
    p1_hi, _ = _extremum(lambda t: _linf(trajectory.dp(t)), t0, t1, n, maximize=True)
    p1_lo, t_lo = _extremum(lambda t: _linf(trajectory.dp(t)), t0, t1, n, maximize=False)
    # ||p'||_2 <= sqrt(2) ||p'||_inf: below MIN_REFERENCE_SPEED / sqrt(2) the speed is below it too
    if p1_lo <= _SPEED_RTOL * max(p1_hi, 1e-300) or SQRT2 * p1_lo < MIN_REFERENCE_SPEED:
        raise AssumptionViolationError(
            f"trajectory {trajectory.name!r} violates Assumption 1: ||p'(t)||_inf = {p1_lo:.3g} vanishes at "
            f"t = {t_lo:.6g} s, so p1_lo > 0 fails and psi_d of eq. (7) is undefined"
        )
    p2_hi, _ = _extremum(lambda t: _linf(trajectory.ddp(t)), t0, t1, n, maximize=True)
    p3_hi, _ = _extremum(lambda t: _linf(trajectory.dddp(t)), t0, t1, n, maximize=True)
    return TrajectoryBounds(t0, t1, p_bar, p1_lo, p1_hi, p2_hi, p3_hi, t_lo, n)


# --- Proposition 1 --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceBounds:
    """Proposition 1's bounds (11a)-(11c) of ``eta_d``, ``eta_d'``, ``eta_d''``, and the sampled maxima.

    Attributes
    ----------
    trajectory : TrajectoryBounds
        Assumption 1's bounds they rest on.
    printed : bool
        ``True`` if the formulas are the paper's as printed (see :mod:`lmpc_cvx.theory`).
    eta_d_bar, eta_d1_bar, eta_d2_bar : float
        The analytic bounds of ``||eta_d||_inf``, ``||eta_d'||_inf``, ``||eta_d''||_inf``.
    psi_d1_bar, psi_d2_bar : float
        The bounds of ``|psi_d'|`` and ``|psi_d''|`` inside (11b) and (11c).
    eta_d_max, eta_d1_max, eta_d2_max, psi_d1_max, psi_d2_max : float
        The same quantities' numerical maxima over the span (from :func:`augmented_reference`),
        so that ``bar / max`` shows how conservative each bound is.
    """

    trajectory: TrajectoryBounds
    printed: bool
    eta_d_bar: float
    eta_d1_bar: float
    eta_d2_bar: float
    psi_d1_bar: float
    psi_d2_bar: float
    eta_d_max: float
    eta_d1_max: float
    eta_d2_max: float
    psi_d1_max: float
    psi_d2_max: float

    @property
    def dominates(self) -> bool:
        """Whether every analytic bound is at least the sampled maximum it bounds."""
        pairs = (
            (self.eta_d_bar, self.eta_d_max),
            (self.eta_d1_bar, self.eta_d1_max),
            (self.eta_d2_bar, self.eta_d2_max),
            (self.psi_d1_bar, self.psi_d1_max),
            (self.psi_d2_bar, self.psi_d2_max),
        )
        return all(bar >= peak for bar, peak in pairs)


def psi_d_bounds(bounds: TrajectoryBounds, *, printed: bool = False) -> tuple[float, float]:
    """Bounds of ``|psi_d'| = |r_d|`` (eq. 7) and ``|psi_d''|`` (eq. 10) from Assumption 1.

    Parameters
    ----------
    bounds : TrajectoryBounds
        The trajectory's Assumption-1 bounds.
    printed : bool
        ``False`` (default): the correct bounds ``sqrt(2) p2_hi / p1_lo`` and
        ``sqrt(2) p3_hi / p1_lo + 2 p2_hi^2 / p1_lo^2`` (see :mod:`lmpc_cvx.theory`).
        ``True``: the paper's ``p1_hi p2_hi / p1_lo^2`` and
        ``p1_hi p3_hi / p1_lo^2 + 2 p1_hi^2 p2_hi^2 / p1_lo^2`` as printed after (10); the
        second is dimensionally inconsistent and neither is an upper bound in general.
    """
    if not isinstance(bounds, TrajectoryBounds):
        raise InvalidArgumentError(f"bounds must be a TrajectoryBounds, got {type(bounds).__name__}")
    lo, p1, p2, p3 = bounds.p1_lo, bounds.p1_hi, bounds.p2_hi, bounds.p3_hi
    if printed:
        return p1 * p2 / lo**2, p1 * p3 / lo**2 + 2.0 * p1**2 * p2**2 / lo**2
    return SQRT2 * p2 / lo, SQRT2 * p3 / lo + 2.0 * p2**2 / lo**2


def reference_bounds(
    trajectory: Trajectory, t0: float, t1: float, *, printed: bool = False, samples: int | None = None
) -> ReferenceBounds:
    """Proposition 1: the bounds (11a)-(11c) of the augmented reference on ``[t0, t1]``.

    ``eta_d_bar = max(p_bar, pi)`` (11a), ``eta_d1_bar = max(p1_hi, |psi_d'|_bar)`` (11b) and
    ``eta_d2_bar = max(p2_hi, |psi_d''|_bar)`` (11c), with the bounds of :func:`psi_d_bounds`,
    next to the numerical maxima of ``||eta_d||_inf``, ``||eta_d'||_inf``, ``||eta_d''||_inf``,
    ``|psi_d'|`` and ``|psi_d''|`` over the span (sampled and refined like
    :func:`trajectory_bounds`).

    Parameters
    ----------
    trajectory : Trajectory
        The planar reference.
    t0, t1 : float
        The time span.
    printed : bool
        Use the paper's formulas after (10) as printed instead of the correct ones.
    samples : int or None
        Grid size (see :func:`trajectory_bounds`).
    """
    tb = trajectory_bounds(trajectory, t0, t1, samples)
    psi1, psi2 = psi_d_bounds(tb, printed=bool(printed))
    model = FalconModel()  # eta_d and its derivatives do not depend on the vehicle

    def ref(t: FloatArray) -> Any:
        return augmented_reference(model, trajectory, t)

    n, a, b = tb.samples, tb.t0, tb.t1
    eta_max, _ = _extremum(lambda t: _linf(ref(t).eta), a, b, n, maximize=True)
    eta1_max, _ = _extremum(lambda t: _linf(ref(t).eta_dot), a, b, n, maximize=True)
    eta2_max, _ = _extremum(lambda t: _linf(ref(t).eta_ddot), a, b, n, maximize=True)
    psi1_max, _ = _extremum(lambda t: np.abs(ref(t).eta_dot[..., 2]), a, b, n, maximize=True)
    psi2_max, _ = _extremum(lambda t: np.abs(ref(t).eta_ddot[..., 2]), a, b, n, maximize=True)
    return ReferenceBounds(
        trajectory=tb,
        printed=bool(printed),
        eta_d_bar=max(tb.p_bar, math.pi),
        eta_d1_bar=max(tb.p1_hi, psi1),
        eta_d2_bar=max(tb.p2_hi, psi2),
        psi_d1_bar=psi1,
        psi_d2_bar=psi2,
        eta_d_max=eta_max,
        eta_d1_max=eta1_max,
        eta_d2_max=eta2_max,
        psi_d1_max=psi1_max,
        psi_d2_max=psi2_max,
    )


# --- Proposition 2 --------------------------------------------------------------------------------
def force_limit(model: VehicleModel) -> float:
    """Proposition 2, eq. (26), per thruster: ``tau_max = min_i min(u_hi_i, -u_lo_i) / ||row_i(B^+)||_1``.

    Any generalized force with ``||tau||_inf <= tau_max`` is allocated by ``u = B^+ tau`` (eq.
    27-28) inside ``thrust_lower <= u <= thrust_upper``, as
    ``|u_i| <= ||row_i(B^+)||_1 ||tau||_inf <= min(u_hi_i, -u_lo_i)``; a vertex of the cube
    reaches the bound, so it is the largest such ``tau_max``. With the bounds ``+-u_max`` of
    Assumption 2 (the Falcon) it is the paper's ``u_max / ||B^+||_inf``, bit for bit (rounded
    division is monotone). Cross-checked against ``model.tau_max``.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.

    Returns
    -------
    float
        ``tau_max`` [N].
    """
    model = as_vehicle_model("model", model)
    reach = np.minimum(np.asarray(model.thrust_upper, dtype=float), -np.asarray(model.thrust_lower, dtype=float))
    tau_max = float(np.min(reach / np.abs(model.B_pinv).sum(axis=1)))
    if not math.isclose(tau_max, model.tau_max, rel_tol=1e-12):  # pragma: no cover - same formula
        raise AssertionError(f"force_limit {tau_max!r} disagrees with {type(model).__name__}.tau_max {model.tau_max!r}")
    return tau_max


# --- Lemma 1 --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CoriolisDampingBounds:
    """Lemma 1: ``||C(v)||_inf <= c_bar`` (29) and ``||D(v)||_inf <= d_bar`` (30).

    Attributes
    ----------
    c_bar : float
        The bound (29) of ``||C(v)||_inf``.
    d_bar : float
        The bound (30) of ``||D(v)||_inf``.
    v_bar : float
        The velocity bound (35) they rest on.
    m_bar : float
        ``||M||_inf``, the bound of ``||M a||_inf / ||a||_inf`` used in (39); for a diagonal ``M``
        its largest entry, the ``m_bar`` of P-1.
    d1_bar : float
        ``||D_linear||_inf``; ``max(|Xu|, |Yv|, |Nr|)`` for a diagonal ``D_linear``.
    d2_bar : float
        ``max(D_quadratic)``, i.e. ``max(Du, Dv, Dr)``.
    gamma0_norm : float
        The ``||gamma(0)||_2`` (or ``rho``) they were evaluated at.
    mc_bar : float
        ``max(||M_1,:||_1, ||M_2,:||_1)`` (surge and sway rows of ``M``, the only ones ``C``
        contains), ``c_bar = 2 mc_bar v_bar``; ``0`` without ``C`` (``coriolis=False``).
    """

    c_bar: float
    d_bar: float
    v_bar: float
    m_bar: float
    d1_bar: float
    d2_bar: float
    gamma0_norm: float
    mc_bar: float


def coriolis_damping_bounds(model: VehicleModel, eta_d1_bar: float, gamma0_norm: float) -> CoriolisDampingBounds:
    """Lemma 1, eq. (29)-(30), with the velocity bound (35), for any planar vehicle.

    ``c_bar = 2 mc_bar v_bar`` and ``d_bar = d1_bar + d2_bar v_bar`` with
    ``v_bar = sqrt(2) eta_d1_bar + 2 sqrt(2) g`` (35) and ``g = gamma0_norm``:

    * ``C(v) = [[0, 0, -a_2], [0, 0, a_1], [a_2, -a_1, 0]]`` with ``a = M v``, so
      ``||C(v)||_inf = |a_1| + |a_2| <= (||M_1,:||_1 + ||M_2,:||_1) ||v||_inf
      <= 2 mc_bar ||v||_inf``, ``mc_bar = max(||M_1,:||_1, ||M_2,:||_1)``. For the Falcon's
      diagonal ``M`` ``mc_bar = max(Mu, Mv) = Mv = m_bar``: the paper's
      ``c_bar = 2 sqrt(2) m_bar eta_d1_bar + 4 sqrt(2) m_bar g``, bit for bit (the tighter
      ``(Mu + Mv) v_bar`` is not used, to keep the paper's numbers). ``c_bar = 0`` with
      ``coriolis=False``.
    * ``D(v) = D_linear + diag(D_quadratic |v|)``, so
      ``||D(v)||_inf <= ||D_linear||_inf + max(D_quadratic) ||v||_inf``; for a diagonal
      ``D_linear`` this is (30) with ``d1_bar = max(|Xu|, |Yv|, |Nr|)``,
      ``d2_bar = max(Du, Dv, Dr)``.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    eta_d1_bar : float
        Proposition 1's bound of ``||eta_d'||_inf`` (11b).
    gamma0_norm : float
        As printed, ``||gamma(0)||_2``, standing for ``sup_t ||gamma(t)||_2`` by eq. (31). A
        rigorous bound needs the bound ``rho`` of ``||eta~||_inf`` and ``||s||_inf`` instead,
        ``rho = transient_factor(model, Kp) ||gamma(0)||_2`` (see :mod:`lmpc_cvx.theory`).

    Returns
    -------
    CoriolisDampingBounds
    """
    model = as_vehicle_model("model", model)
    eta1 = as_positive("eta_d1_bar", eta_d1_bar, allow_zero=True)
    g = as_positive("gamma0_norm", gamma0_norm, allow_zero=True)
    rows = np.abs(np.asarray(model.M, dtype=float)).sum(axis=1)  # ||M_i,:||_1
    m_bar = float(rows.max())  # ||M||_inf
    mc = float(max(rows[0], rows[1])) if model.vehicle.coriolis else 0.0
    d1 = float(np.abs(np.asarray(model.D_linear, dtype=float)).sum(axis=1).max())  # ||D_linear||_inf
    d2 = float(np.max(model.D_quadratic))
    v_bar = SQRT2 * eta1 + 2.0 * SQRT2 * g  # eq. (35)
    return CoriolisDampingBounds(
        c_bar=2.0 * mc * v_bar,  # ||C(v)||_inf <= (|M_1,:| + |M_2,:|) ||v||_inf <= 2 mc_bar ||v||_inf
        d_bar=d1 + d2 * v_bar,
        v_bar=v_bar,
        m_bar=m_bar,
        d1_bar=d1,
        d2_bar=d2,
        gamma0_norm=g,
        mc_bar=mc,
    )
