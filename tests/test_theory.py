"""The theory of Sections III-IV as numbers: Assumption 1, Propositions 1-2, Lemma 1, Theorem 1, (42).

The central test (:func:`test_unsaturated_law_respects_u_max_inside_the_region`) closes the loop
with the *unsaturated* backstepping law from initial states inside the guaranteed region and
checks every bound of the chain (31)-(39) at every step, down to ``|h(x)| <= u_max``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from lmpc_cvx import (
    AssumptionViolationError,
    Backstepping,
    FalconModel,
    InvalidArgumentError,
    Trajectory,
    VehicleModel,
    VehicleParameters,
    augmented_reference,
    scenario,
    vehicle,
    vehicles,
)
from lmpc_cvx.cli import main
from lmpc_cvx.theory import (
    condition_36,
    coriolis_damping_bounds,
    force_limit,
    format_region,
    gamma0,
    proof_assumptions,
    psi_d_bounds,
    reference_bounds,
    region_of_attraction,
    roa_versus_gains,
    trajectory_bounds,
    transient_factor,
)

SQRT2 = math.sqrt(2.0)

#: The slow trajectory of the sufficiency tests: x_d = 0.05 t, y_d = sin(0.05 t) on [0, 40] s.
#: With the paper's gains Kp = Kd = I the corrected bound (36) at gamma(0) = 0 is 33.6 N against
#: tau_max = 318.1 N, and the admitted radius is ||gamma(0)||_2 <= 0.018222 (0.0926 as printed).
SLOW_SINE = {"speed": 0.05, "amplitude": 1.0, "omega": 0.05}
SLOW_SPAN = (0.0, 40.0)


def slow_sine() -> Trajectory:
    return Trajectory.sine(**SLOW_SINE)


def slow_eight() -> Trajectory:
    """x_d = -2 sin(0.02 t), y_d = 2 sin(0.01 t) on [0, 60] s."""
    return Trajectory.figure_eight(amplitude=2.0, omega=0.02)


def parabola() -> Trajectory:
    """p(t) = (0.1 t, 0.05 t^2): constant ||p'||_inf = 0.1 on [0, 1], where (11c) as printed fails."""

    def pair(fx, fy):
        return lambda t: np.stack(np.broadcast_arrays(fx(np.asarray(t, float)), fy(np.asarray(t, float))), axis=-1)

    return Trajectory(
        pair(lambda t: 0.1 * t, lambda t: 0.05 * t * t),
        pair(lambda t: np.full_like(t, 0.1), lambda t: 0.1 * t),
        pair(np.zeros_like, lambda t: np.full_like(t, 0.1)),
        pair(np.zeros_like, np.zeros_like),
        name="parabola",
    )


def linf(a: np.ndarray) -> np.ndarray:
    return np.abs(a).max(axis=-1)


# --- closed loop with the unsaturated law, batched over initial states --------------------------------
def closed_loop(law: Backstepping, X0: np.ndarray, span: tuple[float, float], dt: float = 0.01) -> dict:
    """RK4 on the nominal model, ``h(x)`` evaluated at every step and held over it.

    Returns the per-state running maxima of every quantity that Lemma 1 and Theorem 1 bound.
    """
    model = law.model
    x = np.array(X0, dtype=float)
    K = len(x)
    steps = round((span[1] - span[0]) / dt)
    keys = ("eta_tilde", "s", "gamma", "v", "C", "D", "v_r", "v_r_dot", "tau", "u", "u_ratio")
    peak = {k: np.zeros(K) for k in keys}
    V2_rise = -np.inf
    V_prev = V_0 = None
    for k in range(steps + 1):
        t = np.full(K, span[0] + k * dt)
        ref = law.reference(t)
        terms = law.terms(x, t, ref)
        u = law.h(x, t, ref)  # h(x) = B^+ tau(x), unsaturated
        tau = u @ model.B.T  # = tau(x), since B B^+ = I (P-5)
        v = x[:, 3:6]
        values = {
            "eta_tilde": linf(terms.eta_tilde),
            "s": linf(terms.s),
            "gamma": np.linalg.norm(np.concatenate((terms.eta_tilde, terms.s), axis=1), axis=1),
            "v": linf(v),
            "C": np.abs(model.coriolis(v)).sum(axis=-1).max(axis=-1),
            "D": np.abs(model.damping(v)).sum(axis=-1).max(axis=-1),
            "v_r": linf(terms.nu_r),
            "v_r_dot": linf(terms.nu_r_dot),
            "tau": linf(tau),
            "u": linf(u),
            # max_i u_i / thrust_upper_i or u_i / thrust_lower_i: <= 1 inside the per-thruster box
            "u_ratio": np.maximum(u / model.thrust_upper, u / model.thrust_lower).max(axis=-1),
        }
        for name, val in values.items():
            peak[name] = np.maximum(peak[name], val)
        c, sn = np.cos(x[:, 2]), np.sin(x[:, 2])
        s_body = np.stack(
            (c * terms.s[:, 0] + sn * terms.s[:, 1], -sn * terms.s[:, 0] + c * terms.s[:, 1], terms.s[:, 2]), axis=1
        )
        V = 0.5 * np.einsum("ki,ij,kj->k", s_body, model.M, s_body) + 0.5 * np.einsum(
            "ki,ij,kj->k", terms.eta_tilde, law.Kp, terms.eta_tilde
        )  # V2 of eq. (19)
        if V_prev is not None:
            V2_rise = max(V2_rise, float(np.max((V - V_prev) / np.maximum(V_prev, 1e-300))))
        else:
            V_0 = V
        peak["V2_ratio"] = np.maximum(peak.get("V2_ratio", 0.0), V / np.maximum(V_0, 1e-300))  # V2(t) / V2(0)
        V_prev = V
        assert np.all(np.isfinite(x))
        if k < steps:
            x = model.step(x, u, dt, integrator="rk4")
    peak["V2_rise"] = V2_rise
    return peak


def states_at_gamma(law: Backstepping, t0: float, directions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """States ``x_d(t0) + lam d`` with ``||gamma(0)||_2`` equal to each target (root in lam)."""
    xd = law.reference(t0).state
    out = []
    for d, g in zip(directions, targets):
        d = d / np.linalg.norm(d)
        lam = brentq(lambda a, d=d, g=g: gamma0(law, xd + a * d, t0) - g, 0.0, 10.0 * g + 1e-3, xtol=1e-15)
        out.append(xd + lam * d)
    return np.array(out)


# --- Assumption 1 -----------------------------------------------------------------------------------
@pytest.mark.parametrize("t1", [7.0, 19.5, 40.0])
def test_trajectory_bounds_of_the_paper_sine(t1: float) -> None:
    """Case I (43): p' = (0.5, 0.5 cos 0.5t), so ||p'||_inf = 0.5 throughout; p'' = 0.25, p''' = 0.125."""
    b = trajectory_bounds(Trajectory.sine(), 0.0, t1)
    assert b.p1_lo == pytest.approx(0.5, rel=1e-12)
    assert b.p1_hi == pytest.approx(0.5, rel=1e-12)
    assert b.p2_hi == pytest.approx(0.25, rel=1e-9)
    assert b.p3_hi == pytest.approx(0.125, rel=1e-9)
    assert b.p_bar == pytest.approx(max(0.5 * t1, 1.0), rel=1e-9)


def test_trajectory_bounds_of_the_paper_figure_eight() -> None:
    """Case II (44): min over t of max(0.5 |cos 2u|, 0.25 |cos u|), u = t/4, is 0.25 c* with
    2 c*^2 + c*/2 - 1 = 0, i.e. c* = (sqrt(8.25) - 0.5)/4 (p1_lo = 0.148268)."""
    b = trajectory_bounds(Trajectory.figure_eight(), 0.0, 29.5)
    c_star = (math.sqrt(8.25) - 0.5) / 4.0
    assert b.p1_lo == pytest.approx(0.25 * c_star, rel=1e-7)
    # the slowest time solves |cos(t/4)| = c*
    assert abs(math.cos(b.t_p1_lo / 4.0)) == pytest.approx(c_star, rel=1e-6)
    assert b.p1_hi == pytest.approx(0.5, rel=1e-12)
    assert b.p2_hi == pytest.approx(0.25, rel=1e-9)
    assert b.p3_hi == pytest.approx(0.125, rel=1e-9)
    assert b.p_bar == pytest.approx(1.0, rel=1e-9)


def test_assumption_1_violation_names_the_time() -> None:
    stop_and_go = Trajectory.sine(speed=0.0, amplitude=1.0, omega=1.0)  # p' = (0, cos t) = 0 at t = pi/2
    with pytest.raises(AssumptionViolationError, match=r"p1_lo > 0 fails") as info:
        trajectory_bounds(stop_and_go, 0.0, 3.0)
    assert "t = 1.5708" in str(info.value)


def test_assumption_1_needs_the_absolute_speed_threshold_too() -> None:
    """A uniformly slow reference has no relative dip; it fails against MIN_REFERENCE_SPEED."""
    crawl = Trajectory.sine(speed=1e-8, amplitude=0.0)
    with pytest.raises(AssumptionViolationError, match=r"\|\|p'\(t\)\|\|_inf = 1e-08 vanishes"):
        trajectory_bounds(crawl, 0.0, 5.0)
    assert trajectory_bounds(Trajectory.sine(speed=1e-3, amplitude=0.0), 0.0, 5.0).p1_lo == pytest.approx(1e-3)


# --- Proposition 1 ------------------------------------------------------------------------------------
BOUNDED_CASES = [
    ("paper sine", Trajectory.sine(), (0.0, 19.5)),
    ("paper figure-eight", Trajectory.figure_eight(), (0.0, 29.5)),
    ("slow sine", slow_sine(), SLOW_SPAN),
    ("slow figure-eight", slow_eight(), (0.0, 60.0)),
    ("fast sine", Trajectory.sine(speed=0.5, amplitude=0.2, omega=2.0), (0.0, 10.0)),
    ("parabola", parabola(), (0.0, 1.0)),
    (
        "spline",
        Trajectory.from_waypoints([0, 2, 4, 6, 8, 10, 12], [[0, 0], [1, 0.5], [2, 0], [3, -1], [4, 0], [5, 1], [6, 1]]),
        (0.0, 12.0),
    ),
]


@pytest.mark.parametrize("name, traj, span", BOUNDED_CASES, ids=[c[0] for c in BOUNDED_CASES])
def test_proposition_1_bounds_dominate_the_sampled_maxima(name: str, traj: Trajectory, span: tuple) -> None:
    b = reference_bounds(traj, *span)
    assert b.dominates
    # an independent, denser sample of the augmented reference (7)
    t = np.linspace(*span, 200_001)
    ref = augmented_reference(FalconModel(), traj, t)
    assert b.eta_d_bar >= linf(ref.eta).max()
    assert b.eta_d1_bar >= linf(ref.eta_dot).max()
    assert b.eta_d2_bar >= linf(ref.eta_ddot).max()
    assert b.psi_d1_bar >= np.abs(ref.eta_dot[:, 2]).max()
    assert b.psi_d2_bar >= np.abs(ref.eta_ddot[:, 2]).max()
    # the reported maxima are the refined sampled ones (never below the dense sample by more than rounding)
    assert b.eta_d1_max >= linf(ref.eta_dot).max() - 1e-12
    assert b.eta_d2_max >= linf(ref.eta_ddot).max() - 1e-12


def test_proposition_1_values_for_the_paper_sine() -> None:
    """Corrected: |psi_d'| <= sqrt(2) p2/p1_lo = 0.7071, |psi_d''| <= sqrt(2) p3/p1_lo + 2 p2^2/p1_lo^2 = 0.8536.
    As printed: p1 p2/p1_lo^2 = 0.5 and p1 p3/p1_lo^2 + 2 p1^2 p2^2/p1_lo^2 = 0.375. Sampled: 0.5 and 0.2200."""
    b = reference_bounds(Trajectory.sine(), 0.0, 19.5)
    p = reference_bounds(Trajectory.sine(), 0.0, 19.5, printed=True)
    assert (b.psi_d1_bar, b.psi_d2_bar) == pytest.approx((SQRT2 * 0.25 / 0.5, SQRT2 * 0.125 / 0.5 + 2 * 0.0625 / 0.25))
    assert (p.psi_d1_bar, p.psi_d2_bar) == pytest.approx((0.5, 0.375))
    assert (b.eta_d_bar, b.eta_d1_bar, b.eta_d2_bar) == pytest.approx((9.75, 0.70710678, 0.85355339))
    assert b.psi_d1_max == pytest.approx(0.5, rel=1e-9)
    assert b.psi_d2_max == pytest.approx(0.22002157, rel=1e-6)


def test_printed_11c_is_not_an_upper_bound() -> None:
    """On the parabola, |psi_d''| peaks at 0.6495 (t = 1/sqrt(3)) while (11c) as printed gives
    max(p2, 2 p1^2 p2^2 / p1_lo^2) = max(0.1, 0.02) = 0.1: the printed bound fails by 6.5x."""
    traj = parabola()
    printed = reference_bounds(traj, 0.0, 1.0, printed=True)
    correct = reference_bounds(traj, 0.0, 1.0)
    assert printed.psi_d2_bar == pytest.approx(0.02)
    assert printed.eta_d2_bar == pytest.approx(0.1)
    assert printed.eta_d2_max == pytest.approx(0.6 * math.sqrt(3) / 1.6, rel=1e-6)  # 2 c a^3 t/(c^2+a^2t^2)^2
    assert printed.eta_d2_bar < printed.eta_d2_max and not printed.dominates
    assert correct.dominates


def test_psi_d_bounds_rejects_other_objects() -> None:
    with pytest.raises(InvalidArgumentError, match="bounds"):
        psi_d_bounds({"p1_lo": 1.0})


# --- Proposition 2 ------------------------------------------------------------------------------------
def test_force_limit_allocates_within_u_max(model: FalconModel, rng: np.random.Generator) -> None:
    b_plus = np.abs(model.B_pinv).sum(axis=1).max()
    tau_max = force_limit(model)
    assert tau_max == pytest.approx(model.u_max / b_plus, rel=1e-15)
    assert tau_max == pytest.approx(model.tau_max, rel=1e-15)
    assert tau_max == pytest.approx(318.1353, abs=1e-4)
    # random forces in the cube ||tau||_inf <= tau_max, and all its vertices (the worst cases)
    cube = rng.uniform(-tau_max, tau_max, (10_000, 3))
    vertices = tau_max * np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    u = np.vstack((cube, vertices)) @ model.B_pinv.T
    assert np.abs(u).max() <= model.u_max * (1 + 1e-12)
    # (26) is tight: the worst vertex reaches u_max exactly
    assert np.abs(vertices @ model.B_pinv.T).max() == pytest.approx(model.u_max, rel=1e-12)


# --- Lemma 1 ------------------------------------------------------------------------------------------
def test_lemma_1_formulas(model: FalconModel) -> None:
    lemma = coriolis_damping_bounds(model, 0.5, 0.1)
    assert lemma.m_bar == pytest.approx(593.2)
    assert (lemma.d1_bar, lemma.d2_bar) == pytest.approx((35.8, 503.8))
    assert lemma.c_bar == pytest.approx(2 * SQRT2 * 593.2 * 0.5 + 4 * SQRT2 * 593.2 * 0.1)
    assert lemma.d_bar == pytest.approx(35.8 + 503.8 * (SQRT2 * 0.5 + 2 * SQRT2 * 0.1))


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2"])
def test_lemma_1_bounds_hold_along_the_closed_loop(name: str) -> None:
    """Paper x0 = [0.5, 0, 0, 0, 0, 0], Kp = Kd = I, RK4 with dt = 0.01 over the scenario's span."""
    sc = scenario(name)
    span = (0.0, sc.steps * sc.dt)
    law = Backstepping(sc.model, sc.trajectory)
    g0 = gamma0(law, sc.x0, 0.0)
    eta1 = reference_bounds(sc.trajectory, *span).eta_d1_bar
    printed = coriolis_damping_bounds(sc.model, eta1, g0)  # (29)-(30) with ||gamma(0)|| as printed
    rho = transient_factor(sc.model, law.Kp) * g0
    corrected = coriolis_damping_bounds(sc.model, eta1, rho)
    peak = closed_loop(law, sc.x0[None, :], span)
    assert peak["C"][0] <= printed.c_bar <= corrected.c_bar
    assert peak["D"][0] <= printed.d_bar <= corrected.d_bar
    assert peak["v"][0] <= printed.v_bar  # (35)


# --- Theorem 1 and the region (42) --------------------------------------------------------------------
@pytest.mark.parametrize(
    "name, g0, lhs0, lhs0_printed",
    [
        ("paper-case1", 1.3167006, 3035.3, 1481.6),
        ("paper-case2", 3.9566753, 31858.6, 151520.2),
    ],
)
def test_paper_cases_have_an_empty_guaranteed_region(name: str, g0: float, lhs0: float, lhs0_printed: float) -> None:
    """With Kp = Kd = I the bound (39) exceeds tau_max = 318.1 N already at gamma(0) = 0, although the
    reference itself needs ||tau_d||_inf <= 148.7 N (Case I) / 179.3 N (Case II)."""
    sc = scenario(name)
    span = (0.0, sc.steps * sc.dt)
    for printed, lhs in ((False, lhs0), (True, lhs0_printed)):
        roa = region_of_attraction(sc.model, sc.trajectory, 1.0, 1.0, span=span, x0=sc.x0, printed=printed)
        assert roa.empty and roa.radius == 0.0 and roa.rho_max == 0.0
        assert roa.at_zero.lhs == pytest.approx(lhs, abs=0.1)
        assert roa.at_zero.lhs > roa.tau_max > roa.reference_tau_max
        assert roa.gamma0 == pytest.approx(g0, rel=1e-6)
        assert roa.inside is False and roa.margin < 0 and roa.radius_margin < 0


def test_gamma0_of_the_paper_initial_state(model: FalconModel) -> None:
    """Case I at t = 0: eta_d = (0, 0, pi/4), eta_d' = (0.5, 0.5, 0); x0 = (0.5, 0, 0, 0, 0, 0) gives
    eta~ = (0.5, 0, -pi/4), s = eta~' + eta~ = (0, -0.5, -pi/4)."""
    law = Backstepping(model, Trajectory.sine())
    expected = math.sqrt(0.25 + 2 * (math.pi / 4) ** 2 + 0.25)
    assert gamma0(law, [0.5, 0, 0, 0, 0, 0], 0.0) == pytest.approx(expected, rel=1e-12)


def test_radius_is_the_root_of_36(model: FalconModel) -> None:
    traj = slow_sine()
    roa = region_of_attraction(model, traj, 1.0, 1.0, span=SLOW_SPAN)
    assert not roa.empty
    assert roa.radius == pytest.approx(0.018222, abs=1e-6)
    assert roa.transient == pytest.approx(math.sqrt(593.2 / 29.0))
    assert roa.at_zero.lhs == pytest.approx(33.575, abs=1e-3)
    assert roa.at_radius.satisfied and roa.at_radius.lhs == pytest.approx(roa.tau_max, rel=1e-10)
    above = condition_36(model, roa.bounds, 1.0, 1.0, roa.radius * (1 + 1e-8))
    assert not above.satisfied
    below = condition_36(model, roa.bounds, 1.0, 1.0, 0.5 * roa.radius)
    assert below.satisfied and below.margin > 0
    # the left side of (36) is increasing in ||gamma(0)||
    lhs = [condition_36(model, roa.bounds, 1.0, 1.0, g).lhs for g in np.linspace(0, 1, 50)]
    assert np.all(np.diff(lhs) > 0)
    # as printed, (31) gives rho = ||gamma(0)||: a radius about five times larger
    printed = region_of_attraction(model, traj, 1.0, 1.0, span=SLOW_SPAN, printed=True)
    assert printed.transient == 1.0 and printed.radius == pytest.approx(0.092604, abs=1e-5)


@pytest.mark.parametrize(
    "traj, span, k",
    [
        (slow_sine(), SLOW_SPAN, 1.0),
        (slow_eight(), (0.0, 60.0), 0.2),
    ],
    ids=["slow sine, Kp=Kd=I", "slow figure-eight, Kp=Kd=0.2I"],
)
def test_unsaturated_law_respects_u_max_inside_the_region(
    traj: Trajectory, span: tuple, k: float, rng: np.random.Generator
) -> None:
    """Sufficiency of the (corrected) region (42) for the unsaturated h(x) = B^+ tau(x).

    Trajectories chosen slow enough for a non-empty region (the paper's Cases I-II give none):
    x_d = 0.05 t, y_d = sin(0.05 t) on [0, 40] s with Kp = Kd = I (radius 0.018222, rho_max = 0.0824),
    and x_d = -2 sin(0.02 t), y_d = 2 sin(0.01 t) on [0, 60] s with Kp = Kd = 0.2 I (radius 0.019024).
    Eleven initial states: the six axis directions of x - x_d(0) at 0.999 radius and five random ones
    at 0.3..0.999 radius. Every bound of Lemma 1 and Theorem 1 is checked at every step of an RK4
    closed loop (dt = 0.01) on the nominal model, with the law re-evaluated at every step.
    """
    model = FalconModel()
    law = Backstepping(model, traj, k, k)
    roa = region_of_attraction(model, traj, k, k, span=span)
    assert not roa.empty
    directions = np.vstack((np.eye(6), rng.normal(size=(5, 6))))
    fractions = np.concatenate((np.full(6, 0.999), rng.uniform(0.3, 0.999, 5)))
    X0 = states_at_gamma(law, span[0], directions, fractions * roa.radius)
    g0 = np.array([gamma0(law, x, span[0]) for x in X0])
    assert np.all(g0 <= roa.radius)
    for x in X0:
        assert region_of_attraction(model, traj, k, k, span=span, x0=x, bounds=roa.bounds).inside
    peak = closed_loop(law, X0, span)
    assert peak["V2_rise"] <= 1e-9  # V2 is non-increasing (24), up to the sampling of the law
    for i, g in enumerate(g0):
        c = condition_36(model, roa.bounds, k, k, g)
        eta1 = roa.bounds.eta_d1_bar
        assert peak["eta_tilde"][i] <= c.rho and peak["s"][i] <= c.rho
        assert peak["v"][i] <= SQRT2 * eta1 + 2 * SQRT2 * c.rho  # (35)
        assert peak["C"][i] <= c.c_bar and peak["D"][i] <= c.d_bar  # (29), (30)
        assert peak["v_r"][i] <= c.v_r_bar and peak["v_r_dot"][i] <= c.v_r1_bar
        assert peak["tau"][i] <= c.lhs <= c.tau_max  # (39) and (36)
        assert peak["u"][i] <= model.u_max  # Theorem 1: |h(x(t))| <= u_max


def test_eq_31_fails_but_the_corrected_bound_holds(model: FalconModel) -> None:
    """(31) claims ||gamma(t)||_2 <= ||gamma(0)||_2. Start on the reference with a sway-speed error
    only (eta~(0) = 0) at the printed radius: sway energy moves into yaw, whose inertia is 20x smaller,
    and ||gamma(t)||_2 reaches 2.3 ||gamma(0)||_2 -- still below kappa = sqrt(593.2/29) = 4.52."""
    traj = slow_sine()
    law = Backstepping(model, traj)
    printed = region_of_attraction(model, traj, span=SLOW_SPAN, printed=True)
    x0 = states_at_gamma(law, 0.0, np.array([[0, 0, 0, 0, 1.0, 0]]), np.array([printed.radius]))
    peak = closed_loop(law, x0, SLOW_SPAN)
    ratio = peak["gamma"][0] / printed.radius
    assert ratio > 2.0
    assert ratio <= transient_factor(model, 1.0)
    assert peak["V2_rise"] <= 1e-9


def test_region_grows_as_the_gains_shrink(model: FalconModel) -> None:
    """The remark after Theorem 2, on the slow sine: the radius rises from 0.018210 (k = 2) to
    0.018233 (k = 0.1). The gains enter (36) only through sqrt(2)(kp + kd) rho, tiny next to the
    m_bar terms (593 N per unit), so the effect is small -- but monotone; it is strong for large k."""
    gains = (5000.0, 1000.0, 100.0, 10.0, 2.0, 1.0, 0.5, 0.2, 0.1)
    for printed in (False, True):
        rows = roa_versus_gains(model, slow_sine(), gains, span=SLOW_SPAN, printed=printed)
        assert [r.k for r in rows] == list(gains)
        radii = np.array([r.radius for r in rows])
        assert np.all(radii > 0) and np.all(np.diff(radii) > 0)
        assert len({r.lhs_at_zero for r in rows}) == 1  # the gains do not enter at gamma(0) = 0
    rows = roa_versus_gains(model, slow_sine(), span=SLOW_SPAN)
    assert [r.k for r in rows] == [0.1, 0.2, 0.5, 1.0, 2.0]
    assert rows[0].radius == pytest.approx(0.018233, abs=1e-6) and rows[-1].radius == pytest.approx(0.018210, abs=1e-6)


# --- any vehicle: the presets and a random one with a full inertia ------------------------------------
def random_vehicle(rng: np.random.Generator, coriolis: bool = True) -> VehicleModel:
    """Full (off-diagonal) M, D_linear with a positive definite symmetric part plus a skew part,
    five thrusters of a random B with asymmetric, unequal bounds."""
    G, K, S = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    params = VehicleParameters(
        name="random",
        M_rigid=np.diag([30.0, 30.0, 4.0]),
        M_added=3.0 * G @ G.T,
        D_linear=S @ S.T + 5.0 * np.eye(3) + 2.0 * (K - K.T),
        D_quadratic=rng.uniform(5.0, 50.0, 3),
        B=rng.normal(size=(3, 5)),
        thrust_lower=-rng.uniform(50.0, 80.0, 5),
        thrust_upper=rng.uniform(60.0, 100.0, 5),
        coriolis=coriolis,
    )
    return VehicleModel(params)


def preset_or_random(name: str, rng: np.random.Generator) -> VehicleModel:
    return random_vehicle(rng) if name == "random" else VehicleModel(vehicle(name))


VEHICLES = [*vehicles(), "random"]
CUBE = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)


def test_force_limit_of_the_falcon_is_bit_identical_to_eq_26() -> None:
    """The per-thruster formula gives exactly u_max / ||B^+||_inf for symmetric bounds, for both classes."""
    for m in (FalconModel(), FalconModel(hydro_error=0.3), VehicleModel(vehicle("falcon"))):
        u_max = float(m.thrust_upper[0])
        assert force_limit(m) == u_max / np.abs(m.B_pinv).sum(axis=1).max()
        assert force_limit(m) == m.tau_max
    assert force_limit(VehicleModel(vehicle("falcon"))) == force_limit(FalconModel())


@pytest.mark.parametrize("name", VEHICLES)
def test_force_limit_allocates_inside_the_thruster_box(name: str, rng: np.random.Generator) -> None:
    """Proposition 2 with asymmetric bounds: every corner of ||tau||_inf <= tau_max is allocated by
    B^+ tau inside [thrust_lower, thrust_upper], and one corner reaches a bound (the limit is tight)."""
    model = preset_or_random(name, rng)
    tau_max = force_limit(model)
    assert tau_max == model.tau_max and tau_max > 0
    u = (tau_max * CUBE) @ model.B_pinv.T
    tol = 1e-12 * np.maximum(model.thrust_upper, -model.thrust_lower)
    assert np.all(u >= model.thrust_lower - tol) and np.all(u <= model.thrust_upper + tol)
    ratio = np.maximum(u / model.thrust_upper, u / model.thrust_lower)
    assert ratio.max() == pytest.approx(1.0, rel=1e-12)
    # and slightly beyond tau_max some corner leaves the box
    assert np.maximum(1.001 * u / model.thrust_upper, 1.001 * u / model.thrust_lower).max() > 1.0


@pytest.mark.parametrize("name", [*VEHICLES, "random without C"])
@pytest.mark.parametrize("eta1, g", [(0.5, 0.1), (0.07, 0.02), (1.0, 1.0)])
def test_lemma_1_bounds_hold_for_every_vehicle(name: str, eta1: float, g: float, rng: np.random.Generator) -> None:
    """||C(nu)||_inf <= c_bar and ||D(nu)||_inf <= d_bar on 2000 random nu with ||nu||_inf <= v_bar and the
    8 corners of that cube; m_bar = ||M||_inf bounds ||M a||_inf (what (39) needs)."""
    model = random_vehicle(rng, coriolis=False) if name == "random without C" else preset_or_random(name, rng)
    lemma = coriolis_damping_bounds(model, eta1, g)
    assert lemma.v_bar == SQRT2 * eta1 + 2 * SQRT2 * g
    nu = np.vstack((rng.uniform(-lemma.v_bar, lemma.v_bar, (2000, 3)), lemma.v_bar * CUBE))
    C = np.abs(model.coriolis(nu)).sum(axis=-1).max(axis=-1)
    D = np.abs(model.damping(nu)).sum(axis=-1).max(axis=-1)
    assert np.all(C <= lemma.c_bar * (1 + 1e-12))
    assert np.all(D <= lemma.d_bar * (1 + 1e-12))
    Ma = linf(nu @ model.M.T)
    assert np.all(Ma <= lemma.m_bar * linf(nu) * (1 + 1e-12))
    if not model.params.coriolis:
        assert lemma.c_bar == lemma.mc_bar == 0.0 and np.all(C == 0.0)
    else:
        # the Coriolis bound is attained up to the factor 2 mc_bar / (||M_1,:||_1 + ||M_2,:||_1) <= 2
        rows = np.abs(model.M).sum(axis=1)
        assert C.max() <= (rows[0] + rows[1]) * lemma.v_bar * (1 + 1e-12)


def test_lemma_1_of_the_falcon_is_the_papers_formula() -> None:
    """For the Falcon's diagonal M the general bounds are the paper's (29)-(30) exactly:
    2 m_bar v_bar with m_bar = lambda_max(M), and d1_bar, d2_bar from the named coefficients."""
    for m in (FalconModel(), FalconModel(hydro_error=0.3)):
        p = m.params
        lemma = coriolis_damping_bounds(m, 0.5, 0.1)
        m_bar = float(np.linalg.eigvalsh(m.M).max())
        assert lemma.m_bar == lemma.mc_bar == m_bar
        assert lemma.c_bar == 2.0 * m_bar * lemma.v_bar
        assert lemma.d1_bar == max(abs(p.Xu), abs(p.Yv), abs(p.Nr)) and lemma.d2_bar == max(p.Du, p.Dv, p.Dr)
        assert lemma.d_bar == lemma.d1_bar + lemma.d2_bar * lemma.v_bar
        assert lemma == coriolis_damping_bounds(VehicleModel(vehicle("falcon"), m.hydro_error), 0.5, 0.1)


def test_off_diagonal_inertia_needs_its_infinity_norm(rng: np.random.Generator) -> None:
    """lambda_max(M) (P-1) is no bound of ||M a||_inf / ||a||_inf for a full M; ||M||_inf is."""
    model = VehicleModel(vehicle("supply-vessel"))
    lemma = coriolis_damping_bounds(model, 0.5, 0.1)
    lam = float(np.linalg.eigvalsh(model.M).max())
    a = np.array([0.0, -1.0, 1.0])  # the signs of the yaw row of M
    assert linf(model.M @ a) > lam * linf(a)
    assert linf(model.M @ a) == pytest.approx(lemma.m_bar * linf(a), rel=1e-12)
    assert transient_factor(model, 1.0) == pytest.approx(math.sqrt(lam / np.linalg.eigvalsh(model.M).min()))


@pytest.mark.parametrize("name", VEHICLES)
def test_region_of_attraction_for_every_vehicle(name: str, rng: np.random.Generator) -> None:
    model = preset_or_random(name, rng)
    traj = slow_sine()
    law = Backstepping(model, traj)
    x0 = law.reference(0.0).state + np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    for printed in (False, True):
        roa = region_of_attraction(model, traj, 1.0, 1.0, span=SLOW_SPAN, x0=x0, printed=printed)
        numbers = (roa.radius, roa.rho_max, roa.tau_max, roa.transient, roa.at_zero.lhs, roa.at_radius.lhs)
        assert all(math.isfinite(v) for v in numbers)
        assert roa.tau_max == force_limit(model) and roa.radius >= 0.0
        assert (
            roa.gamma0 == pytest.approx(0.01 * SQRT2, rel=1e-9) and roa.margin is not None and math.isfinite(roa.margin)
        )
        assert roa.inside == (roa.gamma0 <= roa.radius)
        assert roa.transient == (1.0 if printed else transient_factor(model, 1.0))
        assert roa.assumptions is not None and roa.assumptions.holds
    rows = roa_versus_gains(model, traj, (0.2, 1.0), span=SLOW_SPAN)
    assert all(math.isfinite(r.radius) and math.isfinite(r.lhs_at_zero) for r in rows)
    text = format_region(roa, table=rows)
    if name == "falcon":
        assert "tau_max = u_max/||B^+||_inf = 318.14 N" in text and "note:" not in text
    else:
        assert "tau_max = min_i min(u_hi_i, -u_lo_i)/||row_i(B^+)||_1" in text and "note: Assumption 2 fails" in text
    assert "WARNING" not in text


def test_falcon_as_a_vehicle_model_has_the_same_region() -> None:
    traj = slow_sine()
    a = region_of_attraction(FalconModel(), traj, span=SLOW_SPAN)
    b = region_of_attraction(VehicleModel(vehicle("falcon")), traj, span=SLOW_SPAN, bounds=a.bounds)
    assert (a.radius, a.transient, a.tau_max, a.at_zero.lhs) == (b.radius, b.transient, b.tau_max, b.at_zero.lhs)
    assert format_region(a) == format_region(b)
    assert a.assumptions == b.assumptions and a.assumptions.lines() == []


@pytest.mark.parametrize("name", ["bluerov2-heavy", "random"])
def test_unsaturated_law_stays_in_the_thruster_box_for_a_general_vehicle(name: str, rng: np.random.Generator) -> None:
    """The sufficiency check of the region for vehicles with asymmetric bounds, a semi-definite
    D_linear (BlueROV2) and a full M and D_linear (random): every bound of Lemma 1 and Theorem 1
    along RK4 closed loops from six states at 0.999 radius, and thrust_lower <= h(x) <= thrust_upper."""
    model = preset_or_random(name, rng)
    traj = slow_sine()
    law = Backstepping(model, traj)
    roa = region_of_attraction(model, traj, span=SLOW_SPAN)
    assert not roa.empty
    X0 = states_at_gamma(law, 0.0, np.vstack((np.eye(6)[3:], rng.normal(size=(3, 6)))), np.full(6, 0.999 * roa.radius))
    peak = closed_loop(law, X0, SLOW_SPAN)
    # V2(t) <= V2(0), all that kappa needs; step to step V2 rises by a few per cent once it is ~1e-7 V2(0),
    # where the thrust held over dt = 0.01 s dominates (a fast vehicle converges that far in 40 s)
    assert np.all(peak["V2_ratio"] <= 1.0)
    for i, x in enumerate(X0):
        c = condition_36(model, roa.bounds, 1.0, 1.0, gamma0(law, x, 0.0))
        assert peak["eta_tilde"][i] <= c.rho and peak["s"][i] <= c.rho
        assert peak["C"][i] <= c.c_bar and peak["D"][i] <= c.d_bar
        assert peak["v_r"][i] <= c.v_r_bar and peak["v_r_dot"][i] <= c.v_r1_bar
        assert peak["tau"][i] <= c.lhs <= c.tau_max
        assert peak["u_ratio"][i] <= 1.0


def test_a_failed_p4_is_a_warning_not_an_error(rng: np.random.Generator) -> None:
    """D_linear with an indefinite symmetric part: -s^T D s is not dissipative; the report warns.

    The sway-yaw coupling makes it so (eigenvalues 0.5 +- 2.5 of that block), as in a
    course-unstable ship; a negative diagonal entry is refused by VehicleParameters.
    """
    base = vehicle("bluerov2-heavy")
    fields = {k: getattr(base, k) for k in ("M_rigid", "M_added", "D_quadratic", "B", "thrust_lower", "thrust_upper")}
    D_linear = np.array([[13.7, 0.0, 0.0], [0.0, 0.5, 2.5], [0.0, 2.5, 0.5]])
    model = VehicleModel(VehicleParameters(name="leaky", D_linear=D_linear, **fields))
    checks = proof_assumptions(model)
    assert not checks.holds and checks.damping_eig_min == pytest.approx(-2.0, rel=1e-12)
    assert any("P-4 fails" in w and "NOT guaranteed" in w for w in checks.warnings)
    roa = region_of_attraction(model, slow_sine(), span=SLOW_SPAN)  # no exception
    assert any(line.startswith("WARNING: P-4 fails") for line in format_region(roa).splitlines())
    # a damping gain larger than the negative eigenvalue restores (24): a note instead
    covered = proof_assumptions(model, Kd=3.0)
    assert covered.holds and any("lambda_min(Kd)" in n for n in covered.notes)
    assert proof_assumptions(FalconModel()).lines() == []
    semi = proof_assumptions(VehicleModel(base))
    assert semi.holds and semi.damping_eig_min == 0.0 and any("semi-definitely" in n for n in semi.notes)


# --- argument checks and the command line ---------------------------------------------------------------
def _bad_calls():
    model, traj = FalconModel(), Trajectory.sine()
    bounds = reference_bounds(traj, 0.0, 5.0)
    law = Backstepping(model, traj)
    span = (0.0, 5.0)
    return [
        (lambda: trajectory_bounds(traj, 1.0, 0.0), "t1 must be greater than t0"),
        (lambda: trajectory_bounds(traj, 0.0, 1.0, samples=2), "samples"),
        (lambda: trajectory_bounds("sine", 0.0, 1.0), "trajectory must be a Trajectory"),
        (lambda: reference_bounds(traj, 0.0, float("nan")), "t1 must be finite"),
        (lambda: force_limit("falcon"), "model must be a VehicleModel"),
        (lambda: coriolis_damping_bounds(model, -1.0, 0.0), "eta_d1_bar"),
        (lambda: coriolis_damping_bounds(model, 1.0, -0.1), "gamma0_norm"),
        (lambda: condition_36(model, bounds, 0.0, 1.0, 0.1), "Kp"),
        (lambda: condition_36(model, bounds, 1.0, -1.0, 0.1), "Kd"),
        (lambda: condition_36(model, "bounds", 1.0, 1.0, 0.1), "bounds must be a ReferenceBounds"),
        (lambda: condition_36(model, bounds, 1.0, 1.0, float("inf")), "gamma0_norm"),
        (lambda: gamma0("law", np.zeros(6), 0.0), "law must be a Backstepping"),
        (lambda: gamma0(law, np.zeros(5), 0.0), "x0"),
        (lambda: gamma0(law, np.zeros(6), "soon"), "t0"),
        (lambda: region_of_attraction(model, traj, span=(1.0, 0.0)), r"span\[1\] must be greater than span\[0\]"),
        (lambda: region_of_attraction(model, traj, span=5.0), "span must be a pair"),
        (lambda: region_of_attraction(model, traj, Kp=[1.0, 2.0], span=span), "Kp"),
        (lambda: region_of_attraction(model, traj, span=span, x0=np.zeros(5)), "x0"),
        (lambda: region_of_attraction(model, traj, span=span, bounds=reference_bounds(traj, 0.0, 6.0)), "bounds"),
        (lambda: roa_versus_gains(model, traj, [1.0, 0.0], span=span), "gains"),
        (lambda: roa_versus_gains(model, traj, [], span=span), "gains"),
        (lambda: roa_versus_gains(model, traj, 1.0, span=span), "gains"),
        (lambda: transient_factor(model, -1.0), "Kp"),
        (lambda: proof_assumptions(None), "model must be a VehicleModel"),
        (lambda: proof_assumptions(model, Kd=-1.0), "Kd"),
    ]


@pytest.mark.parametrize("index", range(25))
def test_bad_arguments_name_the_argument(index: int) -> None:
    call, match = _bad_calls()[index]
    with pytest.raises(InvalidArgumentError, match=match):
        call()


def test_cli_roa_reports_the_region(capsys) -> None:
    assert main(["roa", "--scenario", "paper-case1"]) == 0
    out = capsys.readouterr().out
    assert "tau_max = u_max/||B^+||_inf = 318.14 N" in out
    assert "EMPTY" in out and "||gamma(0)||_2 = 1.3167, NOT inside" in out
    assert "as printed" in out
    table = out.splitlines()[-5:]
    assert [float(line.split()[0]) for line in table] == [0.1, 0.2, 0.5, 1.0, 2.0]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--kp", "0"], "--kp must be finite and > 0"),
        (["--kd", "-1"], "--kd must be finite and > 0"),
    ],
)
def test_cli_roa_bad_gain_exits_2_with_one_line(argv: list, match: str, capsys) -> None:
    assert main(["roa", "--scenario", "paper-case1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0] and err[0].startswith("lmpc-cvx roa: error:")


# --- the package ----------------------------------------------------------------------------------------
PUBLIC = [
    "DEFAULT_GAINS",
    "SQRT2",
    "Condition36",
    "CoriolisDampingBounds",
    "GainRow",
    "ProofAssumptions",
    "ReferenceBounds",
    "RegionOfAttraction",
    "TrajectoryBounds",
    "condition_36",
    "coriolis_damping_bounds",
    "force_limit",
    "format_region",
    "gamma0",
    "proof_assumptions",
    "psi_d_bounds",
    "reference_bounds",
    "region_of_attraction",
    "roa_versus_gains",
    "trajectory_bounds",
    "transient_factor",
]


def test_theory_is_a_package_that_reexports_its_public_names() -> None:
    import importlib

    theory = importlib.import_module("lmpc_cvx.theory")
    assert hasattr(theory, "__path__")  # a package, split by job
    assert sorted(theory.__all__) == sorted(PUBLIC)
    owners = {}
    for name in PUBLIC:
        obj = getattr(theory, name)
        owners[name] = getattr(obj, "__module__", None)
    assert owners["trajectory_bounds"] == owners["force_limit"] == "lmpc_cvx.theory.bounds"
    assert owners["region_of_attraction"] == owners["transient_factor"] == "lmpc_cvx.theory.region"
    assert owners["format_region"] == "lmpc_cvx.theory.report"


def test_theory_modules_import_no_private_names_and_stay_small() -> None:
    import ast
    from pathlib import Path

    import lmpc_cvx.theory as theory

    for path in Path(theory.__file__).parent.glob("*.py"):
        source = path.read_text()
        assert len(source.splitlines()) <= 400, path.name
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.ImportFrom):
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, (path.name, node.module, private)
