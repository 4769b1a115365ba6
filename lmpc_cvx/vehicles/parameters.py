"""The parameters of a planar (3-DOF) marine vehicle: inertia, damping, thrusters and their bounds.

The model is Fossen's planar model (Fossen 2021, ch. 6), of which the paper's eq. (1)-(6)
are the special case of a diagonal inertia and damping and four symmetric thrusters::

    eta_dot = R(psi) nu,    M nu_dot + C(nu) nu + D(nu) nu = B u + d

with ``eta = [x, y, psi]``, ``nu = [surge, sway, r]``, ``M = M_rigid + M_added``,
``D(nu) = D_linear + diag(D_quadratic |nu|)``, ``B`` the ``3 x n`` thruster configuration
matrix and ``u`` the ``n`` thrusts, each in ``[thrust_lower_i, thrust_upper_i]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._validation import FloatArray, as_real, float_array, show
from ..errors import InvalidArgumentError

#: relative tolerance of the symmetry checks of the inertia matrices
SYMMETRY_RTOL = 1e-9
#: relative tolerance of the semidefiniteness checks (times the matrix's largest entry)
DEFINITE_RTOL = 1e-12
#: the magnitudes accepted [kg, kg m^2] of the diagonal of ``M = M_rigid + M_added``: from a
#: gram-scale micro-robot to a 300,000 t tanker's yaw inertia (~1e12 kg m^2)
INERTIA_RANGE = (1e-6, 1e13)
#: the magnitudes accepted of the thrust bounds [N]: from micro-newtons to 1,000 t of thrust
THRUST_RANGE = (1e-6, 1e10)
#: the largest entry accepted of ``D_linear`` and ``D_quadratic`` [SI]
DAMPING_MAX = 1e13
#: the largest condition number (ratio of the extreme singular values) accepted of ``B``; the
#: presets' are 2.6 (Falcon), 3.7 (BlueROV2) and 38 (supply vessel)
B_CONDITION_MAX = 1e6


def as_hydro_error(value: object, name: str = "hydro_error") -> float:
    """Return a relative hydrodynamic error as a float, finite and ``> -1``, or raise.

    Parameters
    ----------
    value : object
        The relative error (``0.3`` for coefficients 1.3 times the nominal ones, the paper's
        perturbed plant of Section V-C).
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


def _matrix(owner: str, name: str, value: Any, shape: tuple[int, ...]) -> FloatArray:
    """``value`` as a finite float array of ``shape``, or an error naming the field."""
    label = f"{owner}.{name}"
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{label} must be real numbers of shape {shape}, got {show(value)}") from exc
    if arr.shape != shape:
        raise InvalidArgumentError(f"{label} must have shape {shape}, got shape {arr.shape}: {show(value)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{label} must be finite, got {show(arr)}")
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out


def _symmetric(label: str, arr: FloatArray) -> None:
    scale = max(1.0, float(np.max(np.abs(arr))))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=SYMMETRY_RTOL * scale):
        raise InvalidArgumentError(f"{label} must be symmetric, got {show(arr)}")


def _semidefinite(label: str, arr: FloatArray) -> None:
    """A symmetric ``arr`` with no eigenvalue below ``-DEFINITE_RTOL`` times its largest entry."""
    eig = float(np.linalg.eigvalsh(0.5 * (arr + arr.T)).min())
    if eig < -DEFINITE_RTOL * max(float(np.max(np.abs(arr))), 1e-300):
        raise InvalidArgumentError(f"{label} must be positive semidefinite, got smallest eigenvalue {eig:.6g}")


def _within(label: str, values: FloatArray, low: float, high: float, what: str) -> None:
    magnitude = np.abs(values)
    if np.any(magnitude < low) or np.any(magnitude > high):
        raise InvalidArgumentError(
            f"{label} must be within [{low:g}, {high:g}] in magnitude ({what}), got {show(values)}"
        )


def _check_physics(owner: str, p: VehicleParameters) -> None:
    """The physical and numerical checks of a vehicle (see :class:`VehicleParameters`)."""
    _semidefinite(f"{owner}.M_rigid", p.M_rigid)
    if not (p.M_rigid[0, 0] > 0.0 and p.M_rigid[1, 1] > 0.0):
        raise InvalidArgumentError(
            f"{owner}.M_rigid must have a positive mass in surge and sway, got {show(p.M_rigid)}"
        )
    _semidefinite(f"{owner}.M_added", p.M_added)
    if np.any(np.diag(p.D_linear) < 0.0):
        raise InvalidArgumentError(f"{owner}.D_linear must have a diagonal >= 0, got {show(p.D_linear)}")
    _within(f"{owner}: the diagonal of M", np.diag(p.M), *INERTIA_RANGE, "INERTIA_RANGE")
    for key in ("D_linear", "D_quadratic"):
        value = getattr(p, key)
        if np.any(np.abs(value) > DAMPING_MAX):
            raise InvalidArgumentError(
                f"{owner}.{key} must have entries at most DAMPING_MAX = {DAMPING_MAX:g}, got {show(value)}"
            )
    _within(f"{owner}.thrust_lower", p.thrust_lower, *THRUST_RANGE, "THRUST_RANGE")
    _within(f"{owner}.thrust_upper", p.thrust_upper, *THRUST_RANGE, "THRUST_RANGE")
    cond = float(np.linalg.cond(p.B))
    if not cond <= B_CONDITION_MAX:
        raise InvalidArgumentError(
            f"{owner}.B has condition number {cond:.3g}, more than B_CONDITION_MAX = {B_CONDITION_MAX:g}: "
            "a direction of (surge, sway, yaw) is almost unreachable (check its units and rows)"
        )


def thruster_matrix(positions: Any, angles: Any) -> FloatArray:
    """The 3 x n configuration matrix ``B`` of horizontal thrusters from their layout.

    Thruster ``i`` at ``(l_x,i, l_y,i)`` in the body frame (x forward, y starboard), pushing
    along the angle ``a_i`` from the x axis (positive towards starboard), gives the column
    ``[cos a_i, sin a_i, l_x,i sin a_i - l_y,i cos a_i]`` (surge force, sway force, yaw moment
    of a unit thrust; Fossen 2021, eq. 11.6).

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Thruster positions ``(l_x, l_y)`` [m].
    angles : array_like, shape (n,)
        Thrust directions [rad].

    Returns
    -------
    ndarray, shape (3, n)
        ``B``.

    Raises
    ------
    InvalidArgumentError
        For wrong shapes or non-finite numbers.
    """
    try:
        pos, ang = float_array(positions), float_array(angles)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"positions and angles must be real numbers, got {show(positions)}") from exc
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise InvalidArgumentError(f"positions must have shape (n, 2), got shape {pos.shape}")
    if ang.shape != (pos.shape[0],):
        raise InvalidArgumentError(f"angles must have shape ({pos.shape[0]},) like positions, got shape {ang.shape}")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(ang))):
        raise InvalidArgumentError("positions and angles must be finite")
    c, s = np.cos(ang), np.sin(ang)
    return np.vstack((c, s, pos[:, 0] * s - pos[:, 1] * c))


@dataclass(frozen=True, eq=False)
class VehicleParameters:
    """A planar vehicle: the numbers of ``M nu_dot + C(nu) nu + D(nu) nu = B u``.

    Parameters
    ----------
    name : str
        The vehicle's name (e.g. ``"falcon"``).
    M_rigid : array_like, shape (3, 3)
        Rigid-body inertia (surge, sway, yaw) [kg, kg m, kg m^2], symmetric, positive
        semidefinite, with a positive mass in surge and sway. A rigid body's is positive
        definite; semidefinite is accepted for a source that gives only the total ``M``
        (the supply-vessel preset has a zero yaw inertia here and all of it in ``M_added``).
    M_added : array_like, shape (3, 3)
        Added mass, symmetric, positive semidefinite (``-X_udot`` etc. in SNAME notation).
        ``M = M_rigid + M_added`` must be positive definite, its diagonal within
        :data:`INERTIA_RANGE`.
    D_linear : array_like, shape (3, 3)
        Linear damping [N s/m, N s, N m s], entries at most :data:`DAMPING_MAX`; not
        necessarily diagonal or symmetric. The diagonal must be ``>= 0``; the coupling may
        make the symmetric part indefinite (a course-unstable ship), where the stability
        proof's property P-4 fails (:func:`~lmpc_cvx.theory.proof_assumptions` says so).
    D_quadratic : array_like, shape (3,)
        Quadratic damping coefficients, ``>= 0``: ``D(nu)`` adds ``diag(D_quadratic |nu|)``.
    B : array_like, shape (3, n)
        Thruster configuration matrix, ``n >= 3`` thrusters, full row rank 3: column ``i`` is
        the generalized force of a unit thrust of thruster ``i``; its condition number at
        most :data:`B_CONDITION_MAX`.
    thrust_lower : array_like, shape (n,) or scalar
        Lower thrust bounds [N], each ``< 0`` (reverse thrust).
    thrust_upper : array_like, shape (n,) or scalar
        Upper thrust bounds [N], each ``> 0``; may differ from ``-thrust_lower``. Both
        within :data:`THRUST_RANGE` in magnitude.
    coriolis : bool
        Include ``C(nu)`` (default); ``False`` drops it (low-speed dynamic-positioning models).

    Raises
    ------
    InvalidArgumentError
        For a wrong shape or type, NaN or infinity anywhere, an inertia that is not symmetric,
        not semidefinite or whose sum is not positive definite, a negative damping, ``B`` of
        rank below 3 or badly conditioned, bounds that do not satisfy ``thrust_lower < 0 <
        thrust_upper``, or a magnitude outside its documented range; the message names the
        field and the value.
    """

    name: str
    M_rigid: FloatArray
    M_added: FloatArray
    D_linear: FloatArray
    D_quadratic: FloatArray
    B: FloatArray
    thrust_lower: FloatArray
    thrust_upper: FloatArray
    coriolis: bool = True
    #: the fields scaled by a hydrodynamic error (:meth:`scaled`)
    HYDRO: ClassVar[tuple[str, ...]] = ("M_added", "D_linear", "D_quadratic")

    def __post_init__(self) -> None:
        fix = object.__setattr__
        if not isinstance(self.name, str) or not self.name:
            raise InvalidArgumentError(f"VehicleParameters.name must be a non-empty string, got {self.name!r}")
        owner = f"VehicleParameters({self.name!r})"
        for key in ("M_rigid", "M_added", "D_linear"):
            fix(self, key, _matrix(owner, key, getattr(self, key), (3, 3)))
        _symmetric(f"{owner}.M_rigid", self.M_rigid)
        _symmetric(f"{owner}.M_added", self.M_added)
        eig = float(np.linalg.eigvalsh(self.M_rigid + self.M_added).min())
        if not eig > 0.0:
            raise InvalidArgumentError(
                f"{owner}: M = M_rigid + M_added must be positive definite, got smallest eigenvalue {eig:.6g}"
            )
        fix(self, "D_quadratic", _matrix(owner, "D_quadratic", self.D_quadratic, (3,)))
        if np.any(self.D_quadratic < 0.0):
            raise InvalidArgumentError(f"{owner}.D_quadratic must be >= 0, got {show(self.D_quadratic)}")
        try:
            b = float_array(self.B)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{owner}.B must be a 3 x n matrix of real numbers, got {show(self.B)}") from exc
        if b.ndim != 2 or b.shape[0] != 3 or b.shape[1] < 3:
            raise InvalidArgumentError(f"{owner}.B must have shape (3, n) with n >= 3 thrusters, got shape {b.shape}")
        n = b.shape[1]
        fix(self, "B", _matrix(owner, "B", b, (3, n)))
        rank = int(np.linalg.matrix_rank(self.B))
        if rank < 3:
            raise InvalidArgumentError(f"{owner}.B must have full row rank 3 (property P-5), got rank {rank}")
        for key in ("thrust_lower", "thrust_upper"):
            value = getattr(self, key)
            if np.ndim(value) == 0 and not isinstance(value, str):
                value = np.full(n, value, dtype=float) if isinstance(value, (int, float, np.number)) else value
            fix(self, key, _matrix(owner, key, value, (n,)))
        if np.any(self.thrust_lower >= 0.0):
            raise InvalidArgumentError(
                f"{owner}.thrust_lower must be < 0 for every thruster, got {show(self.thrust_lower)}"
            )
        if np.any(self.thrust_upper <= 0.0):
            raise InvalidArgumentError(
                f"{owner}.thrust_upper must be > 0 for every thruster, got {show(self.thrust_upper)}"
            )
        if not isinstance(self.coriolis, (bool, np.bool_)):
            raise InvalidArgumentError(f"{owner}.coriolis must be True or False, got {self.coriolis!r}")
        fix(self, "coriolis", bool(self.coriolis))
        _check_physics(owner, self)

    @property
    def n_thrusters(self) -> int:
        """int: The number of thrusters ``n`` (columns of ``B``)."""
        return int(self.B.shape[1])

    @property
    def M(self) -> FloatArray:
        """ndarray, shape (3, 3): The total inertia ``M_rigid + M_added``."""
        return self.M_rigid + self.M_added

    def scaled(self, hydro_error: float) -> VehicleParameters:
        """A copy with ``M_added``, ``D_linear`` and ``D_quadratic`` multiplied by ``1 + hydro_error``.

        Parameters
        ----------
        hydro_error : float
            The relative error of the hydrodynamic coefficients (the paper's perturbed plant: 0.3),
            finite and ``> -1``.

        Returns
        -------
        VehicleParameters
            The scaled vehicle (same name, thrusters and bounds).
        """
        k = 1.0 + as_hydro_error(hydro_error)
        return VehicleParameters(
            name=self.name,
            M_rigid=self.M_rigid,
            M_added=k * self.M_added,
            D_linear=k * self.D_linear,
            D_quadratic=k * self.D_quadratic,
            B=self.B,
            thrust_lower=self.thrust_lower,
            thrust_upper=self.thrust_upper,
            coriolis=self.coriolis,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VehicleParameters):
            return NotImplemented
        arrays = ("M_rigid", "M_added", "D_linear", "D_quadratic", "B", "thrust_lower", "thrust_upper")
        return (
            self.name == other.name
            and self.coriolis == other.coriolis
            and all(np.array_equal(getattr(self, k), getattr(other, k)) for k in arrays)
        )

    __hash__ = None  # type: ignore[assignment]
