"""The paper's theory as numbers: Assumption 1, Propositions 1-2, Lemma 1, Theorem 1 and the ROA (42).

Section IV-B of the paper guarantees recursive feasibility of the LMPC (12) on the set (42) of
initial states whose ``||gamma(0)||_2 = ||col(eta~(0), s(0))||_2`` satisfies condition (36). This
module evaluates every bound of that chain for a given vehicle, trajectory and pair of gains:

* :func:`trajectory_bounds` -- Assumption 1's bounds of ``p`` and its derivatives, numerically;
* :func:`reference_bounds` -- Proposition 1, eq. (11a)-(11c), next to the sampled maxima;
* :func:`force_limit` -- Proposition 2, eq. (26);
* :func:`coriolis_damping_bounds` -- Lemma 1, eq. (29)-(30);
* :func:`condition_36`, :func:`gamma0`, :func:`region_of_attraction` -- Theorem 1 and (42);
* :func:`roa_versus_gains` -- the remark after Theorem 2 (smaller gains, larger region).

Two steps of the printed derivation are not valid as printed, and both are corrected here
(``printed=True`` reproduces the formulas as printed, for comparison):

1. **Eq. (10)-(11).** The first term of (10) must contain the *third* derivatives,
   ``(x' y''' - y' x''')/(x'^2 + y'^2)``, and the bound of the second term,
   ``2 (x'x'' + y'y'')(x'y'' - y'x'')/(x'^2 + y'^2)^2``, needs ``p1_lo^4`` (not ``p1_lo^2``) in
   the denominator when it is bounded factor by factor; the printed (11c) is not even
   dimensionally consistent. (11b) also drops the factor that the infinity norm costs. Done
   right, with ``||a||_inf <= ||a||_2 <= sqrt(2) ||a||_inf`` in the plane,

   ``|psi_d'|  <= ||p''||_2 / ||p'||_2 <= sqrt(2) p2_hi / p1_lo``,
   ``|psi_d''| <= ||p'''||_2 / ||p'||_2 + ||p''||_2^2 / ||p'||_2^2
   <= sqrt(2) p3_hi / p1_lo + 2 p2_hi^2 / p1_lo^2``

   (the second term because ``2 |a.b| |a x b| = |a|^2 |b|^2 |sin 2 theta|``).

2. **Eq. (31).** ``dV2/dt <= 0`` with ``V2 = 1/2 gamma'^T diag(Kp, M) gamma'`` does *not* give
   ``||gamma(t)||_2 <= ||gamma(0)||_2`` unless ``diag(Kp, M)`` is a multiple of the identity
   (for the Falcon ``M = diag(283.6, 593.2, 29.0)``): with ``eta~(0) = 0`` and ``s(0) != 0`` the
   error ``eta~`` grows towards ``s`` (``eta~' = -eta~ + s``) while ``s`` decays slowly, and
   ``||gamma||_2`` rises above ``||gamma(0)||_2``. What does hold, and is all that Lemma 1 and
   Theorem 1 use, is ``||eta~(t)||_inf, ||s(t)||_inf <= rho`` with

   ``rho = kappa ||gamma(0)||_2``,  ``kappa = sqrt(max(lambda_max(Kp), m_max) / m_min)``

   because ``||s(t)||_2^2 <= 2 V2(t) / m_min <= 2 V2(0) / m_min`` and ``eta~`` is a running
   average of ``s`` (``||eta~(t)||_2 <= max(||eta~(0)||_2, sup ||s||_2)``). The corrected
   condition is (36) with ``||gamma(0)||_2`` replaced by ``rho`` in (29), (30), (36) and in
   ``v_r_bar``, ``v_r1_bar``; ``kappa`` does not depend on the gains while
   ``lambda_max(Kp) <= m_max``, so the remark after Theorem 2 still holds.

All the bounds are very conservative: for the paper's Cases I and II with ``Kp = Kd = I`` the
guaranteed region is empty (the bound (39) of ``||tau||_inf`` exceeds ``tau_max`` already at
``gamma(0) = 0``), although backstepping tracks both references with a fraction of the thrust.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq, minimize_scalar

from ._validation import FloatArray, as_count, as_positive, as_weight
from .backstepping import Backstepping
from .errors import AssumptionViolationError, InvalidArgumentError
from .model import FalconModel
from .reference import Trajectory, augmented_reference

SQRT2 = math.sqrt(2.0)

#: gains of the default table of :func:`roa_versus_gains` (``Kp = Kd = k I``)
DEFAULT_GAINS: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0)

#: relative threshold below which ``min ||p'(t)||_inf`` counts as zero (Assumption 1)
_SPEED_RTOL = 1e-6


# --- argument checks ------------------------------------------------------------------------------
def _check_model(model: Any) -> FalconModel:
    if not isinstance(model, FalconModel):
        raise InvalidArgumentError(f"model must be a FalconModel, got {type(model).__name__}")
    return model


def _check_trajectory(trajectory: Any) -> Trajectory:
    if not isinstance(trajectory, Trajectory):
        raise InvalidArgumentError(f"trajectory must be a Trajectory, got {type(trajectory).__name__}")
    return trajectory


def _check_time(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise InvalidArgumentError(f"{name} must be finite, got {value!r}")
    return v


def _check_interval(t0: Any, t1: Any, names: tuple[str, str] = ("t0", "t1")) -> tuple[float, float]:
    a, b = _check_time(names[0], t0), _check_time(names[1], t1)
    if not b > a:
        raise InvalidArgumentError(
            f"{names[1]} must be greater than {names[0]}, got {names[0]}={a!r}, {names[1]}={b!r}"
        )
    return a, b


def _check_span(span: Any) -> tuple[float, float]:
    try:
        t0, t1 = span
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"span must be a pair (t0, t1), got {span!r}") from exc
    return _check_interval(t0, t1, ("span[0]", "span[1]"))


def _check_samples(samples: Any, t0: float, t1: float) -> int:
    if samples is None:
        return max(4001, math.ceil(100.0 * (t1 - t0)) + 1)
    return as_count("samples", samples, minimum=3)


def _gain_bar(K: FloatArray) -> float:
    """``k_bar`` of Theorem 1: the largest diagonal entry for diagonal gains, ``||K||_inf`` in general."""
    return float(np.abs(K).sum(axis=1).max())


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
    p_bar:
        ``max ||p(t)||_inf``.
    p1_lo, p1_hi:
        ``min`` and ``max`` of ``||p'(t)||_inf``; Assumption 1 requires ``p1_lo > 0``.
    p2_hi, p3_hi:
        ``max ||p''(t)||_inf`` and ``max ||p'''(t)||_inf``.
    t_p1_lo:
        A time at which ``||p'||_inf`` is smallest.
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
    trajectory:
        The planar reference ``p(t)``.
    t0, t1:
        The time span, ``t1 > t0``.
    samples:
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
    trajectory = _check_trajectory(trajectory)
    t0, t1 = _check_interval(t0, t1)
    n = _check_samples(samples, t0, t1)
    p_bar, _ = _extremum(lambda t: _linf(trajectory.p(t)), t0, t1, n, maximize=True)
    p1_hi, _ = _extremum(lambda t: _linf(trajectory.dp(t)), t0, t1, n, maximize=True)
    p1_lo, t_lo = _extremum(lambda t: _linf(trajectory.dp(t)), t0, t1, n, maximize=False)
    if p1_lo <= _SPEED_RTOL * max(p1_hi, 1e-300):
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
    eta_d_bar, eta_d1_bar, eta_d2_bar:
        The analytic bounds of ``||eta_d||_inf``, ``||eta_d'||_inf``, ``||eta_d''||_inf``.
    psi_d1_bar, psi_d2_bar:
        The bounds of ``|psi_d'|`` and ``|psi_d''|`` inside (11b) and (11c).
    printed:
        ``True`` if the formulas are the paper's as printed (see the module docstring).
    eta_d_max, eta_d1_max, eta_d2_max, psi_d1_max, psi_d2_max:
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
    bounds:
        The trajectory's Assumption-1 bounds.
    printed:
        ``False`` (default): the correct bounds ``sqrt(2) p2_hi / p1_lo`` and
        ``sqrt(2) p3_hi / p1_lo + 2 p2_hi^2 / p1_lo^2`` (module docstring).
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
    trajectory:
        The planar reference.
    t0, t1:
        The time span.
    printed:
        Use the paper's formulas after (10) as printed instead of the correct ones.
    samples:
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
def force_limit(model: FalconModel) -> float:
    """Proposition 2, eq. (26): ``tau_max = u_max / ||B^+||_inf``.

    Any generalized force with ``||tau||_inf <= tau_max`` is allocated by ``u = B^+ tau``
    within ``|u_i| <= u_max`` (eq. 27-28). Cross-checked against ``model.tau_max``.
    """
    model = _check_model(model)
    b_plus = float(np.abs(model.B_pinv).sum(axis=1).max())
    tau_max = model.u_max / b_plus
    if not math.isclose(tau_max, model.tau_max, rel_tol=1e-12):  # pragma: no cover - same formula
        raise AssertionError(f"force_limit {tau_max!r} disagrees with FalconModel.tau_max {model.tau_max!r}")
    return tau_max


# --- Lemma 1 --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CoriolisDampingBounds:
    """Lemma 1: ``||C(v)||_inf <= c_bar`` (29) and ``||D(v)||_inf <= d_bar`` (30).

    ``v_bar`` is the velocity bound (35) they rest on, ``m_bar`` the largest entry of ``M``
    (P-1), ``d1_bar = max(|Xu|, |Yv|, |Nr|)``, ``d2_bar = max(Du, Dv, Dr)``.
    """

    c_bar: float
    d_bar: float
    v_bar: float
    m_bar: float
    d1_bar: float
    d2_bar: float
    gamma0_norm: float


def _mass_bar(model: FalconModel) -> float:
    return float(np.linalg.eigvalsh(model.M).max())


def coriolis_damping_bounds(model: FalconModel, eta_d1_bar: float, gamma0_norm: float) -> CoriolisDampingBounds:
    """Lemma 1, eq. (29)-(30), with the velocity bound (35).

    ``c_bar = 2 sqrt(2) m_bar eta_d1_bar + 4 sqrt(2) m_bar g`` and
    ``d_bar = d1_bar + d2_bar (sqrt(2) eta_d1_bar + 2 sqrt(2) g)`` with ``g = gamma0_norm``.

    Parameters
    ----------
    model:
        The vehicle.
    eta_d1_bar:
        Proposition 1's bound of ``||eta_d'||_inf`` (11b).
    gamma0_norm:
        As printed, ``||gamma(0)||_2``, standing for ``sup_t ||gamma(t)||_2`` by eq. (31). A
        rigorous bound needs the bound ``rho`` of ``||eta~||_inf`` and ``||s||_inf`` instead,
        ``rho = transient_factor(model, Kp) ||gamma(0)||_2`` (module docstring).
    """
    model = _check_model(model)
    eta1 = as_positive("eta_d1_bar", eta_d1_bar, allow_zero=True)
    g = as_positive("gamma0_norm", gamma0_norm, allow_zero=True)
    p = model.params
    m_bar = _mass_bar(model)
    d1 = max(abs(p.Xu), abs(p.Yv), abs(p.Nr))
    d2 = max(p.Du, p.Dv, p.Dr)
    v_bar = SQRT2 * eta1 + 2.0 * SQRT2 * g  # eq. (35)
    return CoriolisDampingBounds(
        c_bar=2.0 * m_bar * v_bar,  # ||C(v)||_inf <= (Mu + Mv) ||v||_inf <= 2 m_bar ||v||_inf
        d_bar=d1 + d2 * v_bar,
        v_bar=v_bar,
        m_bar=m_bar,
        d1_bar=d1,
        d2_bar=d2,
        gamma0_norm=g,
    )


# --- Theorem 1 ------------------------------------------------------------------------------------
def transient_factor(model: FalconModel, Kp: ArrayLike = 1.0) -> float:
    """``kappa`` with ``||eta~(t)||_2, ||s(t)||_2 <= kappa ||gamma(0)||_2`` under the backstepping law.

    ``kappa = sqrt(max(lambda_max(Kp), m_max) / m_min)`` from ``V2(t) <= V2(0)`` (eq. 19, 24);
    it replaces the factor 1 that eq. (31) claims (see the module docstring).
    """
    model = _check_model(model)
    K = as_weight("Kp", Kp, 3, definite=True)
    eig_m = np.linalg.eigvalsh(model.M)
    return math.sqrt(max(float(np.linalg.eigvalsh(K).max()), float(eig_m.max())) / float(eig_m.min()))


@dataclass(frozen=True)
class Condition36:
    """Theorem 1's condition (36) at one value of ``||gamma(0)||_2``.

    ``lhs = m_bar v_r1_bar + (c_bar + d_bar) v_r_bar + g_bar + sqrt(2)(kp_bar + kd_bar) rho``,
    the bound (39) of ``||tau(x(t))||_inf``; (36) holds when ``lhs <= tau_max``. ``rho`` is the
    bound of ``||eta~||_inf`` and ``||s||_inf`` used in place of ``||gamma(0)||_2``
    (``rho = ||gamma(0)||_2`` as printed, ``transient * ||gamma(0)||_2`` corrected).
    """

    gamma0_norm: float
    rho: float
    transient: float
    lhs: float
    tau_max: float
    m_bar: float
    v_r_bar: float
    v_r1_bar: float
    c_bar: float
    d_bar: float
    g_bar: float
    kp_bar: float
    kd_bar: float
    printed: bool

    @property
    def margin(self) -> float:
        """``tau_max - lhs`` [N]: positive when (36) holds with room to spare."""
        return self.tau_max - self.lhs

    @property
    def satisfied(self) -> bool:
        """Whether (36) holds."""
        return self.lhs <= self.tau_max


def _condition(
    model: FalconModel, eta1: float, eta2: float, kp_bar: float, kd_bar: float, g: float, kappa: float, printed: bool
) -> Condition36:
    rho = g * kappa
    lemma = coriolis_damping_bounds(model, eta1, rho)
    v_r = SQRT2 * (eta1 + rho)
    v_r1 = SQRT2 * eta2 + 2.0 * eta1**2 + (2.0 * SQRT2 + 6.0 * eta1) * rho + 4.0 * rho**2
    g_bar = 0.0  # the Falcon in the horizontal plane: g(eta) = 0 (docs/protocol.md)
    lhs = lemma.m_bar * v_r1 + (lemma.c_bar + lemma.d_bar) * v_r + g_bar + SQRT2 * (kp_bar + kd_bar) * rho
    return Condition36(
        gamma0_norm=g,
        rho=rho,
        transient=kappa,
        lhs=lhs,
        tau_max=force_limit(model),
        m_bar=lemma.m_bar,
        v_r_bar=v_r,
        v_r1_bar=v_r1,
        c_bar=lemma.c_bar,
        d_bar=lemma.d_bar,
        g_bar=g_bar,
        kp_bar=kp_bar,
        kd_bar=kd_bar,
        printed=printed,
    )


def condition_36(
    model: FalconModel,
    bounds: ReferenceBounds,
    Kp: ArrayLike,
    Kd: ArrayLike,
    gamma0_norm: float,
    *,
    printed: bool | None = None,
) -> Condition36:
    """Theorem 1: the left side of (36) and ``tau_max`` of (26) at ``||gamma(0)||_2 = gamma0_norm``.

    With ``v_r_bar = sqrt(2)(eta_d1_bar + rho)``,
    ``v_r1_bar = sqrt(2) eta_d2_bar + 2 eta_d1_bar^2 + (2 sqrt(2) + 6 eta_d1_bar) rho + 4 rho^2``,
    ``c_bar``, ``d_bar`` of Lemma 1 at ``rho`` and ``g_bar = 0``.

    Parameters
    ----------
    model:
        The (nominal) vehicle.
    bounds:
        Proposition 1's bounds, from :func:`reference_bounds`.
    Kp, Kd:
        The backstepping gains (matrix, diagonal or scalar); ``kp_bar = ||Kp||_inf``, the
        largest entry of a diagonal gain as in Theorem 1.
    gamma0_norm:
        ``||gamma(0)||_2 >= 0``.
    printed:
        ``True``: ``rho = ||gamma(0)||_2`` as eq. (31) claims. ``False``: the valid
        ``rho = transient_factor(model, Kp) ||gamma(0)||_2``. Default: ``bounds.printed``.
    """
    model = _check_model(model)
    if not isinstance(bounds, ReferenceBounds):
        raise InvalidArgumentError(f"bounds must be a ReferenceBounds, got {type(bounds).__name__}")
    Kp_m = as_weight("Kp", Kp, 3, definite=True)
    Kd_m = as_weight("Kd", Kd, 3, definite=True)
    g = as_positive("gamma0_norm", gamma0_norm, allow_zero=True)
    printed = bounds.printed if printed is None else bool(printed)
    kappa = 1.0 if printed else transient_factor(model, Kp_m)
    return _condition(model, bounds.eta_d1_bar, bounds.eta_d2_bar, _gain_bar(Kp_m), _gain_bar(Kd_m), g, kappa, printed)


def gamma0(law: Backstepping, x0: ArrayLike, t0: float) -> float:
    """``||gamma(t0)||_2 = ||col(eta~(t0), s(t0))||_2`` of Lemma 1, from the terms of eq. (13)."""
    if not isinstance(law, Backstepping):
        raise InvalidArgumentError(f"law must be a Backstepping, got {type(law).__name__}")
    x = law.model.check_state(x0, "x0")
    t = _check_time("t0", t0)
    k = law.terms(x, t)
    return float(np.linalg.norm(np.concatenate((k.eta_tilde, k.s))))


@dataclass(frozen=True)
class RegionOfAttraction:
    """The guaranteed region (42): ``{x : (36) holds at ||gamma(0)||_2}`` = ``{||gamma(0)||_2 <= radius}``.

    Attributes
    ----------
    radius:
        The largest ``||gamma(0)||_2`` admitted by (36); ``0`` if the region is empty.
    empty:
        ``True`` if (36) fails already at ``||gamma(0)|| = 0`` (then ``radius = 0``).
    rho_max:
        ``transient * radius``: the bound of ``||eta~(t)||_inf``, ``||s(t)||_inf`` it guarantees.
    at_zero, at_radius:
        Condition (36) at ``||gamma(0)|| = 0`` and at the radius (intermediate bounds).
    gamma0, inside, margin, radius_margin:
        For the given ``x0``: its ``||gamma(0)||_2``, whether it lies in the region, the force
        margin ``tau_max - lhs`` of (36) at it and ``radius - gamma0``; ``None`` without ``x0``.
    reference_tau_max, reference_thrust_max:
        Sampled maxima of ``||tau_d||_inf`` (8) and ``||u_d||_inf`` (9) over the span: what the
        reference itself needs, to compare with ``tau_max`` and ``u_max``.
    """

    span: tuple[float, float]
    Kp: FloatArray
    Kd: FloatArray
    printed: bool
    bounds: ReferenceBounds
    tau_max: float
    transient: float
    radius: float
    empty: bool
    rho_max: float
    at_zero: Condition36
    at_radius: Condition36
    reference_tau_max: float
    reference_thrust_max: float
    x0: FloatArray | None = None
    gamma0: float | None = None
    inside: bool | None = None
    margin: float | None = None
    radius_margin: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _radius(fun: Callable[[float], Condition36]) -> float:
    if not fun(0.0).satisfied:
        return 0.0
    hi = 1.0
    while fun(hi).satisfied:
        hi *= 2.0
        if hi > 1e12:  # pragma: no cover - the left side of (36) grows quadratically
            raise InvalidArgumentError("condition (36) holds for every ||gamma(0)||; check the model")
    root = float(brentq(lambda g: fun(g).margin, 0.0, hi, xtol=1e-15, rtol=1e-13, maxiter=500))
    # the admitted radius must satisfy (36): step below the root if rounding put it above
    while not fun(root).satisfied and root > 0.0:
        root = math.nextafter(root, 0.0)
    return root


def region_of_attraction(
    model: FalconModel,
    trajectory: Trajectory,
    Kp: ArrayLike = 1.0,
    Kd: ArrayLike = 1.0,
    *,
    span: tuple[float, float],
    x0: ArrayLike | None = None,
    printed: bool = False,
    samples: int | None = None,
    bounds: ReferenceBounds | None = None,
) -> RegionOfAttraction:
    """Theorem 1 and (42): the largest ``||gamma(0)||_2`` for which (36) holds, and whether ``x0`` is in.

    The left side of (36) increases with ``||gamma(0)||_2`` (a quadratic with positive
    coefficients), so the admitted set is an interval ``[0, radius]``; the radius is its root,
    found by bracketing and :func:`scipy.optimize.brentq`. It is ``0`` (the guaranteed region is
    empty) when (36) fails at ``||gamma(0)|| = 0``. It is also kept below ``pi / kappa`` so that
    the heading error never reaches the wrap at ``+-pi`` (where ``V2`` would jump); for the
    Falcon (36) binds long before that.

    Parameters
    ----------
    model:
        The controller's nominal vehicle.
    trajectory:
        The reference ``p(t)``.
    Kp, Kd:
        The backstepping gains (Theorem 1 takes them diagonal).
    span:
        ``(t0, t1)``: the horizon over which the bounds of Assumption 1 are taken;
        ``gamma(0)`` is evaluated at ``t0``.
    x0:
        Optional initial state to test for membership of (42).
    printed:
        ``True``: the paper's formulas as printed ((11b)-(11c) and eq. (31)); ``False``
        (default): the corrected ones (module docstring).
    samples:
        Grid size of the numerical bounds.
    bounds:
        Precomputed :func:`reference_bounds` for this trajectory, span and ``printed``.
    """
    model = _check_model(model)
    trajectory = _check_trajectory(trajectory)
    t0, t1 = _check_span(span)
    Kp_m = as_weight("Kp", Kp, 3, definite=True)
    Kd_m = as_weight("Kd", Kd, 3, definite=True)
    printed = bool(printed)
    if bounds is None:
        bounds = reference_bounds(trajectory, t0, t1, printed=printed, samples=samples)
    elif not isinstance(bounds, ReferenceBounds):
        raise InvalidArgumentError(f"bounds must be a ReferenceBounds, got {type(bounds).__name__}")
    elif (bounds.printed, bounds.trajectory.t0, bounds.trajectory.t1) != (printed, t0, t1):
        raise InvalidArgumentError("bounds must be computed for the same span and printed flag")
    kappa = 1.0 if printed else transient_factor(model, Kp_m)
    kp_bar, kd_bar = _gain_bar(Kp_m), _gain_bar(Kd_m)

    def fun(g: float) -> Condition36:
        return _condition(model, bounds.eta_d1_bar, bounds.eta_d2_bar, kp_bar, kd_bar, g, kappa, printed)

    # the argument needs |eta~_3| < pi throughout (no wrap of the heading error, so V2 stays
    # continuous and non-increasing): keep rho = kappa ||gamma(0)|| below pi
    radius = min(_radius(fun), math.nextafter(math.pi / kappa, 0.0))
    grid = np.linspace(t0, t1, bounds.trajectory.samples)
    ref = augmented_reference(model, trajectory, grid)
    result: dict[str, Any] = {}
    if x0 is not None:
        law = Backstepping(model, trajectory, Kp_m, Kd_m)
        x = model.check_state(x0, "x0")
        g0 = gamma0(law, x, t0)
        cond = fun(g0)
        result = {
            "x0": x,
            "gamma0": g0,
            "inside": bool(radius > 0.0 and cond.satisfied),
            "margin": cond.margin,
            "radius_margin": radius - g0,
        }
    return RegionOfAttraction(
        span=(t0, t1),
        Kp=Kp_m,
        Kd=Kd_m,
        printed=printed,
        bounds=bounds,
        tau_max=force_limit(model),
        transient=kappa,
        radius=radius,
        empty=radius == 0.0,
        rho_max=kappa * radius,
        at_zero=fun(0.0),
        at_radius=fun(radius),
        reference_tau_max=float(np.abs(ref.tau).max()),
        reference_thrust_max=float(np.abs(ref.thrust).max()),
        **result,
    )


# --- the remark after Theorem 2 -------------------------------------------------------------------
@dataclass(frozen=True)
class GainRow:
    """One row of :func:`roa_versus_gains`: ``Kp = Kd = k I``."""

    k: float
    radius: float
    rho_max: float
    lhs_at_zero: float
    tau_max: float

    @property
    def empty(self) -> bool:
        """Whether the guaranteed region is empty at this gain."""
        return self.radius == 0.0


def roa_versus_gains(
    model: FalconModel,
    trajectory: Trajectory,
    gains: Iterable[float] = DEFAULT_GAINS,
    *,
    span: tuple[float, float],
    printed: bool = False,
    samples: int | None = None,
) -> list[GainRow]:
    """The remark after Theorem 2: the admitted ``||gamma(0)||_2`` for ``Kp = Kd = k I``, each ``k``.

    Only the last term ``sqrt(2)(kp_bar + kd_bar) rho`` of (36) depends on the gains (and
    ``kappa`` does not while ``k <= m_max``), so the radius does not decrease as ``k`` shrinks.
    Rows come in the order of ``gains``.
    """
    model = _check_model(model)
    trajectory = _check_trajectory(trajectory)
    t0, t1 = _check_span(span)
    if isinstance(gains, (str, bytes)):
        raise InvalidArgumentError(f"gains must be a sequence of positive numbers, got {gains!r}")
    try:
        ks = [as_positive("gains", k) for k in gains]
    except TypeError as exc:
        raise InvalidArgumentError(f"gains must be a sequence of positive numbers, got {gains!r}") from exc
    if not ks:
        raise InvalidArgumentError("gains must not be empty")
    bounds = reference_bounds(trajectory, t0, t1, printed=printed, samples=samples)
    rows = []
    for k in ks:
        roa = region_of_attraction(model, trajectory, k, k, span=(t0, t1), printed=printed, bounds=bounds)
        rows.append(GainRow(k, roa.radius, roa.rho_max, roa.at_zero.lhs, roa.tau_max))
    return rows


# --- text report ----------------------------------------------------------------------------------
def format_region(
    roa: RegionOfAttraction,
    *,
    printed: RegionOfAttraction | None = None,
    table: Sequence[GainRow] | None = None,
    printed_table: Sequence[GainRow] | None = None,
) -> str:
    """A plain-text report of a region (and optionally the paper's as-printed one and a gain table)."""
    b, tb = roa.bounds, roa.bounds.trajectory
    lines = [
        f"span [{tb.t0:g}, {tb.t1:g}] s, Kp_bar = {roa.at_zero.kp_bar:g}, Kd_bar = {roa.at_zero.kd_bar:g}",
        "Assumption 1: "
        f"p_bar = {tb.p_bar:.6g}, p1 in [{tb.p1_lo:.6g}, {tb.p1_hi:.6g}], p2_hi = {tb.p2_hi:.6g}, "
        f"p3_hi = {tb.p3_hi:.6g}",
        f"{'Proposition 1':14s} {'eta_d':>10s} {'eta_d1':>10s} {'eta_d2':>10s} {'|psi_d1|':>10s} {'|psi_d2|':>10s}",
        f"{'  corrected':14s} {b.eta_d_bar:10.4g} {b.eta_d1_bar:10.4g} {b.eta_d2_bar:10.4g} "
        f"{b.psi_d1_bar:10.4g} {b.psi_d2_bar:10.4g}",
    ]
    if printed is not None:
        p = printed.bounds
        lines.append(
            f"{'  as printed':14s} {p.eta_d_bar:10.4g} {p.eta_d1_bar:10.4g} {p.eta_d2_bar:10.4g} "
            f"{p.psi_d1_bar:10.4g} {p.psi_d2_bar:10.4g}"
        )
    lines += [
        f"{'  sampled max':14s} {b.eta_d_max:10.4g} {b.eta_d1_max:10.4g} {b.eta_d2_max:10.4g} "
        f"{b.psi_d1_max:10.4g} {b.psi_d2_max:10.4g}",
        f"tau_max = u_max/||B^+||_inf = {roa.tau_max:.2f} N (Proposition 2); the reference itself needs "
        f"||tau_d||_inf <= {roa.reference_tau_max:.1f} N, |u_d| <= {roa.reference_thrust_max:.1f} N",
    ]

    def region_line(label: str, r: RegionOfAttraction) -> str:
        z = r.at_zero
        state = "EMPTY" if r.empty else f"radius {r.radius:.6g}"
        return (
            f"{label}: lhs(36) at ||gamma(0)||=0 is {z.lhs:.1f} N vs tau_max {z.tau_max:.1f} N -> {state} "
            f"(kappa = {r.transient:.4g})"
        )

    lines.append(region_line("region (42), corrected", roa))
    if printed is not None:
        lines.append(region_line("region (42), as printed", printed))
    if roa.gamma0 is not None:
        assert roa.x0 is not None
        lines.append(
            f"x0 = {np.array2string(roa.x0, precision=4)}: ||gamma(0)||_2 = {roa.gamma0:.6g}, "
            f"{'inside' if roa.inside else 'NOT inside'} (corrected, force margin {roa.margin:.1f} N)"
            + ("" if printed is None or printed.inside is None else
               f"; {'inside' if printed.inside else 'NOT inside'} as printed (margin {printed.margin:.1f} N)")
        )
    if table:
        lines.append(f"{'k (Kp=Kd=kI)':>12s} {'lhs(0) [N]':>11s} {'radius':>12s}"
                     + (f" {'as printed':>12s}" if printed_table else ""))
        for i, row in enumerate(table):
            extra = f" {printed_table[i].radius:12.6g}" if printed_table else ""
            lines.append(f"{row.k:12g} {row.lhs_at_zero:11.1f} {row.radius:12.6g}{extra}")
    return "\n".join(lines)
