"""The 3-DOF Falcon AUV model in the horizontal plane (paper eq. 1-6).

State ``x = [x, y, psi, surge, sway, r]`` (position and heading in the inertial
frame, velocities ``v = [surge, sway, r]`` in the body frame); input
``thrust = [u1, u2, u3, u4]`` in newtons. The thrust is called ``thrust``
everywhere so that it cannot be confused with the surge speed ``u`` of the paper.

Every function of the state accepts a single state of shape ``(6,)`` or a batch
of shape ``(K, 6)`` (with thrusts ``(4,)`` or ``(K, 4)``) and is vectorized.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike

from . import _kernels
from ._validation import FloatArray, as_array, as_positive, as_real, as_vector, float_array, show
from .errors import InvalidArgumentError, UnknownNameError

Integrator = Literal["euler", "rk4"]
INTEGRATORS: tuple[str, ...] = ("euler", "rk4")

NX = 6  #: state dimension
NU = 4  #: number of thrusters

_FALCON_B = (
    (0.7974, 0.8643, 0.8127, 0.8270),
    (0.6032, 0.5029, -0.5824, -0.5610),
    (0.2945, -0.3302, -0.2847, 0.3505),
)


@dataclass(frozen=True)
class FalconParameters:
    """Rigid-body, hydrodynamic and actuator parameters (docs/protocol.md, Saab SeaEye Falcon).

    Added-mass derivatives are stored with their sign (``X_udot < 0``), damping
    coefficients as positive numbers, so that ``M = diag(m - X_udot, m - Y_vdot,
    Iz - N_rdot)`` and ``D(v) = diag(Xu + Du|u|, Yv + Dv|v|, Nr + Dr|r|)``. Every
    value must be a finite real number (stored as a float); a wrong type, shape or value
    raises :class:`~lmpc_cvx.errors.InvalidArgumentError` naming the field.

    Attributes
    ----------
    m : float
        Mass [kg], ``> 0``.
    Iz : float
        Yaw moment of inertia [kg m^2], ``> 0``.
    X_udot : float
        Surge added mass [kg], with its sign.
    Y_vdot : float
        Sway added mass [kg], with its sign.
    N_rdot : float
        Yaw added inertia [kg m^2], with its sign.
    Xu : float
        Linear surge damping, ``> 0``.
    Yv : float
        Linear sway damping, ``> 0``.
    Nr : float
        Linear yaw damping, ``> 0``.
    Du : float
        Quadratic surge damping, ``>= 0``.
    Dv : float
        Quadratic sway damping, ``>= 0``.
    Dr : float
        Quadratic yaw damping, ``>= 0``.
    B : tuple of tuple of float
        The 3x4 thruster matrix, of full row rank (stored as nested tuples).
    u_max : float
        Thrust bound of each thruster [N], ``> 0``.
    """

    m: float = 116.0
    Iz: float = 13.1
    X_udot: float = -167.6
    Y_vdot: float = -477.2
    N_rdot: float = -15.9
    Xu: float = 26.9
    Yv: float = 35.8
    Nr: float = 3.5
    Du: float = 241.3
    Dv: float = 503.8
    Dr: float = 76.9
    B: tuple[tuple[float, ...], ...] = field(default=_FALCON_B)
    u_max: float = 500.0

    #: the coefficients scaled by ``hydro_error`` (all but m, Iz and B)
    HYDRO: ClassVar[tuple[str, ...]] = ("X_udot", "Y_vdot", "N_rdot", "Xu", "Yv", "Nr", "Du", "Dv", "Dr")

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "B":
                # every scalar field as a finite float (a frozen dataclass: set through object)
                object.__setattr__(self, f.name, as_real(f"FalconParameters.{f.name}", getattr(self, f.name)))
        as_positive("FalconParameters.m", self.m)
        as_positive("FalconParameters.Iz", self.Iz)
        as_positive("FalconParameters.u_max", self.u_max)
        for name in ("Xu", "Yv", "Nr", "Du", "Dv", "Dr"):
            as_positive(f"FalconParameters.{name}", getattr(self, name), allow_zero=name.startswith("D"))
        inertia = (self.m - self.X_udot, self.m - self.Y_vdot, self.Iz - self.N_rdot)
        if min(inertia) <= 0:
            raise InvalidArgumentError(f"FalconParameters give a non-positive inertia M = diag{inertia}")
        try:
            b = float_array(self.B)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(
                f"FalconParameters.B must be a finite 3x{NU} matrix of numbers, got {show(self.B)}"
            ) from exc
        if b.shape != (3, NU) or not np.all(np.isfinite(b)):
            raise InvalidArgumentError(f"FalconParameters.B must be a finite 3x{NU} matrix, got shape {b.shape}")
        if np.linalg.matrix_rank(b) < 3:
            raise InvalidArgumentError("FalconParameters.B must have full row rank 3 (property P-5)")
        object.__setattr__(self, "B", tuple(tuple(float(v) for v in row) for row in b))

    def scaled(self, hydro_error: float) -> FalconParameters:
        """Return a copy with every hydrodynamic coefficient multiplied by ``1 + hydro_error``.

        Parameters
        ----------
        hydro_error : float
            The relative error, finite and ``> -1``.

        Returns
        -------
        FalconParameters
        """
        k = 1.0 + as_hydro_error(hydro_error)
        return replace(self, **{name: getattr(self, name) * k for name in self.HYDRO})


def as_hydro_error(value: object, name: str = "hydro_error") -> float:
    """Return a relative hydrodynamic error as a float, finite and ``> -1``, or raise.

    Parameters
    ----------
    value : object
        The relative error (``0.3`` for coefficients 1.3 times the nominal ones).
    name : str
        The argument's name, for the message.

    Returns
    -------
    float
    """
    v = as_real(name, value)
    if v <= -1.0:
        raise InvalidArgumentError(f"{name} must be finite and > -1, got {value!r}")
    return v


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


def rotation(psi: ArrayLike) -> FloatArray:
    """The rotation matrix ``R(psi)`` of eq. (2).

    Parameters
    ----------
    psi : ArrayLike
        A heading [rad] or an array of them.

    Returns
    -------
    numpy.ndarray
        Shape ``shape(psi) + (3, 3)``.
    """
    psi = as_array("psi", psi)
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros(psi.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap an angle (or array of angles) to ``(-pi, pi]``.

    Parameters
    ----------
    angle : ArrayLike
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        The wrapped angles, shaped like ``angle``.
    """
    a = as_array("angle", angle)
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return w


class FalconModel:
    """The Falcon's nonlinear model ``xdot = f(x, thrust)`` of eq. (6).

    Parameters
    ----------
    params : FalconParameters or None
        Vehicle parameters; the Falcon's (docs/protocol.md) by default.
    hydro_error : float
        Relative error of the hydrodynamic coefficients: ``hydro_error=0.3`` is the
        paper's perturbed plant (coefficients 1.3 times the nominal ones, Section V-C).

    Attributes
    ----------
    params : FalconParameters
        The parameters in use (the nominal ones scaled by ``1 + hydro_error``).
    M : ndarray, shape (3, 3)
        The inertia ``diag(Mu, Mv, Mr)`` of eq. (2), rigid body plus added mass.
    B : ndarray, shape (3, 4)
        The thruster configuration matrix of eq. (5); ``B_pinv`` its Moore-Penrose inverse.
    u_max : float
        The thrust bound [N].
    n_thrusters : int
        4; with ``thrust_lower = -u_max``, ``thrust_upper = u_max`` (per thruster),
        ``D_linear`` and ``D_quadratic``, the names of :class:`~lmpc_cvx.VehicleModel`.
    kernel_constants : ModelConstants
        The same numbers as plain floats, read by the scalar kernels of the per-step hot path.
    """

    def __init__(self, params: FalconParameters | None = None, *, hydro_error: float = 0.0) -> None:
        if params is None:
            params = FalconParameters()
        if not isinstance(params, FalconParameters):
            raise InvalidArgumentError(f"params must be a FalconParameters, got {type(params).__name__}")
        hydro_error = as_hydro_error(hydro_error)
        self.nominal_params = params
        self.hydro_error = hydro_error
        p = params.scaled(hydro_error) if hydro_error else params
        self.params = p
        self.Mu = p.m - p.X_udot
        self.Mv = p.m - p.Y_vdot
        self.Mr = p.Iz - p.N_rdot
        self.M = np.diag([self.Mu, self.Mv, self.Mr])
        self.M_inv = np.diag([1.0 / self.Mu, 1.0 / self.Mv, 1.0 / self.Mr])
        self.linear_damping = np.array([p.Xu, p.Yv, p.Nr])
        self.quadratic_damping = np.array([p.Du, p.Dv, p.Dr])
        self.B = np.array(p.B, dtype=float)
        self.B_pinv = np.linalg.pinv(self.B)
        self.u_max = float(p.u_max)
        # the names of the general model (lmpc_cvx.VehicleModel), for code written for any vehicle
        self.n_thrusters = NU
        self.thrust_lower = np.full(NU, -self.u_max)
        self.thrust_upper = np.full(NU, self.u_max)
        self.D_linear = np.diag(self.linear_damping)
        self.D_quadratic = self.quadratic_damping.copy()
        self._MinvB = self.M_inv @ self.B
        self.kernel_constants = _kernels.model_constants(self)

    def __repr__(self) -> str:
        return f"FalconModel(hydro_error={self.hydro_error!r})"

    @cached_property
    def kernel_arrays(self) -> tuple[Any, ...]:
        """tuple: The model's numbers for the compiled kernels (as :func:`lmpc_cvx.compiled.vehicle_arrays`).

        The Falcon is the general model with a diagonal ``M`` and ``D`` and the Coriolis terms
        of eq. (3), so the kernels of any vehicle serve it too.
        """
        from .compiled import vehicle_arrays

        return vehicle_arrays(self, coriolis=True)

    @property
    def nominal(self) -> FalconModel:
        """The same vehicle without hydrodynamic error."""
        return self if self.hydro_error == 0.0 else FalconModel(self.nominal_params)

    # --- matrices of eq. (3)-(5) -------------------------------------------------------
    def coriolis(self, v: ArrayLike) -> FloatArray:
        """``C(v)`` of eq. (4), skew-symmetric (P-2).

        Parameters
        ----------
        v : ArrayLike
            Body velocities ``[surge, sway, r]``, shape ``(3,)`` or ``(K, 3)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(3, 3)`` or ``(K, 3, 3)``.
        """
        v = as_array("v", v, 3)
        out = np.zeros(v.shape[:-1] + (3, 3))
        out[..., 0, 2] = -self.Mv * v[..., 1]
        out[..., 1, 2] = self.Mu * v[..., 0]
        out[..., 2, 0] = self.Mv * v[..., 1]
        out[..., 2, 1] = -self.Mu * v[..., 0]
        return out

    def damping(self, v: ArrayLike) -> FloatArray:
        """``D(v) = diag(Xu + Du|u|, Yv + Dv|v|, Nr + Dr|r|)``, positive definite (P-4).

        Parameters
        ----------
        v : ArrayLike
            Body velocities, shape ``(3,)`` or ``(K, 3)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(3, 3)`` or ``(K, 3, 3)``.
        """
        v = as_array("v", v, 3)
        d = self.linear_damping + self.quadratic_damping * np.abs(v)
        out = np.zeros(v.shape[:-1] + (3, 3))
        out[..., 0, 0], out[..., 1, 1], out[..., 2, 2] = d[..., 0], d[..., 1], d[..., 2]
        return out

    def coriolis_damping_force(self, v: ArrayLike, w: ArrayLike | None = None) -> FloatArray:
        """``C(v) w + D(v) w`` without forming matrices.

        Parameters
        ----------
        v : ArrayLike
            Body velocities, shape ``(3,)`` or ``(K, 3)``.
        w : ArrayLike or None
            The vector the matrices multiply; ``v`` by default.

        Returns
        -------
        numpy.ndarray
            Shape ``(3,)`` or ``(K, 3)``.
        """
        v = as_array("v", v, 3)
        w = v if w is None else as_array("w", w, 3)
        su, sv = v[..., 0], v[..., 1]
        cw = np.stack(
            (-self.Mv * sv * w[..., 2], self.Mu * su * w[..., 2], self.Mv * sv * w[..., 0] - self.Mu * su * w[..., 1]),
            axis=-1,
        )
        return cw + (self.linear_damping + self.quadratic_damping * np.abs(v)) * w

    @property
    def tau_max(self) -> float:
        """Proposition 2's generalized-force limit ``u_max / ||B^+||_inf`` of eq. (26)."""
        return self.u_max / float(np.abs(self.B_pinv).sum(axis=1).max())

    # --- continuous dynamics (6) --------------------------------------------------------
    def dynamics(self, x: ArrayLike, thrust: ArrayLike, disturbance: ArrayLike | None = None) -> FloatArray:
        """``f(x, thrust)`` of eq. (6); ``disturbance`` is a body-frame force added to ``B thrust``.

        Parameters
        ----------
        x : ArrayLike
            States, shape ``(6,)`` or ``(K, 6)``.
        thrust : ArrayLike
            Thrusts [N], shape ``(4,)`` or ``(K, 4)``.
        disturbance : ArrayLike or None
            Body-frame generalized force, shape ``(3,)`` or ``(K, 3)``.

        Returns
        -------
        numpy.ndarray
            ``xdot``, shaped like the broadcast of ``x`` and the thrust's batch.

        Notes
        -----
        Shapes are checked; non-finite entries propagate to the result.
        """
        x = as_array("x", x, NX)
        thrust = as_array("thrust", thrust, NU)
        d = None if disturbance is None else as_array("disturbance", disturbance, 3)
        try:
            batch = np.broadcast_shapes(x.shape[:-1], thrust.shape[:-1], () if d is None else d.shape[:-1])
        except ValueError as exc:
            raise InvalidArgumentError(
                f"x, thrust and disturbance have incompatible batch shapes: x {x.shape}, thrust {thrust.shape}"
                + ("" if d is None else f", disturbance {d.shape}")
            ) from exc
        tau = thrust @ self.B.T
        if d is not None:
            tau = tau + d
        psi, su, sv, r = x[..., 2], x[..., 3], x[..., 4], x[..., 5]
        c, s = np.cos(psi), np.sin(psi)
        p = self.params
        xdot = np.empty(batch + (NX,))
        xdot[..., 0] = c * su - s * sv
        xdot[..., 1] = s * su + c * sv
        xdot[..., 2] = r
        xdot[..., 3] = (tau[..., 0] + self.Mv * sv * r - (p.Xu + p.Du * np.abs(su)) * su) / self.Mu
        xdot[..., 4] = (tau[..., 1] - self.Mu * su * r - (p.Yv + p.Dv * np.abs(sv)) * sv) / self.Mv
        xdot[..., 5] = (tau[..., 2] - (self.Mv - self.Mu) * su * sv - (p.Nr + p.Dr * np.abs(r)) * r) / self.Mr
        return xdot

    def jacobian_state(self, x: ArrayLike) -> FloatArray:
        """``df/dx``; it does not depend on the thrust.

        Parameters
        ----------
        x : ArrayLike
            States, shape ``(6,)`` or ``(K, 6)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(6, 6)`` or ``(K, 6, 6)``.
        """
        x = as_array("x", x, NX)
        psi, su, sv, r = x[..., 2], x[..., 3], x[..., 4], x[..., 5]
        c, s = np.cos(psi), np.sin(psi)
        p = self.params
        J = np.zeros(x.shape[:-1] + (NX, NX))
        J[..., 0, 2] = -s * su - c * sv
        J[..., 0, 3] = c
        J[..., 0, 4] = -s
        J[..., 1, 2] = c * su - s * sv
        J[..., 1, 3] = s
        J[..., 1, 4] = c
        J[..., 2, 5] = 1.0
        J[..., 3, 3] = -(p.Xu + 2.0 * p.Du * np.abs(su)) / self.Mu
        J[..., 3, 4] = self.Mv * r / self.Mu
        J[..., 3, 5] = self.Mv * sv / self.Mu
        J[..., 4, 3] = -self.Mu * r / self.Mv
        J[..., 4, 4] = -(p.Yv + 2.0 * p.Dv * np.abs(sv)) / self.Mv
        J[..., 4, 5] = -self.Mu * su / self.Mv
        J[..., 5, 3] = -(self.Mv - self.Mu) * sv / self.Mr
        J[..., 5, 4] = -(self.Mv - self.Mu) * su / self.Mr
        J[..., 5, 5] = -(p.Nr + 2.0 * p.Dr * np.abs(r)) / self.Mr
        return J

    @property
    def jacobian_thrust(self) -> FloatArray:
        """``df/dthrust = [0; M^-1 B]``, shape ``(6, 4)``, constant."""
        J = np.zeros((NX, NU))
        J[3:, :] = self._MinvB
        return J

    # --- discrete steps with the input held over dt ------------------------------------
    def step(
        self,
        x: ArrayLike,
        thrust: ArrayLike,
        dt: float,
        disturbance: ArrayLike | None = None,
        integrator: str = "euler",
    ) -> FloatArray:
        """One discrete step ``x+ = F(x, thrust)`` by explicit Euler or classical RK4.

        Parameters
        ----------
        x : ArrayLike
            States, shape ``(6,)`` or ``(K, 6)``.
        thrust : ArrayLike
            Thrusts [N], held over the step, shape ``(4,)`` or ``(K, 4)``.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : ArrayLike or None
            Body-frame generalized force, held over the step.
        integrator : str
            ``"euler"`` or ``"rk4"``.

        Returns
        -------
        numpy.ndarray
            The next state(s).

        Raises
        ------
        InvalidArgumentError
            For a ``dt`` that is not a finite positive number, or arrays of the wrong shape.
        UnknownNameError
            For an unknown ``integrator``.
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
        """The next state and the analytic Jacobians ``(x+, dx+/dx, dx+/dthrust)``.

        For RK4 the chain rule runs through the four stages; batched over leading axes.

        Parameters
        ----------
        x : ArrayLike
            States, shape ``(6,)`` or ``(K, 6)``.
        thrust : ArrayLike
            Thrusts [N], held over the step, shape ``(4,)`` or ``(K, 4)``.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : ArrayLike or None
            Body-frame generalized force, held over the step.
        integrator : str
            ``"euler"`` or ``"rk4"``.

        Returns
        -------
        tuple of numpy.ndarray
            ``x+`` ``(..., 6)``, ``dx+/dx`` ``(..., 6, 6)`` and ``dx+/dthrust`` ``(..., 6, 4)``.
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
        """``(dx+/dx, dx+/dthrust)`` only; for Euler without evaluating the step itself.

        For Euler, ``dx+/dthrust = dt [0; M^-1 B]`` is constant and returned as a
        read-only broadcast view.

        Parameters
        ----------
        x : ArrayLike
            States, shape ``(6,)`` or ``(K, 6)``.
        thrust : ArrayLike
            Thrusts [N], held over the step, shape ``(4,)`` or ``(K, 4)``.
        dt : float
            Step length [s], finite and ``> 0``.
        disturbance : ArrayLike or None
            Body-frame generalized force, held over the step.
        integrator : str
            ``"euler"`` or ``"rk4"``.

        Returns
        -------
        tuple of numpy.ndarray
            ``dx+/dx`` ``(..., 6, 6)`` and ``dx+/dthrust`` ``(..., 6, 4)``.
        """
        check_integrator(integrator)
        dt = as_positive("dt", dt)
        if integrator == "euler":
            x = as_array("x", x, NX)
            as_array("thrust", thrust, NU)
            if x.ndim == 2:  # a horizon of states: the scalar kernel beats numpy for small K
                flat = _kernels.euler_jacobians(self.kernel_constants, x.tolist(), dt)
                A = np.array(flat).reshape(x.shape[0], NX, NX)
            else:
                A = self.jacobian_state(x)
                A *= dt
                A[..., range(NX), range(NX)] += 1.0
            return A, np.broadcast_to(dt * self.jacobian_thrust, A.shape[:-2] + (NX, NU))
        _, A, Bd = self.step_jacobians(x, thrust, dt, disturbance, integrator)
        return A, Bd

    def check_state(self, x: ArrayLike, name: str = "x") -> FloatArray:
        """Validate a single state vector (shape ``(6,)``, finite).

        Parameters
        ----------
        x : ArrayLike
            The state.
        name : str
            The argument's name, for the message.

        Returns
        -------
        numpy.ndarray
        """
        return as_vector(name, x, NX)

    def check_thrust(self, thrust: ArrayLike, name: str = "thrust") -> FloatArray:
        """Validate a single thrust vector (shape ``(4,)``, finite).

        Parameters
        ----------
        thrust : ArrayLike
            The thrust [N].
        name : str
            The argument's name, for the message.

        Returns
        -------
        numpy.ndarray
        """
        return as_vector(name, thrust, NU)


def integrate(
    model: Any, x: ArrayLike, thrust: ArrayLike, dt: float, disturbance: ArrayLike | None, integrator: str
) -> FloatArray:
    """One step ``x+ = F(x, thrust)`` of ``model.dynamics`` by explicit Euler or classical RK4.

    Shared by :class:`FalconModel` and :class:`~lmpc_cvx.vehicles.VehicleModel`.

    Parameters
    ----------
    model : FalconModel or VehicleModel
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
    model : FalconModel or VehicleModel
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
