"""Theorem 1 and the guaranteed region of attraction (42) of the paper.

* :func:`transient_factor` -- the factor ``kappa`` that replaces eq. (31);
* :func:`condition_36`, :func:`gamma0`, :func:`region_of_attraction` -- Theorem 1 and (42).

The corrections to the printed formulas are described in :mod:`lmpc_cvx.theory`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from .._validation import FloatArray, as_positive, as_span, as_time, as_weight
from ..backstepping import Backstepping
from ..errors import InvalidArgumentError
from ..reference import Trajectory, as_trajectory, augmented_reference
from ..vehicles import VehicleModel
from ..vehicles.model import as_vehicle_model
from .assumptions import ProofAssumptions, Vehicle, proof_assumptions
from .bounds import SQRT2, ReferenceBounds, coriolis_damping_bounds, force_limit, reference_bounds


def _gain_bar(K: FloatArray) -> float:
    """``k_bar`` of Theorem 1: the largest diagonal entry for diagonal gains, ``||K||_inf`` in general."""
    return float(np.abs(K).sum(axis=1).max())


# --- Theorem 1 ------------------------------------------------------------------------------------
def transient_factor(model: VehicleModel, Kp: ArrayLike = 1.0) -> float:
    """``kappa`` with ``||eta~(t)||_2, ||s(t)||_2 <= kappa ||gamma(0)||_2`` under the backstepping law.

    ``kappa = sqrt(max(lambda_max(Kp), m_max) / m_min)`` from ``V2(t) <= V2(0)`` (eq. 19, 24);
    it replaces the factor 1 that eq. (31) claims (see :mod:`lmpc_cvx.theory`). ``m_min`` and
    ``m_max`` are the extreme eigenvalues of the full (symmetric, positive definite) ``M``.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    Kp : ArrayLike
        The gain of eq. (17) (matrix, diagonal or scalar).

    Returns
    -------
    float
        ``kappa >= 1``.
    """
    model = as_vehicle_model("model", model)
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

    Attributes
    ----------
    gamma0_norm : float
        ``||gamma(0)||_2``.
    rho : float
        The bound of ``||eta~||_inf`` and ``||s||_inf``.
    transient : float
        ``kappa`` (``1`` as printed).
    lhs : float
        The left side of (36) [N].
    tau_max : float
        The right side, eq. (26) [N].
    m_bar : float
        ``||M||_inf`` (the largest entry of a diagonal ``M``).
    v_r_bar, v_r1_bar : float
        The bounds of ``||v_r||_inf`` and ``||v_r'||_inf``.
    c_bar, d_bar : float
        Lemma 1's bounds at ``rho``.
    g_bar : float
        The bound of the restoring force (``0`` in the plane).
    kp_bar, kd_bar : float
        The gains' ``k_bar`` of Theorem 1.
    printed : bool
        Whether the paper's formulas as printed were used.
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
    model: Vehicle, eta1: float, eta2: float, kp_bar: float, kd_bar: float, g: float, kappa: float, printed: bool
) -> Condition36:
    rho = g * kappa
    lemma = coriolis_damping_bounds(model, eta1, rho)
    v_r = SQRT2 * (eta1 + rho)
    v_r1 = SQRT2 * eta2 + 2.0 * eta1**2 + (2.0 * SQRT2 + 6.0 * eta1) * rho + 4.0 * rho**2
    g_bar = 0.0  # a vehicle in the horizontal plane: g(eta) = 0 (docs/protocol.md)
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
    model: VehicleModel,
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
    model : VehicleModel
        The (nominal) vehicle.
    bounds : ReferenceBounds
        Proposition 1's bounds, from :func:`reference_bounds`.
    Kp, Kd : ArrayLike
        The backstepping gains (matrix, diagonal or scalar); ``kp_bar = ||Kp||_inf``, the
        largest entry of a diagonal gain as in Theorem 1.
    gamma0_norm : float
        ``||gamma(0)||_2 >= 0``.
    printed : bool or None
        ``True``: ``rho = ||gamma(0)||_2`` as eq. (31) claims. ``False``: the valid
        ``rho = transient_factor(model, Kp) ||gamma(0)||_2``. Default: ``bounds.printed``.

    Returns
    -------
    Condition36
    """
    model = as_vehicle_model("model", model)
    if not isinstance(bounds, ReferenceBounds):
        raise InvalidArgumentError(f"bounds must be a ReferenceBounds, got {type(bounds).__name__}")
    Kp_m = as_weight("Kp", Kp, 3, definite=True)
    Kd_m = as_weight("Kd", Kd, 3, definite=True)
    g = as_positive("gamma0_norm", gamma0_norm, allow_zero=True)
    printed = bounds.printed if printed is None else bool(printed)
    kappa = 1.0 if printed else transient_factor(model, Kp_m)
    return _condition(model, bounds.eta_d1_bar, bounds.eta_d2_bar, _gain_bar(Kp_m), _gain_bar(Kd_m), g, kappa, printed)


def gamma0(law: Backstepping, x0: ArrayLike, t0: float) -> float:
    """``||gamma(t0)||_2 = ||col(eta~(t0), s(t0))||_2`` of Lemma 1, from the terms of eq. (13).

    Parameters
    ----------
    law : Backstepping
        The law whose gains and reference define ``eta~`` and ``s``.
    x0 : ArrayLike
        The initial state, shape ``(6,)``.
    t0 : float
        The initial time [s].

    Returns
    -------
    float
    """
    if not isinstance(law, Backstepping):
        raise InvalidArgumentError(f"law must be a Backstepping, got {type(law).__name__}")
    x = law.model.check_state(x0, "x0")
    t = as_time("t0", t0)
    k = law.terms(x, t)
    return float(np.linalg.norm(np.concatenate((k.eta_tilde, k.s))))


@dataclass(frozen=True)
class RegionOfAttraction:
    """The guaranteed region (42): ``{x : (36) holds at ||gamma(0)||_2}`` = ``{||gamma(0)||_2 <= radius}``.

    Attributes
    ----------
    span : tuple of float
        ``(t0, t1)`` of the bounds.
    Kp, Kd : FloatArray
        The gains, as matrices.
    printed : bool
        Whether the paper's formulas as printed were used.
    bounds : ReferenceBounds
        Proposition 1's bounds over the span.
    tau_max : float
        Eq. (26) [N].
    transient : float
        ``kappa`` (``1`` as printed).
    radius : float
        The largest ``||gamma(0)||_2`` admitted by (36); ``0`` if the region is empty.
    empty : bool
        ``True`` if (36) fails already at ``||gamma(0)|| = 0`` (then ``radius = 0``).
    rho_max : float
        ``transient * radius``: the bound of ``||eta~(t)||_inf``, ``||s(t)||_inf`` it guarantees.
    at_zero, at_radius : Condition36
        Condition (36) at ``||gamma(0)|| = 0`` and at the radius (intermediate bounds).
    reference_tau_max, reference_thrust_max : float
        Sampled maxima of ``||tau_d||_inf`` (8) and ``||u_d||_inf`` (9) over the span: what the
        reference itself needs, to compare with ``tau_max`` and ``u_max``.
    x0 : FloatArray or None
        The tested initial state, if any.
    gamma0, inside, margin, radius_margin : float or bool or None
        For the given ``x0``: its ``||gamma(0)||_2``, whether it lies in the region, the force
        margin ``tau_max - lhs`` of (36) at it and ``radius - gamma0``; ``None`` without ``x0``.
    extra : dict
        Room for further results.
    assumptions : ProofAssumptions or None
        The vehicle's check of the proofs' assumptions (:func:`~lmpc_cvx.theory.proof_assumptions`).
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
    assumptions: ProofAssumptions | None = None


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
    model: VehicleModel,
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
    model : VehicleModel
        The controller's nominal vehicle.
    trajectory : Trajectory
        The reference ``p(t)``.
    Kp, Kd : ArrayLike
        The backstepping gains (Theorem 1 takes them diagonal).
    span : tuple of float
        ``(t0, t1)``: the horizon over which the bounds of Assumption 1 are taken;
        ``gamma(0)`` is evaluated at ``t0``.
    x0 : ArrayLike or None
        Optional initial state to test for membership of (42).
    printed : bool
        ``True``: the paper's formulas as printed ((11b)-(11c) and eq. (31)); ``False``
        (default): the corrected ones (see :mod:`lmpc_cvx.theory`).
    samples : int or None
        Grid size of the numerical bounds.
    bounds : ReferenceBounds or None
        Precomputed :func:`reference_bounds` for this trajectory, span and ``printed``.

    Returns
    -------
    RegionOfAttraction
        With the vehicle's :func:`~lmpc_cvx.theory.proof_assumptions` (warnings, not errors).
    """
    model = as_vehicle_model("model", model)
    trajectory = as_trajectory("trajectory", trajectory)
    t0, t1 = as_span("span", span)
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
        assumptions=proof_assumptions(model, Kd_m),
    )
