"""Extreme inputs: a huge sampling period, unphysical or badly scaled vehicles, headings near 1e9 rad."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmpc_cvx import LMPC, Backstepping, InvalidArgumentError, Trajectory, simulate
from lmpc_cvx._validation import MAX_DT
from lmpc_cvx.control.certify import CONTRACTION_RTOL
from lmpc_cvx.scenarios import scenario
from lmpc_cvx.settings import HorizonSettings
from lmpc_cvx.sim.loop import SPEED_SAMPLES_PER_STEP
from lmpc_cvx.trajectory import MAX_SPEED_SAMPLES
from lmpc_cvx.vehicles import VehicleParameters, vehicle
from lmpc_cvx.vehicles.frames import reduce_angle, wrap_angle

SINE = scenario("paper-case1")


# --- point 5: the sampling period and the work of the speed check ---------------------------------------
@pytest.mark.parametrize("dt", [MAX_DT * (1 + 1e-12), 1e3, 1e9])
def test_a_sampling_period_beyond_max_dt_is_refused(dt: float) -> None:
    with pytest.raises(InvalidArgumentError, match=r"dt must be > 0 and at most MAX_DT = 60 s"):
        HorizonSettings(dt=dt)
    with pytest.raises(InvalidArgumentError, match=r"dt must be > 0 and at most MAX_DT = 60 s"):
        LMPC(SINE.model, SINE.trajectory, dt=dt)
    with pytest.raises(InvalidArgumentError, match=r"dt must be > 0 and at most MAX_DT = 60 s"):
        simulate(SINE.model, Backstepping(SINE.model, SINE.trajectory), SINE.trajectory, SINE.x0, steps=3, dt=dt)


class Counting:
    """The paper's sine trajectory with a count of the times at which its speed is evaluated."""

    def __init__(self) -> None:
        self.base = Trajectory.sine()
        self.times = 0

    def dp(self, t: np.ndarray) -> np.ndarray:
        self.times += np.size(t)
        return self.base.dp(t)

    def trajectory(self) -> Trajectory:
        b = self.base
        return Trajectory.from_callables(b.p, self.dp, b.ddp, b.dddp, name="counted")


def test_the_speed_check_refuses_more_than_max_samples() -> None:
    counted = Counting()
    with pytest.raises(InvalidArgumentError, match=r"needs 5e\+10 samples, more than max_samples = 10000000"):
        counted.trajectory().check_speed(0.0, 1e9)
    assert counted.times <= 1  # refused before sampling (the one evaluation checks the function's shape)


def test_the_speed_checks_work_grows_with_steps_not_with_dt() -> None:
    """At dt = 60 s (the longest), the check before a run samples SPEED_SAMPLES_PER_STEP a step, plus refinements."""
    steps = 200
    for dt in (0.1, MAX_DT):
        counted = Counting()
        traj = counted.trajectory()
        simulate(SINE.model, Backstepping(SINE.model, traj), traj, SINE.x0, steps=steps, dt=dt, progress=lambda _: ())
        grid = max(50.0 * steps * dt, SPEED_SAMPLES_PER_STEP * steps) if dt <= 1.0 else SPEED_SAMPLES_PER_STEP * steps
        refinements = 1000 * 60  # at most 1000 local minima, each a bounded scalar search of < 60 evaluations
        assert counted.times <= grid + 1000 + refinements, (dt, counted.times)
    assert MAX_SPEED_SAMPLES >= 1e6


# --- point 14: physical and numerical checks of a vehicle --------------------------------------------------
BASE = vehicle("bluerov2-heavy")


def _with(**change: object) -> VehicleParameters:
    fields = {k: getattr(BASE, k) for k in ("M_rigid", "M_added", "D_linear", "D_quadratic", "B")}
    fields |= {"thrust_lower": BASE.thrust_lower, "thrust_upper": BASE.thrust_upper}
    return VehicleParameters(name="changed", **(fields | change))


@pytest.mark.parametrize(
    "change, match",
    [
        (
            {"M_rigid": np.diag([13.5, 13.5, -0.1])},
            r"M_rigid must be positive semidefinite, got smallest eigenvalue -0.1",
        ),
        ({"M_rigid": np.array([[13.5, 20.0, 0], [20.0, 13.5, 0], [0, 0, 0.37]])}, r"M_rigid must be positive semidef"),
        ({"M_rigid": np.diag([0.0, 13.5, 0.37])}, r"M_rigid must have a positive mass in surge and sway"),
        (
            {"M_added": np.diag([6.36, -1.0, 0.222])},
            r"M_added must be positive semidefinite, got smallest eigenvalue -1",
        ),
        ({"D_linear": np.diag([13.7, -2.0, 0.0])}, r"D_linear must have a diagonal >= 0"),
        (
            {"B": np.vstack([BASE.B[:2], 1e-14 * BASE.B[2]])},
            r"B has condition number .* more than B_CONDITION_MAX = 1e\+06",
        ),
        ({"thrust_lower": np.full(4, -1e-300)}, r"thrust_lower must be within \[1e-06, 1e\+10\] in magnitude"),
        ({"thrust_upper": np.full(4, 1e300)}, r"thrust_upper must be within \[1e-06, 1e\+10\] in magnitude"),
        (
            {"M_rigid": 1e-9 * np.eye(3), "M_added": np.zeros((3, 3))},
            r"the diagonal of M must be within \[1e-06, 1e\+13\]",
        ),
        ({"D_quadratic": np.array([1e14, 0, 0])}, r"D_quadratic must have entries at most DAMPING_MAX = 1e\+13"),
    ],
)
def test_an_unphysical_or_badly_scaled_vehicle_is_refused(change: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=r"VehicleParameters\('changed'\)[.:]? ?.*" + match):
        _with(**change)


def test_the_presets_and_the_documented_exceptions_are_accepted() -> None:
    vessel = vehicle("supply-vessel")
    assert np.linalg.eigvalsh(vessel.M_rigid).min() == 0.0  # a zero yaw inertia: the rest is in M_added
    # coupling that makes the symmetric part of D_linear indefinite (a course-unstable ship)
    coupled = _with(D_linear=np.array([[13.7, 0.0, 0.0], [0.0, 0.5, 2.5], [0.0, 2.5, 0.5]]))
    assert np.linalg.eigvalsh(0.5 * (coupled.D_linear + coupled.D_linear.T)).min() < 0.0


# --- point 15: the law is 2 pi-periodic at any heading -------------------------------------------------------
@pytest.mark.parametrize("psi", [1e9, -1e9, 123456.789, 3.0 + 2.0 * math.pi])
def test_reduce_angle_is_accurate_at_any_size(psi: float) -> None:
    r = float(reduce_angle(psi))
    assert -math.pi <= r <= math.pi
    assert math.cos(r) == pytest.approx(math.cos(psi), abs=1e-15)
    assert math.sin(r) == pytest.approx(math.sin(psi), abs=1e-15)
    assert float(wrap_angle(psi)) == pytest.approx(r, abs=1e-15)
    assert float(reduce_angle(0.5)) == 0.5  # within [-pi, pi]: as is, bit for bit


@pytest.mark.parametrize("psi", [1e9, -1e9])
def test_the_law_and_12e_at_a_heading_of_1e9(psi: float) -> None:
    """The thrust and (12e) at psi = +-1e9 are those at the same heading reduced to [-pi, pi]."""
    sc = SINE
    x = np.array([0.3, -0.2, psi, 0.4, 0.05, 0.02])
    x_reduced = x.copy()
    x_reduced[2] = float(reduce_angle(psi))
    law = Backstepping(sc.model, sc.trajectory)
    h, g = law.auxiliary(x, 1.0, None)
    h_r, g_r = law.auxiliary(x_reduced, 1.0, None)
    np.testing.assert_allclose(h, h_r, rtol=1e-12, atol=1e-12 * np.abs(h_r).max())
    np.testing.assert_allclose(g, g_r, rtol=1e-12, atol=1e-12 * np.abs(g_r).max())
    ctrl = LMPC(sc.model, sc.trajectory, backend="clarabel")
    thrust, record = ctrl.control(1.0, x)
    assert record.fallback_reason is None
    contraction, _ = ctrl.contraction_at(x_reduced, 1.0)
    margin = contraction.violation(thrust) / contraction.scale(ctrl.box)
    assert margin <= CONTRACTION_RTOL
