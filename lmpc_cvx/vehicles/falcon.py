"""The paper's vehicle: the Saab SeaEye Falcon's parameters and its preset of the planar model.

:class:`FalconParameters` holds the Falcon's named coefficients (docs/protocol.md): mass,
added mass, linear and quadratic damping and the four thrusters of eq. (5).
:func:`from_falcon` writes them in the general form of
:class:`~lmpc_cvx.vehicles.VehicleParameters`, and :class:`FalconModel` is the general
:class:`~lmpc_cvx.vehicles.VehicleModel` built from them: the paper's eq. (1)-(6) with a
diagonal ``M = diag(Mu, Mv, Mr)`` (eq. 2), ``C(v)`` of eq. (4) and ``D(v)`` of eq. (3), with
no formula of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import ClassVar

import numpy as np

from .._validation import FloatArray, as_positive, as_real, float_array, show
from ..errors import InvalidArgumentError
from .model import VehicleModel
from .parameters import VehicleParameters, as_hydro_error

NU = 4  #: number of the Falcon's thrusters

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


def from_falcon(params: FalconParameters | None = None) -> VehicleParameters:
    """The Falcon of the paper (docs/protocol.md) as a general planar vehicle.

    ``M_rigid = diag(m, m, Iz)``, ``M_added = -diag(X_udot, Y_vdot, N_rdot)``,
    ``D_linear = diag(Xu, Yv, Nr)``, ``D_quadratic = (Du, Dv, Dr)``, the four thrusters of
    eq. (5) with the symmetric bounds ``+-u_max``.

    Parameters
    ----------
    params : FalconParameters, optional
        The Falcon's numbers; the paper's by default.

    Returns
    -------
    VehicleParameters
        The same vehicle in the general form.
    """
    p = FalconParameters() if params is None else params
    n = len(p.B[0])
    return VehicleParameters(
        name="falcon",
        M_rigid=np.diag([p.m, p.m, p.Iz]),
        M_added=-np.diag([p.X_udot, p.Y_vdot, p.N_rdot]),
        D_linear=np.diag([p.Xu, p.Yv, p.Nr]),
        D_quadratic=np.array([p.Du, p.Dv, p.Dr]),
        B=np.array(p.B),
        thrust_lower=np.full(n, -p.u_max),
        thrust_upper=np.full(n, p.u_max),
    )


class FalconModel(VehicleModel):
    """The Falcon's nonlinear model ``xdot = f(x, thrust)`` of eq. (6): the ``falcon`` preset.

    The general :class:`~lmpc_cvx.vehicles.VehicleModel` of :func:`from_falcon`'s parameters
    (so ``FalconModel()`` computes what ``VehicleModel(vehicle("falcon"))`` computes); it adds
    only the Falcon's named coefficients (:attr:`params`, :attr:`Mu`, ...).

    Parameters
    ----------
    params : FalconParameters or None
        Vehicle parameters; the Falcon's (docs/protocol.md) by default.
    hydro_error : float
        Relative error of the hydrodynamic coefficients: ``hydro_error=0.3`` is the
        paper's perturbed plant (coefficients 1.3 times the nominal ones, Section V-C).

    Attributes
    ----------
    vehicle : VehicleParameters
        The parameters in use in the general form (``from_falcon(params)``, scaled).
    M : ndarray, shape (3, 3)
        The inertia ``diag(Mu, Mv, Mr)`` of eq. (2), rigid body plus added mass.
    B : ndarray, shape (3, 4)
        The thruster configuration matrix of eq. (5); ``B_pinv`` its Moore-Penrose inverse.
    n_thrusters : int
        4; with ``thrust_lower = -u_max``, ``thrust_upper = u_max`` (per thruster),
        ``D_linear`` and ``D_quadratic`` as for any :class:`~lmpc_cvx.vehicles.VehicleModel`.
    """

    def __init__(self, params: FalconParameters | None = None, *, hydro_error: float = 0.0) -> None:
        if params is None:
            params = FalconParameters()
        if not isinstance(params, FalconParameters):
            raise InvalidArgumentError(f"params must be a FalconParameters, got {type(params).__name__}")
        hydro_error = as_hydro_error(hydro_error)
        super().__init__(from_falcon(params), hydro_error)
        self._falcon_nominal = params
        self._falcon = params.scaled(hydro_error) if hydro_error else params

    def __repr__(self) -> str:
        return f"FalconModel(hydro_error={self.hydro_error!r})"

    def with_hydro_error(self, hydro_error: float) -> FalconModel:
        """The same Falcon with another hydrodynamic error (of its nominal parameters).

        Parameters
        ----------
        hydro_error : float
            The relative error, finite and ``> -1``.

        Returns
        -------
        FalconModel
            A new model.
        """
        return FalconModel(self._falcon_nominal, hydro_error=hydro_error)

    # --- the Falcon's named coefficients (the general model's numbers) ----------------------------
    @property
    def params(self) -> FalconParameters:  # type: ignore[override]
        """FalconParameters: The named coefficients in use (the nominal ones scaled by ``1 + hydro_error``).

        The general form of the same numbers is :attr:`vehicle`.
        """
        return self._falcon

    @property
    def nominal_params(self) -> FalconParameters:  # type: ignore[override]
        """FalconParameters: The named coefficients without the hydrodynamic error."""
        return self._falcon_nominal

    @property
    def Mu(self) -> float:
        """float: Surge inertia ``m - X_udot`` of eq. (2)."""
        return float(self.M[0, 0])

    @property
    def Mv(self) -> float:
        """float: Sway inertia ``m - Y_vdot`` of eq. (2)."""
        return float(self.M[1, 1])

    @property
    def Mr(self) -> float:
        """float: Yaw inertia ``Iz - N_rdot`` of eq. (2)."""
        return float(self.M[2, 2])

    @property
    def linear_damping(self) -> FloatArray:
        """ndarray, shape (3,): ``(Xu, Yv, Nr)`` of eq. (3), the diagonal of ``D_linear``."""
        return np.diagonal(self.D_linear).copy()

    @property
    def quadratic_damping(self) -> FloatArray:
        """ndarray, shape (3,): ``(Du, Dv, Dr)`` of eq. (3), ``D_quadratic``."""
        return np.array(self.D_quadratic)

    @property
    def u_max(self) -> float:
        """float: The thrust bound [N] of every thruster (``thrust_upper = -thrust_lower``)."""
        return float(self.thrust_upper[0])
