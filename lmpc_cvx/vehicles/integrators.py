"""The discrete steps of a vehicle model: explicit Euler and classical RK4, with analytic Jacobians.

The input (thrust and disturbance) is held over the step ``dt``: ``x+ = F(x, u)`` integrates
``xdot = f(x, u)`` of eq. (6) (:meth:`VehicleModel.dynamics <lmpc_cvx.vehicles.VehicleModel.dynamics>`),
and the Jacobians ``dx+/dx``, ``dx+/du`` of the linearization (eq. 9-10) follow from
``df/dx`` and the constant ``df/du`` by the chain rule through the stages.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_array, as_positive
from ..errors import UnknownNameError
from .frames import NX

Integrator = Literal["euler", "rk4"]
INTEGRATORS: tuple[str, ...] = ("euler", "rk4")


def check_integrator(integrator: object) -> str:
    """Return ``integrator`` if it is one of :data:`INTEGRATORS`, else raise :class:`UnknownNameError`.

    Parameters
    ----------
    integrator : object
        The candidate name.

    Returns
    -------
    str
    """
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise UnknownNameError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    return integrator


def integrate(
    model: Any, x: ArrayLike, thrust: ArrayLike, dt: float, disturbance: ArrayLike | None, integrator: str
) -> FloatArray:
    """One step ``x+ = F(x, thrust)`` of ``model.dynamics`` by explicit Euler or classical RK4.

    Parameters
    ----------
    model : VehicleModel
        The model whose ``dynamics`` is integrated.
    x : array_like, shape (6,) or (K, 6)
        States.
    thrust : array_like, shape (n,) or (K, n)
        Thrusts [N], held over the step.
    dt : float
        Step length [s], finite and ``> 0``.
    disturbance : array_like or None
        Body-frame generalized force, held over the step.
    integrator : str
        ``"euler"`` or ``"rk4"``.

    Returns
    -------
    ndarray, shape (6,) or (K, 6)
        The next state(s).
    """
    check_integrator(integrator)
    dt = as_positive("dt", dt)
    x = as_array("x", x, NX)
    if integrator == "euler":
        return x + dt * model.dynamics(x, thrust, disturbance)
    k1 = model.dynamics(x, thrust, disturbance)
    k2 = model.dynamics(x + 0.5 * dt * k1, thrust, disturbance)
    k3 = model.dynamics(x + 0.5 * dt * k2, thrust, disturbance)
    k4 = model.dynamics(x + dt * k3, thrust, disturbance)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate_with_jacobians(
    model: Any, x: ArrayLike, thrust: ArrayLike, dt: float, disturbance: ArrayLike | None, integrator: str
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The step of :func:`integrate` and its analytic Jacobians ``(x+, dx+/dx, dx+/dthrust)``.

    From ``model.jacobian_state`` and the constant ``model.jacobian_thrust``; for RK4 the chain
    rule runs through the four stages. Batched over leading axes.

    Parameters
    ----------
    model : VehicleModel
        The model.
    x : array_like, shape (6,) or (K, 6)
        States.
    thrust : array_like, shape (n,) or (K, n)
        Thrusts [N], held over the step.
    dt : float
        Step length [s], finite and ``> 0``.
    disturbance : array_like or None
        Body-frame generalized force, held over the step.
    integrator : str
        ``"euler"`` or ``"rk4"``.

    Returns
    -------
    x_next : ndarray, shape (..., 6)
        The next state.
    A : ndarray, shape (..., 6, 6)
        ``dx+/dx``.
    B : ndarray, shape (..., 6, n)
        ``dx+/dthrust``.
    """
    n = model.n_thrusters
    check_integrator(integrator)
    dt = as_positive("dt", dt)
    x = as_array("x", x, NX)
    thrust = as_array("thrust", thrust, model.n_thrusters)
    eye = np.eye(NX)
    Fu = model.jacobian_thrust
    if integrator == "euler":
        x_next = x + dt * model.dynamics(x, thrust, disturbance)
        A = eye + dt * model.jacobian_state(x)
        Bd = np.broadcast_to(dt * Fu, A.shape[:-2] + (NX, n)).copy()
        return x_next, A, Bd
    h = 0.5 * dt
    k1 = model.dynamics(x, thrust, disturbance)
    J1 = model.jacobian_state(x)
    x2 = x + h * k1
    k2 = model.dynamics(x2, thrust, disturbance)
    J2 = model.jacobian_state(x2)
    x3 = x + h * k2
    k3 = model.dynamics(x3, thrust, disturbance)
    J3 = model.jacobian_state(x3)
    x4 = x + dt * k3
    k4 = model.dynamics(x4, thrust, disturbance)
    J4 = model.jacobian_state(x4)
    # stage sensitivities dk_i/dx and dk_i/dthrust
    k1x, k1u = J1, np.broadcast_to(Fu, J1.shape[:-2] + (NX, n))
    k2x, k2u = J2 @ (eye + h * k1x), J2 @ (h * k1u) + Fu
    k3x, k3u = J3 @ (eye + h * k2x), J3 @ (h * k2u) + Fu
    k4x, k4u = J4 @ (eye + dt * k3x), J4 @ (dt * k3u) + Fu
    x_next = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    A = eye + (dt / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    Bd = (dt / 6.0) * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
    return x_next, A, Bd
