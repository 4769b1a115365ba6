"""Argument checks: every wrong type, shape or value raises the library's error, naming the argument.

One table of calls, their exception and a pattern of the message (which names the argument
and shows the offending value); no bare NumPy or Python error may escape.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from lmpc_cvx import (
    AssumptionViolationError,
    Backstepping,
    FalconModel,
    FalconParameters,
    HorizonSettings,
    InvalidArgumentError,
    Trajectory,
    UnknownNameError,
    augmented_reference,
    rotation,
    wrap_angle,
)
from lmpc_cvx._validation import (
    all_finite,
    as_array,
    as_flag,
    as_interval,
    as_real,
    as_span,
    as_time,
    as_times,
    as_vector,
)
from lmpc_cvx.theory import gamma0, region_of_attraction, trajectory_bounds
from lmpc_cvx.trajectory import as_trajectory
from lmpc_cvx.vehicles.model import as_vehicle_model

MODEL = FalconModel()
SINE = Trajectory.sine()
LAW = Backstepping(MODEL, SINE)
X = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
U = np.zeros(4)
NAN, INF = float("nan"), float("inf")


def _zeros2(t: float) -> np.ndarray:
    return np.zeros(2)


def _callables(**override) -> Trajectory:
    fns = {"p": _zeros2, "dp": lambda t: np.array([1.0, 0.0]), "ddp": _zeros2, "dddp": _zeros2}
    fns.update(override)
    return Trajectory.from_callables(fns["p"], fns["dp"], fns["ddp"], fns["dddp"])


def _late_shape_error() -> Trajectory:
    """Right at t = 0, where it is probed, wrong elsewhere."""
    return _callables(dddp=lambda t: np.zeros(2) if t == 0 else np.zeros(3))


def _late_nan() -> Trajectory:
    return _callables(dp=lambda t: np.array([1.0, 0.0 if t < 0.5 else NAN]))


SCALAR_FIELDS = [f.name for f in fields(FalconParameters) if f.name != "B"]

# fmt: off
PARAMETER_CASES = [
    pytest.param(lambda name=name, bad=bad: FalconParameters(**{name: bad}), InvalidArgumentError,
                 rf"FalconParameters\.{name} must be {what}", id=f"FalconParameters.{name}={bad!r}")
    for name in SCALAR_FIELDS
    for bad, what in ((NAN, "finite, got nan"), (INF, "finite, got inf"), ("abc", "a number, got 'abc'"),
                      ([1.0, 2.0], r"a number, got \[1\. 2\.\]"), (None, "a number, got None"),
                      (True, "a number, got True"))
]
# fmt: on

# fmt: off
CASES = [
    *PARAMETER_CASES,
    # --- FalconParameters: values ----------------------------------------------------------------
    (lambda: FalconParameters(m=-1.0), InvalidArgumentError, r"FalconParameters\.m must be finite and > 0, got -1"),
    (lambda: FalconParameters(Iz=0), InvalidArgumentError, r"FalconParameters\.Iz must be finite and > 0, got 0"),
    (lambda: FalconParameters(Xu=0.0), InvalidArgumentError, r"FalconParameters\.Xu must be finite and > 0"),
    (lambda: FalconParameters(Dv=-1.0), InvalidArgumentError, r"FalconParameters\.Dv must be finite and >= 0"),
    (lambda: FalconParameters(u_max=-500), InvalidArgumentError, r"FalconParameters\.u_max must be finite and > 0"),
    (lambda: FalconParameters(X_udot=200.0), InvalidArgumentError, r"non-positive inertia M = diag\(-84\.0"),
    (lambda: FalconParameters(B=((1, 2, 3, 4), (1, 2), (1, 2, 3, 4))), InvalidArgumentError,
     r"FalconParameters\.B must be a finite 3x4 matrix of numbers, got \(\(1, 2, 3, 4\), \(1, 2\)"),
    (lambda: FalconParameters(B=[["a"] * 4] * 3), InvalidArgumentError,
     r"FalconParameters\.B must be a finite 3x4 matrix of numbers"),
    (lambda: FalconParameters(B=np.full((3, 4), NAN)), InvalidArgumentError,
     r"FalconParameters\.B must be a finite 3x4 matrix, got shape \(3, 4\)"),
    (lambda: FalconParameters(B=np.eye(3)), InvalidArgumentError,
     r"FalconParameters\.B must be a finite 3x4 matrix, got shape \(3, 3\)"),
    (lambda: FalconParameters().scaled("big"), InvalidArgumentError, "hydro_error must be a number, got 'big'"),
    (lambda: FalconParameters().scaled(-1.5), InvalidArgumentError, "hydro_error must be finite and > -1, got -1.5"),
    # --- FalconModel ----------------------------------------------------------------------------------
    (lambda: FalconModel("falcon"), InvalidArgumentError, "params must be a FalconParameters, got str"),
    (lambda: FalconModel(hydro_error=[0.3]), InvalidArgumentError, r"hydro_error must be a number, got \[0\.3\]"),
    (lambda: FalconModel(hydro_error=INF), InvalidArgumentError, "hydro_error must be finite, got inf"),
    (lambda: MODEL.step(X, U, 0.0), InvalidArgumentError, "dt must be finite and > 0, got 0.0"),
    (lambda: MODEL.step(X, U, -0.1), InvalidArgumentError, r"dt must be finite and > 0, got -0\.1"),
    (lambda: MODEL.step(X, U, NAN), InvalidArgumentError, "dt must be finite and > 0, got nan"),
    (lambda: MODEL.step(X, U, INF, integrator="rk4"), InvalidArgumentError, "dt must be finite and > 0, got inf"),
    (lambda: MODEL.step(X, U, "0.1"), InvalidArgumentError, "dt must be a number, got '0.1'"),
    (lambda: MODEL.step(X, U, 0.1, integrator="midpoint"), UnknownNameError,
     r"integrator must be one of \('euler', 'rk4'\), got 'midpoint'"),
    (lambda: MODEL.step(X, U, 0.1, integrator=None), UnknownNameError, "integrator must be one of .*, got None"),
    (lambda: MODEL.step(X[:5], U, 0.1), InvalidArgumentError,
     r"x must have shape \(6,\) or \(\.\.\., 6\), got shape \(5,\)"),
    (lambda: MODEL.step(X, U[:3], 0.1), InvalidArgumentError, r"thrust must have shape \(4,\) or \(\.\.\., 4\)"),
    (lambda: MODEL.step(X, "full", 0.1), InvalidArgumentError, "thrust must be a numeric array .*, got 'full'"),
    (lambda: MODEL.step(X, U, 0.1, disturbance=[1.0, 2.0]), InvalidArgumentError,
     r"disturbance must have shape \(3,\) or \(\.\.\., 3\), got shape \(2,\)"),
    (lambda: MODEL.dynamics(np.zeros((2, 6)), np.zeros((3, 4))), InvalidArgumentError,
     r"incompatible batch shapes: x \(2, 6\), thrust \(3, 4\)"),
    (lambda: MODEL.step_jacobians(X, U, 0.0), InvalidArgumentError, "dt must be finite and > 0"),
    (lambda: MODEL.step_jacobians(X, U, 0.1, integrator="heun"), UnknownNameError, "got 'heun'"),
    (lambda: MODEL.discrete_jacobians(np.zeros((3, 6)), np.zeros((3, 4)), NAN), InvalidArgumentError,
     "dt must be finite and > 0, got nan"),
    (lambda: MODEL.discrete_jacobians(np.zeros((3, 5)), np.zeros((3, 4)), 0.1), InvalidArgumentError,
     r"x must have shape \(6,\) or \(\.\.\., 6\), got shape \(3, 5\)"),
    (lambda: MODEL.discrete_jacobians(X, U, 0.1, integrator="exact"), UnknownNameError, "got 'exact'"),
    (lambda: MODEL.jacobian_state(np.zeros((6, 1))), InvalidArgumentError, r"x must have shape .*got shape \(6, 1\)"),
    (lambda: MODEL.coriolis([1.0, 2.0]), InvalidArgumentError, r"v must have shape \(3,\)"),
    (lambda: MODEL.damping("slow"), InvalidArgumentError, "v must be a numeric array"),
    (lambda: MODEL.coriolis_damping_force(np.zeros(3), np.zeros(4)), InvalidArgumentError, r"w must have shape \(3,\)"),
    (lambda: MODEL.check_state([NAN] * 6), InvalidArgumentError, r"x must be finite, got \[nan"),
    (lambda: MODEL.check_thrust([1.0, 2.0], "u0"), InvalidArgumentError, r"u0 must have shape \(4,\), got shape \(2,\)"),
    (lambda: rotation("north"), InvalidArgumentError, "psi must be a numeric array, got 'north'"),
    (lambda: wrap_angle([[1.0], ["x"]]), InvalidArgumentError, "angle must be a numeric array"),
    # --- Trajectory -----------------------------------------------------------------------------------
    (lambda: _callables(p=lambda t: np.zeros(3)), InvalidArgumentError,
     r"custom\.p\(t\) must return shape \(2,\), got \(3,\)"),
    (lambda: _callables(dp=lambda t: "fast"), InvalidArgumentError, r"custom\.dp\(t\) must return numbers, got 'fast'"),
    (lambda: _callables(ddp=lambda t: [1.0, "a"]), InvalidArgumentError, r"custom\.ddp\(t\) must return numbers"),
    (lambda: _callables(dddp=lambda t: None), InvalidArgumentError, r"custom\.dddp\(t\) must return shape \(2,\)"),
    (lambda: _callables(p="circle"), InvalidArgumentError, "p must be callable, got 'circle'"),
    (lambda: Trajectory.from_callables(_zeros2, _zeros2, _zeros2, _zeros2, name=3), InvalidArgumentError,
     "name must be a string, got 3"),
    (lambda: _late_shape_error().dddp(1.0), InvalidArgumentError,
     r"custom\.dddp\(t\) must return shape \(2,\), got \(3,\)"),
    (lambda: _late_shape_error().dddp([0.5, 1.0]), InvalidArgumentError,
     r"custom\.dddp\(t\) must return shape \(2,\), got \(3,\) at t = 0\.5"),
    (lambda: _late_nan().dp(1.0), InvalidArgumentError, r"custom\.dp\(t\) returned a non-finite value at t = 1\.0"),
    (lambda: Trajectory(_zeros2, _zeros2, _zeros2, _zeros2, span=(1.0, 0.0)), InvalidArgumentError,
     r"span\[1\] must be greater than span\[0\], got span\[0\]=1\.0, span\[1\]=0\.0"),
    (lambda: Trajectory(_zeros2, _zeros2, _zeros2, _zeros2, fused="yes"), InvalidArgumentError,
     "fused must be callable or None, got 'yes'"),
    (lambda: Trajectory.sine(speed="fast"), InvalidArgumentError, "speed must be a number, got 'fast'"),
    (lambda: Trajectory.sine(amplitude=INF), InvalidArgumentError, "amplitude must be finite, got inf"),
    (lambda: Trajectory.figure_eight(omega=NAN), InvalidArgumentError, "omega must be finite, got nan"),
    (lambda: SINE.p("noon"), InvalidArgumentError, "t must be a real number or a 1-D array of them, got 'noon'"),
    (lambda: SINE.derivatives([0.0, NAN]), InvalidArgumentError, r"t must be finite, got \[ 0\. nan\]"),
    (lambda: SINE.dp(np.zeros((2, 2))), InvalidArgumentError, r"t must be a scalar or a 1-D array, got shape \(2, 2\)"),
    (lambda: Trajectory.from_waypoints("abcdef", np.zeros((6, 2))), InvalidArgumentError,
     "times must be a 1-D array of numbers, got 'abcdef'"),
    (lambda: Trajectory.from_waypoints(range(6), [[0, 0]] * 5 + [[1]]), InvalidArgumentError,
     r"xy must be a numeric array of shape \(len\(times\), 2\)"),
    (lambda: Trajectory.from_waypoints([0, 1, 2, 3, 4, NAN], np.zeros((6, 2))), InvalidArgumentError,
     "times must be finite and strictly increasing, got"),
    (lambda: SINE.check_speed(5.0, 1.0), InvalidArgumentError, "t1 must be greater than t0, got t0=5.0, t1=1.0"),
    (lambda: SINE.check_speed(0.0, NAN), InvalidArgumentError, "t1 must be finite, got nan"),
    (lambda: SINE.check_speed(0.0, 1.0, samples_per_second=0), InvalidArgumentError,
     "samples_per_second must be finite and > 0, got 0"),
    (lambda: SINE.check_speed(0.0, 1.0, rtol=-1e-3), InvalidArgumentError, "rtol must be finite and >= 0, got -0.001"),
    (lambda: augmented_reference(None, SINE, 0.0), InvalidArgumentError, "model must be a VehicleModel, got NoneType"),
    (lambda: augmented_reference(MODEL, None, 0.0), InvalidArgumentError, "trajectory must be a Trajectory, got NoneType"),
    (lambda: augmented_reference(MODEL, Trajectory.sine(speed=0.0, amplitude=0.0), 1.0), AssumptionViolationError,
     r"speed \|\|p'\(t\)\|\| = 0 m/s vanishes at t = 1 s"),
    # --- Backstepping ---------------------------------------------------------------------------------
    (lambda: Backstepping("falcon", SINE), InvalidArgumentError, "model must be a VehicleModel, got str"),
    (lambda: Backstepping(MODEL, None), InvalidArgumentError, "trajectory must be a Trajectory, got NoneType"),
    (lambda: Backstepping(MODEL, SINE, saturate="yes"), InvalidArgumentError, "saturate must be True or False, got 'yes'"),
    (lambda: Backstepping(MODEL, SINE, Kp="stiff"), InvalidArgumentError, "Kp must be a real numeric matrix, got 'stiff'"),
    (lambda: LAW.control(0.0, [NAN, 0, 0, 0, 0, 0]), InvalidArgumentError, r"x must be finite, got \[nan"),
    (lambda: LAW.control(0.0, [0, 0, 0, INF, 0, 0]), InvalidArgumentError, r"x must be finite, got \[ *0\. +0\. +0\. +inf"),
    (lambda: LAW.control(0.0, X[:5]), InvalidArgumentError, r"x must have shape \(6,\), got shape \(5,\)"),
    (lambda: LAW.control(NAN, X), InvalidArgumentError, "t must be finite, got nan"),
    (lambda: LAW.control("now", X), InvalidArgumentError, "t must be a number, got 'now'"),
    (lambda: LAW.control([0.0, 0.1], X), InvalidArgumentError, r"t must be a number, got \[0\. +0\.1\]"),
    (lambda: LAW.tau(X[:4], 0.0), InvalidArgumentError, r"x must have shape \(6,\) or \(\.\.\., 6\), got shape \(4,\)"),
    (lambda: LAW.V2(np.zeros((3, 6)), [0.0, 1.0]), InvalidArgumentError,
     r"x of shape \(3, 6\) does not match the 2 reference times"),
    (lambda: LAW.V2_dot_along(X, 0.0, np.zeros(3)), InvalidArgumentError, r"thrust must have shape \(4,\)"),
    (lambda: LAW.V2_dot_along(X, 0.0, U, disturbance=np.zeros(4)), InvalidArgumentError,
     r"disturbance must have shape \(3,\)"),
    (lambda: LAW.h(X, 0.0, ref="cached"), InvalidArgumentError, "ref must be an AugmentedReference or None, got str"),
    (lambda: LAW.terms(X, "t0"), InvalidArgumentError, "t must be a real number or a 1-D array of them, got 't0'"),
    (lambda: LAW.contraction_row(X, INF), InvalidArgumentError, "t must be finite, got inf"),
    # --- theory ---------------------------------------------------------------------------------------
    (lambda: region_of_attraction(MODEL, SINE, span=(0.0,)), InvalidArgumentError, r"span must be a pair \(t0, t1\)"),
    (lambda: region_of_attraction(MODEL, SINE, span=(0.0, "end")), InvalidArgumentError,
     "span\\[1\\] must be a number, got 'end'"),
    (lambda: trajectory_bounds(None, 0.0, 1.0), InvalidArgumentError, "trajectory must be a Trajectory, got NoneType"),
    (lambda: trajectory_bounds(SINE, 1.0, 0.0), InvalidArgumentError, "t1 must be greater than t0"),
    (lambda: trajectory_bounds(Trajectory.sine(speed=1e-7, amplitude=0.0), 0.0, 1.0), AssumptionViolationError,
     "p1_lo > 0 fails"),
    (lambda: gamma0(LAW, X, "start"), InvalidArgumentError, "t0 must be a number, got 'start'"),
    # --- the shared helpers ----------------------------------------------------------------------------
    (lambda: as_trajectory("trajectory", None), InvalidArgumentError, "trajectory must be a Trajectory, got NoneType"),
    (lambda: as_vehicle_model("plant", SINE), InvalidArgumentError, "plant must be a VehicleModel, got Trajectory"),
    (lambda: as_time("t", [1.0]), InvalidArgumentError, r"t must be a number, got \[1\.\]"),
    (lambda: as_time("t", np.bool_(True)), InvalidArgumentError, "t must be a number, got True"),
    (lambda: as_real("gain", -INF), InvalidArgumentError, "gain must be finite, got -inf"),
    (lambda: as_times("t", [[0.0, 1.0]]), InvalidArgumentError, r"t must be a scalar or a 1-D array, got shape \(1, 2\)"),
    (lambda: as_interval(0.0, 0.0), InvalidArgumentError, "t1 must be greater than t0"),
    (lambda: as_span("window", 3.0), InvalidArgumentError, r"window must be a pair \(t0, t1\), got 3\.0"),
    (lambda: as_flag("saturate", 1), InvalidArgumentError, "saturate must be True or False, got 1"),
    (lambda: as_array("x", [[1.0, 2.0], [3.0]], 2), InvalidArgumentError, "x must be a numeric array with a last axis of 2"),
    (lambda: as_array("x", 1.0, 6), InvalidArgumentError, r"x must have shape \(6,\) or \(\.\.\., 6\), got shape \(\)"),
    (lambda: as_vector("x0", [[0.0] * 6, [0.0] * 5], 6), InvalidArgumentError, "x0 must be a real numeric vector of length 6"),
]
# fmt: on


@pytest.mark.parametrize("call, exception, match", CASES)
def test_bad_arguments_raise_the_library_error(call, exception: type[Exception], match: str) -> None:
    with pytest.raises(exception, match=match) as info:
        call()
    # the library's errors only, never a bare NumPy or Python one
    assert isinstance(info.value, InvalidArgumentError), type(info.value)


# --- what must keep working ---------------------------------------------------------------------------
@pytest.mark.filterwarnings("error")  # and without floating-point warnings
@pytest.mark.parametrize("size", [6, 1000])  # the entry-by-entry and the summing path
def test_all_finite_does_not_overflow_on_large_finite_entries(size: int) -> None:
    big = np.zeros(size)
    big[:2] = 1e308
    assert all_finite(big)
    assert all_finite(np.full(size, 1.7e308), np.full((size, 2), -1.7e308))
    for bad in (NAN, INF, -INF):
        hole = np.ones(size)
        hole[-1] = bad
        assert not all_finite(big, hole)
    both = np.zeros(size)
    both[:2] = INF, -INF  # the sum is NaN
    assert not all_finite(both)
    big[-1] = INF
    assert not all_finite(big)
    assert all_finite(np.zeros(0), np.ones((3, 3)), np.float64(2.0), [1.0, 2.0])


def test_huge_finite_states_are_finite() -> None:
    x0 = [1e308, 1e308, 0.0, 0.0, 0.0, 0.0]
    np.testing.assert_array_equal(MODEL.check_state(x0, "x0"), x0)
    np.testing.assert_array_equal(as_vector("x0", x0, 6), x0)


def test_parameters_are_stored_as_floats() -> None:
    """Python and NumPy numbers are accepted and stored as floats; B as nested tuples (hashable)."""
    p = FalconParameters(m=np.float32(116.0), u_max=500, B=np.array(FalconParameters().B))
    assert type(p.m) is float and type(p.u_max) is float and p.m == 116.0
    assert p.B == FalconParameters().B and hash(p) == hash(FalconParameters())
    np.testing.assert_array_equal(FalconModel(p).M, MODEL.M)


def test_a_callable_undefined_at_zero_is_checked_when_evaluated() -> None:
    """The construction probe at t = 0 skips a function that raises there (defined for t > 0 only)."""
    traj = Trajectory.from_callables(
        lambda t: np.array([math.log(t), 0.0]),
        lambda t: np.array([1.0 / t, 0.0]),
        lambda t: np.array([-1.0 / t**2, 0.0]),
        lambda t: np.array([2.0 / t**3, 0.0]),
        name="log",
    )
    np.testing.assert_allclose(traj.dp(2.0), [0.5, 0.0])
    np.testing.assert_allclose(traj.p([1.0, math.e]), [[0.0, 0.0], [1.0, 0.0]])


def test_constant_outputs_still_broadcast_over_times() -> None:
    traj = Trajectory(
        lambda t: np.stack((np.asarray(t), np.zeros_like(t)), axis=-1),
        lambda t: np.array([1.0, 0.0]),
        lambda t: np.zeros(2),
        lambda t: np.zeros(2),
    )
    np.testing.assert_array_equal(traj.dp(np.arange(3.0)), [[1.0, 0.0]] * 3)


def test_control_still_returns_the_same_thrust() -> None:
    thrust, record = LAW.control(0.0, X)
    h, _ = LAW.auxiliary(X, 0.0)
    np.testing.assert_array_equal(thrust, h)
    assert record.t == 0.0


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: as_vector("x0", np.array([0.5 + 3j, 0, 0, 0, 0, 0]), 6), "x0"),
        (lambda: HorizonSettings(u_max=np.array([1 + 5j] * 4)), "u_max"),
        (lambda: HorizonSettings(Q=np.eye(6) * (1 + 1j)), "Q"),
        (lambda: MODEL.step(np.zeros(6), np.zeros(4) + 1j, 0.1), "thrust"),
        (lambda: MODEL.step(np.zeros(6) + 0j, np.zeros(4), 0.1), "x"),
        (lambda: FalconParameters(B=np.ones((3, 4)) * 1j), "B"),
        (lambda: Trajectory.from_waypoints(np.arange(6.0) + 0j, np.zeros((6, 2))), "times"),
    ],
)
def test_complex_numbers_are_refused_not_truncated(call, match: str) -> None:
    """A complex array is an error naming the argument, never silently cast to its real part."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: the value is refused before any cast
        with pytest.raises(InvalidArgumentError, match=match):
            call()
