"""Heading wrap-around: references that turn through +-pi many times.

A circle of radius 2 m at 0.3 rad/s turns the reference heading by 18 rad in 60 s,
crossing +-pi three times, where atan2 in eq. (7) jumps by 2 pi. Every controller must
follow it without the vehicle spinning a full turn to "unwind": the change of the
vehicle's (continuous) heading must equal the change of the unwrapped reference heading.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from lmpc_cvx import LMPC, Backstepping, FalconModel, Trajectory, simulate
from lmpc_cvx.model import wrap_angle

RADIUS, RATE, DT, STEPS = 2.0, 0.3, 0.1, 600


def controllers(model: FalconModel, traj: Trajectory) -> dict:
    out = {
        "backstepping": lambda: Backstepping(model, traj),
        "lmpc-condensed": lambda: LMPC(model, traj, backend="clarabel"),
        "lmpc-sparse-rk4": lambda: LMPC(model, traj, backend="osqp", form="sparse", integrator="rk4"),
    }
    try:
        import casadi  # noqa: F401

        from lmpc_cvx.control.nmpc import NMPC

        out["nmpc"] = lambda: NMPC(model, traj)
    except ImportError:  # pragma: no cover
        pass
    return out


NAMES = ["backstepping", "lmpc-condensed", "lmpc-sparse-rk4", "nmpc"]


@pytest.mark.parametrize("turns", [0, 3, -2])
@pytest.mark.parametrize("name", NAMES)
def test_tracks_a_multi_turn_heading_without_unwinding(
    name: str, turns: int, circle: Callable[..., Trajectory]
) -> None:
    model, traj = FalconModel(), circle(RADIUS, RATE)
    factories = controllers(model, traj)
    if name not in factories:
        pytest.skip("the nonlinear reference needs CasADi: pip install 'lmpc-cvx[nmpc]'")
    # start near the reference, with the heading state offset by whole turns
    x0 = np.array([2.2, -0.1, np.pi / 2 - 0.2 + 2 * np.pi * turns, 0.0, 0.0, 0.0])
    result = simulate(model, factories[name](), traj, x0, STEPS, dt=DT)
    psi_d = np.unwrap(result.reference[:, 2])
    assert np.ptp(psi_d) > 5 * np.pi  # the reference really turns through +-pi several times
    assert np.max(np.abs(np.diff(result.reference[:, 2]))) > np.pi  # and atan2 jumps
    # no unwinding: the vehicle's heading changed as much as the unwrapped reference's
    # (up to the initial heading error of 0.2 rad, which the controller removes)
    turned = (result.x[-1, 2] - result.x[0, 2]) - (psi_d[-1] - psi_d[0])
    assert abs(turned) < 0.5, turned
    # and once converged the wrapped heading error is small everywhere
    err = wrap_angle(result.x[100:, 2] - result.reference[100:, 2])
    assert np.max(np.abs(err)) < 0.1
    assert result.mse["psi"] < 0.05
    assert np.all(np.abs(result.thrust) <= 500.0)
