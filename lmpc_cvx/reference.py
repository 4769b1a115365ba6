"""The augmented reference of Section III (eq. 7-10), lifted from a planar trajectory.

:func:`augmented_reference` lifts a :class:`~lmpc_cvx.trajectory.Trajectory` to the full
reference state ``x_d = [x_d, y_d, psi_d, u_d, v_d, r_d]`` of eq. (7), the reference force
``tau_d`` of eq. (8) and the reference thrust ``u_d = B^+ tau_d`` of eq. (9); the derivatives
of ``u_d`` and ``r_d`` follow eq. (10). The speed is checked against Assumption 1 at every
time (:data:`~lmpc_cvx.trajectory.MIN_REFERENCE_SPEED`).

The trajectories themselves are in :mod:`lmpc_cvx.trajectory`; this module re-exports
:class:`~lmpc_cvx.trajectory.Trajectory`, :func:`~lmpc_cvx.trajectory.as_trajectory`,
:data:`~lmpc_cvx.trajectory.MIN_REFERENCE_SPEED` and the rest under their historical names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, as_times
from .paths import PathFunction as PathFunction
from .trajectory import _CHUNK as _CHUNK
from .trajectory import _MIN_SPEED2, MIN_REFERENCE_SPEED, Trajectory, _speed_error, as_trajectory
from .trajectory import _ORDERS as _ORDERS
from .vehicles.model import VehicleModel, as_vehicle_model

__all__ = [
    "MIN_REFERENCE_SPEED",
    "AugmentedReference",
    "PathFunction",
    "Trajectory",
    "as_trajectory",
    "augmented_reference",
    "inertia_force",
]


@dataclass(frozen=True)
class AugmentedReference:
    """The reference of eq. (7)-(9) at one time or a batch of times (leading axis).

    Attributes
    ----------
    t : FloatArray
        The time(s) [s].
    eta : FloatArray
        ``[x_d, y_d, psi_d]``, ``psi_d`` in ``(-pi, pi]``.
    eta_dot : FloatArray
        ``d/dt eta_d = R(psi_d) v_d``.
    eta_ddot : FloatArray
        ``d^2/dt^2 eta_d``.
    nu : FloatArray
        ``v_d = [u_d, 0, r_d]``.
    nu_dot : FloatArray
        ``d/dt v_d``.
    model : VehicleModel
        The vehicle of ``tau_d`` and ``u_d``.
    """

    t: FloatArray
    eta: FloatArray
    eta_dot: FloatArray
    eta_ddot: FloatArray
    nu: FloatArray
    nu_dot: FloatArray
    model: VehicleModel = field(repr=False, compare=False)

    @cached_property
    def tau(self) -> FloatArray:
        """The reference force of eq. (8): ``M v_d_dot + C(v_d) v_d + D(v_d) v_d`` (g = 0)."""
        return inertia_force(self.model, self.nu_dot) + self.model.coriolis_damping_force(self.nu)

    @cached_property
    def thrust(self) -> FloatArray:
        """The reference thrust ``u_d = B^+ tau_d`` of eq. (9)."""
        return self.tau @ self.model.B_pinv.T

    def at(self, k: int) -> AugmentedReference:
        """The ``k``-th sample of a batched reference.

        Parameters
        ----------
        k : int
            The index of the time.

        Returns
        -------
        AugmentedReference
        """
        return AugmentedReference(
            self.t[k], self.eta[k], self.eta_dot[k], self.eta_ddot[k], self.nu[k], self.nu_dot[k], model=self.model
        )

    @property
    def state(self) -> FloatArray:
        """The full reference state ``x_d = [eta_d, v_d]`` of eq. (7)."""
        return np.concatenate((self.eta, self.nu), axis=-1)


def augmented_reference(model: VehicleModel, trajectory: Trajectory, t: ArrayLike) -> AugmentedReference:
    """Eq. (7)-(9): heading, body velocities, their derivatives, ``tau_d`` and ``u_d``.

    ``psi_d = atan2(y_d', x_d')``, ``u_d = ||p'||``, ``v_d = 0``,
    ``r_d = (x_d' y_d'' - y_d' x_d'') / ||p'||^2`` (eq. 7); the derivatives of ``u_d`` and
    ``r_d`` follow eq. (10); ``tau_d = M v_d' + C(v_d) v_d + D(v_d) v_d`` (eq. 8, g = 0).

    Parameters
    ----------
    model : VehicleModel
        The vehicle whose ``M``, ``C``, ``D`` and ``B`` give ``tau_d`` and ``u_d``.
    trajectory : Trajectory
        The planar reference.
    t : ArrayLike
        A finite time [s] or a 1-D array of them: the times at which the controllers use
        the reference.

    Returns
    -------
    AugmentedReference

    Raises
    ------
    AssumptionViolationError
        If the speed ``||p'(t)||`` is below :data:`MIN_REFERENCE_SPEED` at one of the
        times; the message names the first such time and its speed.
    """
    model = as_vehicle_model("model", model)
    trajectory = as_trajectory("trajectory", trajectory)
    t_arr = as_times("t", t)
    D = trajectory.derivatives(t_arr)
    dx, dy = D[1, ..., 0], D[1, ..., 1]
    ddx, ddy = D[2, ..., 0], D[2, ..., 1]
    speed2 = dx * dx + dy * dy
    if t_arr.size and not np.min(speed2) >= _MIN_SPEED2:
        k = int(np.argmax(~(speed2.reshape(-1) >= _MIN_SPEED2)))  # the first slow time
        raise _speed_error(
            trajectory.name,
            float(t_arr.reshape(-1)[k]),
            float(np.sqrt(speed2.reshape(-1)[k])),
            f"MIN_REFERENCE_SPEED = {MIN_REFERENCE_SPEED:g} m/s",
        )
    inv2 = 1.0 / speed2
    speed = np.sqrt(speed2)
    cross = dx * ddy - dy * ddx
    dot = dx * ddx + dy * ddy
    r_d = cross * inv2
    shape = t_arr.shape + (3,)
    eta, eta_dot, eta_ddot = np.empty(shape), np.empty(shape), np.empty(shape)
    nu, nu_dot = np.zeros(shape), np.zeros(shape)
    eta[..., :2] = D[0]
    eta[..., 2] = np.arctan2(dy, dx)
    eta_dot[..., :2] = D[1]
    eta_dot[..., 2] = r_d
    eta_ddot[..., :2] = D[2]
    # eq. (10): the derivative of r_d
    eta_ddot[..., 2] = (dx * D[3, ..., 1] - dy * D[3, ..., 0]) * inv2 - 2.0 * dot * cross * inv2 * inv2
    nu[..., 0] = speed
    nu[..., 2] = r_d
    nu_dot[..., 0] = dot / speed
    nu_dot[..., 2] = eta_ddot[..., 2]
    return AugmentedReference(t_arr, eta, eta_dot, eta_ddot, nu, nu_dot, model=model)


def inertia_force(model: VehicleModel, acceleration: FloatArray) -> FloatArray:
    """``M a`` for a batch of accelerations ``a`` (``(..., 3)``), as ``a M^T``.

    For the Falcon's diagonal ``M`` of eq. (2) this is the product entry by entry, exactly
    (the off-diagonal zeros add nothing).

    Parameters
    ----------
    model : VehicleModel
        The model whose ``M`` is used.
    acceleration : ndarray, shape (..., 3)
        Body accelerations.

    Returns
    -------
    ndarray, shape (..., 3)
        The inertial force [N, N, N m].
    """
    return acceleration @ model.M.T
