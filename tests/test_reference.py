"""Trajectories and the augmented reference (7)-(9)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from lmpc_cvx import (
    AssumptionViolationError,
    Backstepping,
    FalconModel,
    InvalidArgumentError,
    Trajectory,
    augmented_reference,
)
from lmpc_cvx.model import rotation, wrap_angle
from lmpc_cvx.trajectory import MIN_REFERENCE_SPEED


def _waypoints() -> Trajectory:
    t = np.linspace(0.0, 20.0, 11)
    xy = np.stack((0.5 * t, np.sin(0.4 * t) + 0.1 * t), axis=1)
    return Trajectory.from_waypoints(t, xy)


NAMES = ["sine", "figure-eight", "circle", "waypoints"]


@pytest.fixture(params=NAMES)
def traj(request: pytest.FixtureRequest, circle: Callable[..., Trajectory]) -> Trajectory:
    """Each kind of trajectory: the two paper cases, scalar-only callables and a spline."""
    factories = {
        "sine": Trajectory.sine,
        "figure-eight": Trajectory.figure_eight,
        "circle": circle,
        "waypoints": _waypoints,
    }
    return factories[request.param]()


def test_derivatives_match_finite_differences(traj: Trajectory) -> None:
    t = np.linspace(0.5, 19.5, 37)
    h = 1e-5
    for f, df in ((traj.p, traj.dp), (traj.dp, traj.ddp), (traj.ddp, traj.dddp)):
        fd = (f(t + h) - f(t - h)) / (2 * h)
        scale = max(1.0, float(np.abs(df(t)).max()))
        np.testing.assert_allclose(df(t), fd, atol=1e-7 * scale)


def test_scalar_and_array_evaluation_agree(traj: Trajectory) -> None:
    t = np.array([0.3, 2.0, 7.7])
    for fn in (traj.p, traj.dp, traj.ddp, traj.dddp):
        batch = fn(t)
        assert batch.shape == (3, 2)
        for k, tk in enumerate(t):
            assert fn(float(tk)).shape == (2,)
            np.testing.assert_allclose(fn(float(tk)), batch[k], rtol=1e-12, atol=1e-14)


def test_eq7_reproduces_the_kinematics(traj: Trajectory, model: FalconModel) -> None:
    """eta_d' = R(psi_d) v_d (eq. 1), psi_d' = r_d, and v_d' is the derivative of v_d."""
    t = np.linspace(0.5, 19.5, 39)
    ref = augmented_reference(model, traj, t)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", rotation(ref.eta[:, 2]), ref.nu), ref.eta_dot, atol=1e-12)
    np.testing.assert_allclose(ref.eta_dot[:, :2], traj.dp(t), atol=1e-14)
    h = 1e-5
    up, down = augmented_reference(model, traj, t + h), augmented_reference(model, traj, t - h)
    dpsi = wrap_angle(up.eta[:, 2] - down.eta[:, 2]) / (2 * h)
    np.testing.assert_allclose(dpsi, ref.nu[:, 2], atol=1e-7)
    np.testing.assert_allclose((up.nu - down.nu) / (2 * h), ref.nu_dot, atol=1e-7)
    np.testing.assert_allclose((up.eta_dot - down.eta_dot) / (2 * h), ref.eta_ddot, atol=1e-7)
    assert np.all(ref.nu[:, 1] == 0.0)


def test_eq8_eq9_reference_force_and_thrust(model: FalconModel) -> None:
    """tau_d makes v_d a solution of the dynamics (3), and u_d = B^+ tau_d allocates it."""
    traj = Trajectory.figure_eight()
    t = np.linspace(0, 29, 30)
    ref = augmented_reference(model, traj, t)
    x_d = ref.state
    xdot = model.dynamics(x_d, ref.thrust)
    np.testing.assert_allclose(xdot[:, 3:], ref.nu_dot, atol=1e-10)
    np.testing.assert_allclose(xdot[:, :3], ref.eta_dot, atol=1e-12)
    np.testing.assert_allclose(ref.thrust, ref.tau @ model.B_pinv.T)


def test_heading_reference_of_the_paper_cases(model: FalconModel) -> None:
    ref = augmented_reference(model, Trajectory.figure_eight(), 0.0)
    assert ref.eta[2] == pytest.approx(np.arctan2(0.25, -0.5))
    ref = augmented_reference(model, Trajectory.sine(), 0.0)
    assert ref.eta[2] == pytest.approx(np.arctan2(0.5, 0.5))


def test_assumption_1_violation_names_the_time() -> None:
    # x_d = (t - 3)^3 / 3, y_d = 0: the speed vanishes at t = 3 s
    traj = Trajectory.from_callables(
        lambda t: np.array([(t - 3.0) ** 3 / 3.0, 0.0]),
        lambda t: np.array([(t - 3.0) ** 2, 0.0]),
        lambda t: np.array([2.0 * (t - 3.0), 0.0]),
        lambda t: np.array([2.0, 0.0]),
        name="stop",
    )
    with pytest.raises(AssumptionViolationError, match=r"vanishes at t = 3(\.0+\d*)? s"):
        traj.check_speed(0.0, 10.0)
    assert traj.check_speed(4.0, 10.0) > 0.9


def test_paper_trajectories_satisfy_assumption_1() -> None:
    assert Trajectory.sine().check_speed(0, 20) == pytest.approx(0.5, rel=1e-6)
    assert Trajectory.figure_eight().check_speed(0, 30) > 0.1


@pytest.mark.parametrize(
    "times, xy, match",
    [
        ([0, 1, 2], [[0, 0], [1, 1], [2, 2]], "at least 6 times"),
        ([0, 1, 2, 2, 3, 4], np.zeros((6, 2)), "strictly increasing"),
        (np.arange(6.0), np.zeros((6, 3)), r"xy must be a finite array of shape \(6, 2\)"),
    ],
)
def test_waypoints_reject_bad_input(times, xy, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        Trajectory.from_waypoints(times, xy)


def test_waypoint_spline_passes_through_points() -> None:
    t = np.linspace(0.0, 10.0, 8)
    xy = np.stack((t, np.cos(t)), axis=1)
    traj = Trajectory.from_waypoints(t, xy)
    np.testing.assert_allclose(traj.p(t), xy, atol=1e-12)


def test_non_finite_time_rejected() -> None:
    with pytest.raises(InvalidArgumentError, match="t must be finite"):
        Trajectory.sine().p(float("nan"))


# --- Assumption 1 at the times where the reference is used -----------------------------------------
def _stops_at(t_stop: float) -> Trajectory:
    """Moves along x at 0.5 m/s until ``t_stop``, then stays; the velocity is rounding noise after."""

    def moving(t: float) -> bool:
        return t < t_stop

    return Trajectory.from_callables(
        lambda t: np.array([0.5 * min(t, t_stop), 1.0]),
        # after the stop, what a computed velocity typically is: rounding noise of ~1e-16
        lambda t: np.array([0.5, 0.0]) if moving(t) else np.array([1e-16 * np.cos(7 * t), 1e-16 * np.sin(7 * t)]),
        lambda t: np.zeros(2),
        lambda t: np.zeros(2),
        name="stops",
    )


def test_stationary_waypoints_violate_assumption_1(model: FalconModel) -> None:
    """A spline through equal points has speed ~1e-16, not 0: its heading is rounding noise."""
    t = np.linspace(0.0, 10.0, 8)
    traj = Trajectory.from_waypoints(t, np.tile([3.0, -1.0], (8, 1)))
    speed = np.linalg.norm(traj.dp(t), axis=-1)
    assert np.all(speed < 1e-12)  # tiny, but (for most times) not zero
    with pytest.raises(AssumptionViolationError, match=r"speed \|\|p'\(t\)\|\| = [-+.e0-9]+ m/s vanishes at t = 0 s"):
        augmented_reference(model, traj, t)
    with pytest.raises(AssumptionViolationError, match=r"vanishes at t = 5 s"):
        augmented_reference(model, traj, 5.0)


def test_a_reference_that_stops_names_the_first_slow_time(model: FalconModel) -> None:
    traj = _stops_at(3.0)
    augmented_reference(model, traj, np.arange(0.0, 3.0, 0.1))  # fine while it moves
    with pytest.raises(AssumptionViolationError) as info:
        augmented_reference(model, traj, np.arange(0.0, 6.0, 0.5))
    message = str(info.value)
    assert "t = 3 s" in message and "1e-16 m/s" in message and "MIN_REFERENCE_SPEED" in message
    # the per-step law raises too, instead of steering to a random heading
    law = Backstepping(model, traj)
    with pytest.raises(AssumptionViolationError, match="t = 4 s"):
        law.control(4.0, np.zeros(6))


def test_speeds_above_the_threshold_are_accepted(model: FalconModel) -> None:
    slow = Trajectory.sine(speed=10 * MIN_REFERENCE_SPEED, amplitude=0.0)
    ref = augmented_reference(model, slow, np.linspace(0.0, 10.0, 11))
    np.testing.assert_allclose(ref.eta[:, 2], 0.0)
    too_slow = Trajectory.sine(speed=0.5 * MIN_REFERENCE_SPEED, amplitude=0.0)
    with pytest.raises(AssumptionViolationError, match="below MIN_REFERENCE_SPEED"):
        augmented_reference(model, too_slow, 1.0)


def test_check_speed_applies_the_absolute_threshold_too() -> None:
    """A uniformly slow reference has no relative dip; only the absolute threshold catches it."""
    crawl = Trajectory.sine(speed=1e-9, amplitude=0.0)
    with pytest.raises(AssumptionViolationError, match=r"1e-09 m/s vanishes at t = .*below MIN_REFERENCE_SPEED"):
        crawl.check_speed(0.0, 10.0)


def test_check_speed_finds_a_stop_between_samples(model: FalconModel) -> None:
    """Collinear waypoints with a repeated point: the spline reverses along the line (a cusp)."""
    t = np.arange(8.0)
    xy = np.array([[0, 0], [1, 0.5], [2, 1], [2, 1], [3, 1.5], [4, 2], [5, 2.5], [6, 3]], dtype=float)
    traj = Trajectory.from_waypoints(t, xy)
    with pytest.raises(AssumptionViolationError, match=r"vanishes at t = ") as info:
        traj.check_speed(0.0, 7.0)
    # the spline stops (reverses along the line) three times: near the start (t = 0.22 s) and on
    # both sides of the repeated point (t = 2.04 s and 2.67 s); every local minimum is refined
    t_stop = float(str(info.value).split("vanishes at t = ")[1].split(" s")[0])
    assert np.linalg.norm(traj.dp(t_stop)) < 1e-4  # t is printed to 6 digits; |p"| ~ 1 m/s^2
    with pytest.raises(AssumptionViolationError, match=r"vanishes at t = 2\.(04|66)"):
        traj.check_speed(1.0, 7.0)


# --- waypoint splines are defined on their time span only ------------------------------------------
def test_waypoint_spline_outside_its_span_raises() -> None:
    traj = _waypoints()
    assert traj.span == (0.0, 20.0)
    for fn in (traj.p, traj.dp, traj.ddp, traj.dddp, traj.derivatives):
        with pytest.raises(InvalidArgumentError, match=r"t = 20\.5 s is outside the time span \[0, 20\] s"):
            fn(20.5)
    with pytest.raises(InvalidArgumentError, match=r"t = -1 s is outside"):
        traj.p(np.array([-1.0, 0.0, 1.0]))
    with pytest.raises(InvalidArgumentError, match="outside the time span"):
        augmented_reference(FalconModel(), traj, np.arange(0.0, 21.0, 0.5))


def test_waypoint_spline_accepts_its_whole_span() -> None:
    traj = _waypoints()
    traj.derivatives(np.linspace(0.0, 20.0, 41))
    traj.p(20.0 + 1e-12)  # the rounding of t = k dt at the end
    assert Trajectory.sine().span is None
    Trajectory.sine().p(1e6)  # analytic trajectories have no span


def test_a_controller_look_ahead_beyond_the_waypoints_is_reported() -> None:
    from lmpc_cvx import LMPC

    t = np.linspace(0.0, 5.0, 11)
    traj = Trajectory.from_waypoints(t, np.stack((0.5 * t, 0.2 * t), axis=1))
    ctrl = LMPC(FalconModel(), traj, horizon=5, dt=0.1)
    x0 = np.array([0.0, 0.0, np.arctan2(0.2, 0.5), 0.5, 0.0, 0.0])
    ctrl.control(4.4, x0)  # looks ahead to 4.9 s
    with pytest.raises(InvalidArgumentError, match=r"t = 5\.1 s is outside the time span \[0, 5\] s"):
        ctrl.control(4.6, x0)
