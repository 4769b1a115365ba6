"""The shared options of problem (12): one validated, frozen HorizonSettings for the LMPC and the NMPC."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lmpc_cvx import LMPC, scenario
from lmpc_cvx.errors import InvalidArgumentError, UnknownNameError, UnknownOptionError
from lmpc_cvx.settings import HorizonSettings, field_names


@pytest.mark.parametrize(
    "kwargs, exception, match",
    [
        ({"horizon": 0}, InvalidArgumentError, "horizon"),
        ({"horizon": 2.5}, InvalidArgumentError, "horizon"),
        ({"horizon": True}, InvalidArgumentError, "horizon"),
        ({"dt": 0.0}, InvalidArgumentError, "dt"),
        ({"dt": float("nan")}, InvalidArgumentError, "dt"),
        ({"dt": "fast"}, InvalidArgumentError, "dt"),
        ({"Q": -1.0}, InvalidArgumentError, "Q must be positive semidefinite"),
        ({"Q": [1.0, 2.0]}, InvalidArgumentError, "Q"),
        ({"R": 0.0}, InvalidArgumentError, "R must be positive definite"),
        ({"R": "abc"}, InvalidArgumentError, "R"),
        ({"P": np.full((6, 6), np.inf)}, InvalidArgumentError, "P must be finite"),
        ({"Kp": np.diag([1.0, 1.0, -1.0])}, InvalidArgumentError, "Kp must be positive definite"),
        ({"Kd": [[1.0, 2.0], [3.0, 4.0]]}, InvalidArgumentError, "Kd"),
        ({"u_max": 0.0}, InvalidArgumentError, "u_max"),
        ({"u_max": "abc"}, InvalidArgumentError, "u_max"),
        ({"u_max": [1.0, 2.0]}, InvalidArgumentError, "u_max"),
        ({"integrator": "rk45"}, UnknownNameError, "integrator"),
        ({"integrator": 4}, UnknownNameError, "integrator"),
        ({"auxiliary": "clipped"}, UnknownNameError, "auxiliary"),
        ({"contraction": "yes"}, InvalidArgumentError, "contraction"),
    ],
)
def test_bad_settings_name_the_field(kwargs: dict, exception: type, match: str) -> None:
    with pytest.raises(exception, match=match):
        HorizonSettings(**kwargs)


def test_settings_are_frozen_and_validated_once() -> None:
    s = HorizonSettings(Q=2.0, R=[1e-4, 1e-4, 1e-4, 1e-4], u_max=400.0)
    assert s.Q.shape == (6, 6) and s.R.shape == (4, 4) and s.Kp.shape == (3, 3)
    # the thrust weight and bound keep their form until the vehicle fixes the number of thrusters
    assert s.u_max.shape == () and float(s.u_max) == 400.0
    np.testing.assert_array_equal(HorizonSettings(R=1e-4).thrust_weight(6), 1e-4 * np.eye(6))
    np.testing.assert_array_equal(s.thrust_weight(4), np.diag(np.full(4, 1e-4)))
    with pytest.raises(
        InvalidArgumentError,
        match=r"R must be a scalar, a diagonal of 6 or a 6 x 6 matrix for the 6 thrusters, got shape \(4, 4\)",
    ):
        s.thrust_weight(6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.horizon = 3  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        s.Q[0, 0] = 1.0
    assert s.replace(horizon=7).horizon == 7 and s.horizon == 5
    assert s.replace(horizon=7) == HorizonSettings(Q=2.0, R=[1e-4] * 4, u_max=400.0, horizon=7)
    with pytest.raises(InvalidArgumentError, match="dt"):
        s.replace(dt=-1.0)


def test_unknown_options_raise_typeerror_listing_the_valid_ones() -> None:
    sc = scenario("paper-case1")
    with pytest.raises(UnknownOptionError, match="horizn.*valid options: horizon") as info:
        LMPC(sc.model, sc.trajectory, "daqp", horizn=5)
    assert isinstance(info.value, TypeError)
    with pytest.raises(UnknownOptionError, match="horizn"):
        HorizonSettings().replace(horizn=5)
    with pytest.raises(InvalidArgumentError, match="settings must be a HorizonSettings"):
        LMPC(sc.model, sc.trajectory, "daqp", settings={"horizon": 5})  # type: ignore[arg-type]


def test_lmpc_and_nmpc_share_one_settings_object() -> None:
    pytest.importorskip("casadi")
    from lmpc_cvx.control.nmpc import NMPC

    sc = scenario("paper-case1")
    settings = HorizonSettings(horizon=4, integrator="rk4", u_max=450.0)
    lmpc = LMPC(sc.model, sc.trajectory, "daqp", settings=settings)
    nmpc = NMPC(sc.model, sc.trajectory, settings=settings)
    assert lmpc.settings is settings and nmpc.settings is settings
    for ctrl in (lmpc, nmpc):
        assert ctrl.horizon == 4 and ctrl.integrator == "rk4"
        np.testing.assert_array_equal(ctrl.u_max, np.full(4, 450.0))
    # keyword overrides apply on top of the settings, which stay unchanged
    longer = LMPC(sc.model, sc.trajectory, "daqp", settings=settings, horizon=6)
    assert longer.horizon == 6 and settings.horizon == 4


def test_every_field_is_a_keyword_of_both_controllers() -> None:
    """The settings' fields are exactly the shared keywords: each one reaches the controller."""
    sc = scenario("paper-case1")
    values = {
        "horizon": 3,
        "dt": 0.05,
        "Q": 2.0,
        "R": 3e-4,
        "P": 4.0,
        "Kp": 2.0,
        "Kd": 3.0,
        "u_max": 300.0,
        "integrator": "rk4",
        "contraction": False,
        "auxiliary": "unsaturated",
    }
    assert set(values) == set(field_names())
    lmpc = LMPC(sc.model, sc.trajectory, "daqp", **values)
    assert lmpc.settings == HorizonSettings(**values)


def test_a_horizon_that_cannot_fit_in_memory_and_a_bad_time_name_the_argument() -> None:
    sc = scenario("paper-case1")
    with pytest.raises(InvalidArgumentError, match="horizon must be an integer from 1 to 1000, got 1000000000"):
        LMPC(sc.model, sc.trajectory, "daqp", horizon=10**9)
    ctrl = LMPC(sc.model, sc.trajectory, "daqp")
    for t in (None, "now", float("nan")):
        with pytest.raises(InvalidArgumentError, match="^t "):
            ctrl.control(t, sc.x0)  # type: ignore[arg-type]
