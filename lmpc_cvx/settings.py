"""The options of problem (12) that the LMPC and the nonlinear reference share.

Both receding-horizon controllers solve (12) over the same horizon with the same
cost (12a), bounds (12d) and contraction constraint (12e); they differ only in the
prediction model. :class:`HorizonSettings` holds those common options, validated
once, frozen, and shared by :class:`~lmpc_cvx.LMPC` and
:class:`~lmpc_cvx.control.nmpc.NMPC`::

    settings = HorizonSettings(horizon=10, integrator="rk4")
    lmpc = LMPC(model, trajectory, "daqp", settings=settings)
    nmpc = NMPC(model, trajectory, settings=settings)   # the same problem (12)

The controllers also take the fields as keyword arguments (``LMPC(..., horizon=10)``),
which override the ones of ``settings``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validation import MAX_DT as MAX_DT  # the longest sampling period accepted [s]
from ._validation import FloatArray, as_count, as_dt, as_weight, float_array, show
from .errors import InvalidArgumentError, UnknownNameError, UnknownOptionError
from .model import INTEGRATORS, NX
from .thrust import ThrustBox

#: the paper's weights (Section V-A) with R = 1e-4 I as docs/protocol.md establishes (the
#: default ``R`` is the scalar ``1e-4``: ``1e-4 I`` for any number of thrusters)
PAPER_Q = (1e5, 1e5, 1e3, 1e2, 1e2, 1e2)
PAPER_R = (1e-4, 1e-4, 1e-4, 1e-4)
PAPER_P = (1e3, 1e3, 1e2, 10.0, 10.0, 10.0)

#: the longest horizon accepted: the condensed QP's Hessian is (4N)^2 floats (128 MB at N = 1000)
MAX_HORIZON = 1000

#: auxiliary laws that (12e) compares with: ``h_sat`` (always feasible) or the paper's ``h``
AUXILIARIES = ("saturated", "unsaturated")


@dataclass(frozen=True)
class HorizonSettings:
    """Options of problem (12) shared by the LMPC and the NMPC, validated at construction.

    Parameters
    ----------
    horizon : int
        Prediction horizon ``N`` (the paper: 5), at most :data:`MAX_HORIZON`.
    dt : float
        Sampling period [s] (the paper: 0.1); also the prediction step. In ``(0, MAX_DT]``
        (:data:`MAX_DT`, 60 s).
    Q : array_like
        Stage weight of (12a): symmetric positive semidefinite 6x6, a diagonal of 6 or a scalar.
    R : array_like
        Thrust weight of (12a) [1/N^2]: symmetric positive definite ``n x n`` for ``n``
        thrusters, a diagonal of ``n`` or a scalar (default ``1e-4 I``, docs/protocol.md; the
        order is checked against the vehicle when a controller is built).
    P : array_like
        Terminal weight of (12a): symmetric positive semidefinite 6x6, a diagonal or a scalar.
    Kp : array_like
        Position gain of the auxiliary backstepping law (23): symmetric positive definite 3x3,
        a diagonal of 3 or a scalar.
    Kd : array_like
        Velocity gain of (23), same forms as ``Kp``.
    u_max : array_like or None
        A symmetric thrust bound ``|u_i| <= u_max,i`` [N], scalar or per thruster, that replaces
        the model's bounds; ``None`` (default) takes the model's per-thruster box
        ``thrust_lower <= u <= thrust_upper`` (``+-500 N`` for the Falcon).
    integrator : str
        Prediction model: ``"euler"`` or ``"rk4"`` discretization of (6).
    contraction : bool
        Impose (12e) (default). ``False`` gives the plain MPC, to measure what (12e) does.
    auxiliary : str
        The law ``h_aux`` of (12e): ``"saturated"`` (``h_sat(x)``, docs/protocol.md: (12e) is
        always feasible and every applied thrust satisfies it) or ``"unsaturated"`` (the
        paper's literal ``h(x) = B^+ tau(x)``; where no thrust in the box satisfies (12e) the
        step falls back to the admissible thrust nearest ``h_sat`` if one exists, else to the
        box vertex that decreases ``V2`` fastest, which violates (12e); the step's record says so).

    Raises
    ------
    InvalidArgumentError
        If a field has the wrong type, shape or value; the message names the field.
    UnknownNameError
        If ``integrator`` or ``auxiliary`` is not a known name.

    Notes
    -----
    The matrices are stored validated (full, symmetric, float). The instance is immutable;
    :meth:`replace` returns a validated copy with some fields changed.
    """

    horizon: int = 5
    dt: float = 0.1
    Q: FloatArray = field(default=PAPER_Q)  # type: ignore[arg-type]
    R: FloatArray = field(default=PAPER_R[0])  # type: ignore[arg-type]
    P: FloatArray = field(default=PAPER_P)  # type: ignore[arg-type]
    Kp: FloatArray = field(default=1.0)  # type: ignore[arg-type]
    Kd: FloatArray = field(default=1.0)  # type: ignore[arg-type]
    u_max: FloatArray | None = None
    integrator: str = "euler"
    contraction: bool = True
    auxiliary: str = "saturated"

    def __post_init__(self) -> None:
        fix = object.__setattr__
        fix(self, "horizon", as_count("horizon", self.horizon, minimum=1))
        if self.horizon > MAX_HORIZON:
            raise InvalidArgumentError(f"horizon must be an integer from 1 to {MAX_HORIZON}, got {self.horizon}")
        fix(self, "dt", as_dt("dt", self.dt))
        fix(self, "Q", _frozen(as_weight("Q", self.Q, NX, definite=False)))
        fix(self, "R", _frozen(as_weight("R", self.R, None, definite=True)))
        fix(self, "P", _frozen(as_weight("P", self.P, NX, definite=False)))
        fix(self, "Kp", _frozen(as_weight("Kp", self.Kp, 3, definite=True)))
        fix(self, "Kd", _frozen(as_weight("Kd", self.Kd, 3, definite=True)))
        fix(self, "u_max", None if self.u_max is None else _frozen(as_u_max(self.u_max)))
        check_name("integrator", self.integrator, INTEGRATORS)
        check_name("auxiliary", self.auxiliary, AUXILIARIES)
        if not isinstance(self.contraction, (bool, np.bool_)):
            raise InvalidArgumentError(f"contraction must be True or False, got {self.contraction!r}")
        fix(self, "contraction", bool(self.contraction))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, HorizonSettings):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    __hash__ = None  # type: ignore[assignment]

    def replace(self, **changes: Any) -> HorizonSettings:
        """A validated copy with the given fields changed.

        Parameters
        ----------
        **changes
            New values of fields of :class:`HorizonSettings`.

        Returns
        -------
        HorizonSettings
            The new settings.

        Raises
        ------
        UnknownOptionError
            If a name is not a field; the message lists the fields.
        """
        check_options("HorizonSettings", changes, field_names())
        return dataclasses.replace(self, **changes)

    def thrust_box(self, model: Any) -> ThrustBox:
        """The thrust box (12d) for ``model``: ``+-u_max`` when it is set, else the model's bounds.

        Parameters
        ----------
        model : VehicleModel
            The vehicle (its ``n_thrusters``, ``thrust_lower`` and ``thrust_upper``).

        Returns
        -------
        ThrustBox
            The box.

        Raises
        ------
        InvalidArgumentError
            If ``u_max`` has one bound per thruster for another number of thrusters.
        """
        n = int(model.n_thrusters)
        if self.u_max is None:
            return ThrustBox.of_model(model)
        if self.u_max.ndim == 1 and self.u_max.shape != (n,):
            raise InvalidArgumentError(
                f"u_max must be a scalar or have shape ({n},) for the {n} thrusters, got shape {self.u_max.shape}: "
                f"{show(self.u_max)}"
            )
        return ThrustBox.symmetric_bound(self.u_max, n)

    def thrust_weight(self, n: int) -> FloatArray:
        """``R`` as an ``n x n`` matrix for a vehicle with ``n`` thrusters.

        Parameters
        ----------
        n : int
            The number of thrusters.

        Returns
        -------
        ndarray, shape (n, n)
            The weight (a scalar ``R`` is ``R I``).

        Raises
        ------
        InvalidArgumentError
            If ``R`` is a diagonal or a matrix of another order.
        """
        R = self.R
        if (R.ndim == 1 and R.shape != (n,)) or (R.ndim == 2 and R.shape != (n, n)):
            raise InvalidArgumentError(
                f"R must be a scalar, a diagonal of {n} or a {n} x {n} matrix for the {n} thrusters, "
                f"got shape {R.shape}: {show(R)}"
            )
        return _frozen(as_weight("R", R, n, definite=True))


def field_names() -> tuple[str, ...]:
    """The names of the fields of :class:`HorizonSettings`, in order.

    Returns
    -------
    tuple of str
        The field names.
    """
    return tuple(f.name for f in fields(HorizonSettings))


def resolve_settings(settings: HorizonSettings | None, overrides: dict[str, Any], owner: str) -> HorizonSettings:
    """``settings`` (or the defaults) with the keyword ``overrides`` applied.

    Parameters
    ----------
    settings : HorizonSettings or None
        Base settings; ``None`` takes the defaults.
    overrides : dict
        Field values given as keyword arguments to a controller.
    owner : str
        The controller's name, for the error message.

    Returns
    -------
    HorizonSettings
        The validated settings.

    Raises
    ------
    UnknownOptionError
        If an override is not a field of :class:`HorizonSettings`.
    InvalidArgumentError
        If ``settings`` is not a :class:`HorizonSettings` or a value is invalid.
    """
    check_options(owner, overrides, field_names())
    if settings is None:
        return HorizonSettings(**overrides)
    if not isinstance(settings, HorizonSettings):
        raise InvalidArgumentError(f"settings must be a HorizonSettings or None, got {type(settings).__name__}")
    return settings.replace(**overrides) if overrides else settings


def check_options(owner: str, given: dict[str, Any], valid: tuple[str, ...] | list[str]) -> None:
    """Raise :class:`UnknownOptionError` if ``given`` has a key not in ``valid``.

    Parameters
    ----------
    owner : str
        What the options are for (in the message).
    given : dict
        The options given.
    valid : sequence of str
        The accepted names.
    """
    unknown = [k for k in given if k not in valid]
    if unknown:
        raise UnknownOptionError(
            f"{owner} got unknown option(s) {', '.join(map(repr, unknown))}; valid options: {', '.join(valid)}"
        )


def check_name(label: str, value: object, known: tuple[str, ...]) -> None:
    """Raise :class:`UnknownNameError` naming ``label`` unless ``value`` is one of ``known``.

    Parameters
    ----------
    label : str
        The argument's name.
    value : object
        Its value.
    known : tuple of str
        The accepted values.
    """
    if not isinstance(value, str) or value not in known:
        raise UnknownNameError(f"{label} must be one of {known}, got {value!r}")


def as_u_max(value: ArrayLike) -> FloatArray:
    """A symmetric thrust bound, a scalar or one per thruster, positive and finite.

    Parameters
    ----------
    value : array_like
        A scalar or a vector of bounds [N].

    Returns
    -------
    ndarray, shape () or (n,)
        The bound (a scalar stays 0-d until the number of thrusters is known).

    Raises
    ------
    InvalidArgumentError
        If it is not numeric, has the wrong shape, or an entry is not finite and > 0.
    """
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"u_max must be a number or one number per thruster, got {value!r}") from exc
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] < 3):
        raise InvalidArgumentError(
            f"u_max must be a scalar or a vector of one bound per thruster (n >= 3), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidArgumentError(f"u_max must be finite and > 0, got {arr.tolist()}")
    return arr


def _frozen(arr: FloatArray) -> FloatArray:
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return a is not None and b is not None and np.array_equal(a, b)
    return bool(a == b)
