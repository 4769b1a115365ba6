"""Trajectories and the augmented reference (7)-(9)."""

from __future__ import annotations

import numpy as np
import pytest

from lmpc_cvx import AssumptionViolationError, FalconModel, InvalidArgumentError, Trajectory, augmented_reference
from lmpc_cvx.model import rotation, wrap_angle

from .conftest import circle


def _waypoints() -> Trajectory:
    t = np.linspace(0.0, 20.0, 11)
    xy = np.stack((0.5 * t, np.sin(0.4 * t) + 0.1 * t), axis=1)
    return Trajectory.from_waypoints(t, xy)


TRAJECTORIES = {
    "sine": Trajectory.sine,
    "figure-eight": Trajectory.figure_eight,
    "circle": circle,
    "waypoints": _waypoints,
}


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_derivatives_match_finite_differences(name: str) -> None:
    traj = TRAJECTORIES[name]()
    t = np.linspace(0.5, 19.5, 37)
    h = 1e-5
    for f, df in ((traj.p, traj.dp), (traj.dp, traj.ddp), (traj.ddp, traj.dddp)):
        fd = (f(t + h) - f(t - h)) / (2 * h)
        scale = max(1.0, float(np.abs(df(t)).max()))
        np.testing.assert_allclose(df(t), fd, atol=1e-7 * scale)


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_scalar_and_array_evaluation_agree(name: str) -> None:
    traj = TRAJECTORIES[name]()
    t = np.array([0.3, 2.0, 7.7])
    for fn in (traj.p, traj.dp, traj.ddp, traj.dddp):
        batch = fn(t)
        assert batch.shape == (3, 2)
        for k, tk in enumerate(t):
            assert fn(float(tk)).shape == (2,)
            np.testing.assert_allclose(fn(float(tk)), batch[k], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_eq7_reproduces_the_kinematics(name: str, model: FalconModel) -> None:
    """eta_d' = R(psi_d) v_d (eq. 1), psi_d' = r_d, and v_d' is the derivative of v_d."""
    traj = TRAJECTORIES[name]()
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
