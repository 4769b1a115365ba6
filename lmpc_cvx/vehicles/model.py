"""The planar vehicle model: dynamics, Euler/RK4 steps and their analytic Jacobians.

State ``x = [eta, nu] = [x, y, psi, surge, sway, r]`` (6), thrust ``u`` (``n`` entries)::

    eta_dot = R(psi) nu
    nu_dot  = M^-1 (B u + d - C(nu) nu - D(nu) nu)

with ``C(nu) = [[0, 0, -a_2], [0, 0, a_1], [a_2, -a_1, 0]]``, ``a = M nu`` (the planar
skew form for a symmetric ``M``, Fossen 2021, eq. 6.43 restricted to 3 DOF; for the
Falcon's diagonal ``M`` it is the paper's eq. (4)), and
``D(nu) = D_linear + diag(D_quadratic |nu|)`` (for the Falcon's diagonal ``D_linear`` the
paper's eq. (3)). With ``coriolis=False``, ``C = 0``. The paper's Falcon is the preset
:class:`~lmpc_cvx.vehicles.falcon.FalconModel` of this one model: eq. (6) has no other
implementation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_array, as_vector
from ..errors import InvalidArgumentError
from .frames import NX
from .integrators import integrate, integrate_with_jacobians
from .parameters import VehicleParameters, as_hydro_error


def as_vehicle_model(name: str, value: Any) -> VehicleModel:
    """Return ``value`` if it is a :class:`VehicleModel` (the Falcon's included), else raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        The candidate model.

    Returns
    -------
    VehicleModel
        ``value``.

    Raises
    ------
    InvalidArgumentError
        If ``value`` is not a :class:`VehicleModel`.
    """
    if not isinstance(value, VehicleModel):
        raise InvalidArgumentError(f"{name} must be a VehicleModel, got {type(value).__name__}")
    return value


class VehicleModel:
    """The nonlinear model ``xdot = f(x, u)`` of eq. (6) for a planar vehicle with ``n`` thrusters.

    Parameters
    ----------
    params : VehicleParameters
        The vehicle (see :func:`lmpc_cvx.vehicle` for the presets).
    hydro_error : float
        Relative error of the hydrodynamic coefficients: ``M_added``, ``D_linear`` and
        ``D_quadratic`` are scaled by ``1 + hydro_error`` (the paper's perturbed plant: 0.3).

    Attributes
    ----------
    vehicle : VehicleParameters
        The parameters in use (scaled by the hydrodynamic error); also :attr:`params`.
    nominal_vehicle : VehicleParameters
        The parameters without the error; also :attr:`nominal_params`.
    name : str
        The vehicle's name (``"falcon"`` for the paper's vehicle).
    hydro_error : float
        The relative error of the hydrodynamic coefficients.
    M : ndarray, shape (3, 3)
        ``M_rigid + M_added``.
    M_inv : ndarray, shape (3, 3)
        Its inverse.
    B : ndarray, shape (3, n)
        The thruster configuration matrix; ``B_pinv`` its Moore-Penrose inverse ``(n, 3)``.
    n_thrusters : int
        ``n``.
    thrust_lower, thrust_upper : ndarray, shape (n,)
        The thrust bounds [N].
    D_linear : ndarray, shape (3, 3)
        The linear damping.
    D_quadratic : ndarray, shape (3,)
        The quadratic damping coefficients.
    """

    def __init__(self, params: VehicleParameters, hydro_error: float = 0.0) -> None:
        if not isinstance(params, VehicleParameters):
            raise InvalidArgumentError(f"params must be a VehicleParameters, got {type(params).__name__}")
        hydro_error = as_hydro_error(hydro_error)
        self.nominal_vehicle = params
        self.hydro_error = hydro_error
        p = params.scaled(hydro_error) if hydro_error else params
        self.vehicle = p
        self.name = p.name
        self.M = p.M
        self.M_inv = np.linalg.inv(self.M)
        self.B = p.B
        self.B_pinv = np.linalg.pinv(self.B)
        self.n_thrusters = p.n_thrusters
        self.thrust_lower = p.thrust_lower
        self.thrust_upper = p.thrust_upper
        self.D_linear = p.D_linear
        self.D_quadratic = p.D_quadratic
        self._MinvB = self.M_inv @ self.B

    @property
    def params(self) -> VehicleParameters:
        """VehicleParameters: The parameters in use, :attr:`vehicle`."""
        return self.vehicle

    @property
    def nominal_params(self) -> VehicleParameters:
        """VehicleParameters: The parameters without the hydrodynamic error, :attr:`nominal_vehicle`."""
        return self.nominal_vehicle

    def __repr__(self) -> str:
        return f"VehicleModel({self.name!r}, n_thrusters={self.n_thrusters}, hydro_error={self.hydro_error!r})"

    def with_hydro_error(self, hydro_error: float) -> VehicleModel:
        """The same vehicle with another hydrodynamic error (of its nominal parameters).

        Parameters
        ----------
        hydro_error : float
            The relative error, finite and ``> -1``.

        Returns
        -------
        VehicleModel
            A new model of the same class.
        """
        return VehicleModel(self.nominal_vehicle, hydro_error)

    @property
    def nominal(self) -> VehicleModel:
        """VehicleModel: The same vehicle without hydrodynamic error."""
        return self if self.hydro_error == 0.0 else self.with_hydro_error(0.0)

    @property
    def tau_max(self) -> float:
        """float: Proposition 2's generalized-force limit for the per-thruster box.

        The largest ``t`` such that every ``tau`` with ``||tau||_inf <= t`` is allocated by
        ``h = B^+ tau`` inside ``thrust_lower <= h <= thrust_upper``:
        ``min_i min(thrust_upper_i, -thrust_lower_i) / ||row_i(B^+)||_1``. For symmetric
        bounds ``+-u_max`` it is eq. (26)'s ``u_max / ||B^+||_inf``.
        """
        reach = np.minimum(self.thrust_upper, -self.thrust_lower)
        return float(np.min(reach / np.abs(self.B_pinv).sum(axis=1)))

    # --- the matrices of the model ------------------------------------------------------
    def coriolis(self, v: ArrayLike) -> FloatArray:
        """``C(nu)``, skew-symmetric (property P-2; eq. (4) for the Falcon); zero with ``coriolis=False``.

        Parameters
        ----------
        v : array_like, shape (3,) or (K, 3)
            Body velocities ``nu = [surge, sway, r]``.

        Returns
        -------
        ndarray, shape (3, 3) or (K, 3, 3)
            ``[[0, 0, -a_2], [0, 0, a_1], [a_2, -a_1, 0]]`` with ``a = M nu``.
        """
        v = as_array("v", v, 3)
        out = np.zeros(v.shape[:-1] + (3, 3))
        if not self.vehicle.coriolis:
            return out
        a = v @ self.M.T
        out[..., 0, 2] = -a[..., 1]
        out[..., 1, 2] = a[..., 0]
        out[..., 2, 0] = a[..., 1]
        out[..., 2, 1] = -a[..., 0]
        return out

    def damping(self, v: ArrayLike) -> FloatArray:
        """``D(nu) = D_linear + diag(D_quadratic |nu|)`` (eq. (3) for the Falcon; P-4).

        Parameters
        ----------
        v : array_like, shape (3,) or (K, 3)
            Body velocities.

        Returns
        -------
        ndarray, shape (3, 3) or (K, 3, 3)
            The damping matrix.
        """
        v = as_array("v", v, 3)
        out = np.broadcast_to(self.D_linear, v.shape[:-1] + (3, 3)).copy()
        out[..., range(3), range(3)] += self.D_quadratic * np.abs(v)
        return out

    def coriolis_damping_force(self, v: ArrayLike, w: ArrayLike | None = None) -> FloatArray:
        """``C(nu) w + D(nu) w`` without forming the matrices.

        Parameters
        ----------
        v : array_like, shape (3,) or (K, 3)
            Body velocities ``nu``.
        w : array_like, shape (3,) or (K, 3), optional
            The vector the matrices multiply; ``nu`` by default.

        Returns
        -------
        ndarray, shape (3,) or (K, 3)
            The generalized force [N, N, N m].
        """
        v = as_array("v", v, 3)
        w = v if w is None else as_array("w", w, 3)
        out = w @ self.D_linear.T + self.D_quadratic * np.abs(v) * w
        if self.vehicle.coriolis:
            a = v @ self.M.T
            out = out + np.stack(
                (-a[..., 1] * w[..., 2], a[..., 0] * w[..., 2], a[..., 1] * w[..., 0] - a[..., 0] * w[..., 1]), axis=-1
            )
        return out

    # --- continuous dynamics -------------------------------------------------------------
    def dynamics(self, x: ArrayLike, thrust: ArrayLike, disturbance: ArrayLike | None = None) -> FloatArray:
        """``f(x, u)`` of eq. (6): ``eta_dot = R(psi) nu``, ``nu_dot = M^-1 (B u + d - C(nu) nu - D(nu) nu)``.

        Parameters
        ----------
        x : array_like, shape (6,) or (K, 6)
            States.
        thrust : array_like, shape (n,) or (K, n)
            Thrusts [N].
        disturbance : array_like, shape (3,) or (K, 3), optional
            Body-frame generalized force ``d`` added to ``B u``.

        Returns
        -------
        ndarray, shape (6,) or (K, 6)
            ``xdot``.
        """
        x = as_array("x", x, NX)
        thrust = as_array("thrust", thrust, self.n_thrusters)
        tau = thrust @ self.B.T
        if disturbance is not None:
            tau = tau + as_array("disturbance", disturbance, 3)
        try:
            batch = np.broadcast_shapes(x.shape[:-1], tau.shape[:-1])
        except ValueError as exc:
            raise InvalidArgumentError(
                f"x, thrust and disturbance have incompatible batch shapes: x {x.shape}, thrust {thrust.shape}"
            ) from exc
        psi, nu = x[..., 2], x[..., 3:]
        c, s = np.cos(psi), np.sin(psi)
        xdot = np.empty(batch + (NX,))
        xdot[..., 0] = c * nu[..., 0] - s * nu[..., 1]
        xdot[..., 1] = s * nu[..., 0] + c * nu[..., 1]
        xdot[..., 2] = nu[..., 2]
        xdot[..., 3:] = (tau - self.coriolis_damping_force(nu)) @ self.M_inv.T
        return xdot

    def jacobian_state(self, x: ArrayLike) -> FloatArray:
        """``df/dx``, analytic; it does not depend on the thrust.

        Parameters
        ----------
        x : array_like, shape (6,) or (K, 6)
            States.

        Returns
        -------
        ndarray, shape (6, 6) or (K, 6, 6)
            The Jacobian.
        """
        x = as_array("x", x, NX)
        psi, nu = x[..., 2], x[..., 3:]
        su, sv, r = nu[..., 0], nu[..., 1], nu[..., 2]
        c, s = np.cos(psi), np.sin(psi)
        J = np.zeros(x.shape[:-1] + (NX, NX))
        J[..., 0, 2] = -s * su - c * sv
        J[..., 1, 2] = c * su - s * sv
        J[..., 0, 3], J[..., 0, 4] = c, -s
        J[..., 1, 3], J[..., 1, 4] = s, c
        J[..., 2, 5] = 1.0
        # d(C(nu) nu + D(nu) nu)/dnu
        dF = np.broadcast_to(self.D_linear, x.shape[:-1] + (3, 3)).copy()
        dF[..., range(3), range(3)] += 2.0 * self.D_quadratic * np.abs(nu)
        if self.vehicle.coriolis:
            M = self.M
            a = nu @ M.T
            # rows of C(nu) nu = [-a_2 r, a_1 r, a_2 u - a_1 v]
            dF[..., 0, :] += -r[..., None] * M[1]
            dF[..., 0, 2] += -a[..., 1]
            dF[..., 1, :] += r[..., None] * M[0]
            dF[..., 1, 2] += a[..., 0]
            dF[..., 2, :] += su[..., None] * M[1] - sv[..., None] * M[0]
            dF[..., 2, 0] += a[..., 1]
            dF[..., 2, 1] += -a[..., 0]
        J[..., 3:, 3:] = -np.einsum("ij,...jk->...ik", self.M_inv, dF)
        return J

    @property
    def jacobian_thrust(self) -> FloatArray:
        """ndarray, shape (6, n): ``df/du = [0; M^-1 B]``, constant."""
        J = np.zeros((NX, self.n_thrusters))
        J[3:, :] = self._MinvB
        return J

    # --- discrete steps, the input held over dt -----------------------------------------------
    def step(
        self,
        x: ArrayLike,
        thrust: ArrayLike,
        dt: float,
        disturbance: ArrayLike | None = None,
        integrator: str = "euler",
    ) -> FloatArray:
        """One discrete step ``x+ = F(x, u)`` by explicit Euler or classical RK4.

        Parameters
        ----------
        x : array_like, shape (6,) or (K, 6)
            States.
        thrust : array_like, shape (n,) or (K, n)
            Thrusts [N], held over the step.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : array_like, shape (3,), optional
            Body-frame generalized force, held over the step.
        integrator : str
            ``"euler"`` or ``"rk4"``.

        Returns
        -------
        ndarray, shape (6,) or (K, 6)
            The next state(s).
        """
        return integrate(self, x, thrust, dt, disturbance, integrator)

    def step_jacobians(
        self,
        x: ArrayLike,
        thrust: ArrayLike,
        dt: float,
        disturbance: ArrayLike | None = None,
        integrator: str = "euler",
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The next state and the analytic Jacobians ``(x+, dx+/dx, dx+/du)``.

        For RK4 the chain rule runs through the four stages; batched over leading axes.

        Parameters
        ----------
        x : array_like, shape (6,) or (K, 6)
            States.
        thrust : array_like, shape (n,) or (K, n)
            Thrusts [N], held over the step.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : array_like, shape (3,), optional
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
            ``dx+/du``.
        """
        return integrate_with_jacobians(self, x, thrust, dt, disturbance, integrator)

    def discrete_jacobians(
        self,
        x: ArrayLike,
        thrust: ArrayLike,
        dt: float,
        disturbance: ArrayLike | None = None,
        integrator: str = "euler",
    ) -> tuple[FloatArray, FloatArray]:
        """``(dx+/dx, dx+/du)`` only (the linearization's need).

        Parameters
        ----------
        x : array_like, shape (6,) or (K, 6)
            States.
        thrust : array_like, shape (n,) or (K, n)
            Thrusts [N], held over the step.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : array_like, shape (3,), optional
            Body-frame generalized force, held over the step.
        integrator : str
            ``"euler"`` or ``"rk4"``.

        Returns
        -------
        A : ndarray, shape (..., 6, 6)
            ``dx+/dx``.
        B : ndarray, shape (..., 6, n)
            ``dx+/du``.
        """
        _, A, Bd = integrate_with_jacobians(self, x, thrust, dt, disturbance, integrator)
        return A, Bd

    def check_state(self, x: ArrayLike, name: str = "x") -> FloatArray:
        """Validate a single state vector (shape ``(6,)``, finite).

        Parameters
        ----------
        x : array_like
            The state.
        name : str
            The argument's name, for the message.

        Returns
        -------
        ndarray, shape (6,)
            The state as floats.
        """
        return as_vector(name, x, NX)

    def check_thrust(self, thrust: ArrayLike, name: str = "thrust") -> FloatArray:
        """Validate a single thrust vector (shape ``(n,)``, finite).

        Parameters
        ----------
        thrust : array_like
            The thrust [N].
        name : str
            The argument's name, for the message.

        Returns
        -------
        ndarray, shape (n,)
            The thrust as floats.
        """
        return as_vector(name, thrust, self.n_thrusters)
