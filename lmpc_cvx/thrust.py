"""The thrust box of (12d), per thruster and possibly asymmetric, and its normalization.

Thruster ``i`` delivers ``lower_i <= u_i <= upper_i`` with ``lower_i < 0 < upper_i``
(propellers usually push harder forward than in reverse). The QPs and the NLP use the
normalized thrusts

    w = (u - c) / r,    c = (upper + lower) / 2,    r = (upper - lower) / 2,

so that every stage's box is ``-1 <= w <= 1`` whatever the vehicle: a 500 N ROV thruster
and a 1 MN main propeller give numbers of the same size. For a symmetric box ``+-u_max``,
``c = 0`` and ``r = u_max`` exactly, so ``w = u / u_max`` (the paper's Falcon).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, float_array, show
from .errors import InvalidArgumentError


class ThrustBox:
    """The per-thruster bounds ``lower <= u <= upper`` of (12d).

    Parameters
    ----------
    lower : array_like, shape (n,)
        Lower bounds [N], each ``< 0``.
    upper : array_like, shape (n,)
        Upper bounds [N], each ``> 0``.

    Attributes
    ----------
    lower, upper : ndarray, shape (n,)
        The bounds [N] (read-only).
    center : ndarray, shape (n,)
        ``c = (upper + lower) / 2``, the thrust at ``w = 0``.
    radius : ndarray, shape (n,)
        ``r = (upper - lower) / 2``, so that ``u = c + r w`` with ``-1 <= w <= 1``.
    reach : ndarray, shape (n,)
        ``max(|lower|, upper)``, the largest thrust magnitude of each thruster.
    n : int
        The number of thrusters.
    symmetric : bool
        Whether ``lower = -upper`` (then ``c = 0``).

    Raises
    ------
    InvalidArgumentError
        If the bounds are not finite vectors of one length with ``lower < 0 < upper``.
    """

    def __init__(self, lower: ArrayLike, upper: ArrayLike) -> None:
        lo, hi = _bound("thrust_lower", lower), _bound("thrust_upper", upper)
        if lo.shape != hi.shape:
            raise InvalidArgumentError(
                f"thrust_lower and thrust_upper must have the same length, got {lo.shape[0]} and {hi.shape[0]}"
            )
        if np.any(lo >= 0.0):
            raise InvalidArgumentError(f"thrust_lower must be < 0 for every thruster, got {show(lo)}")
        if np.any(hi <= 0.0):
            raise InvalidArgumentError(f"thrust_upper must be > 0 for every thruster, got {show(hi)}")
        self.lower, self.upper = _frozen(lo), _frozen(hi)
        self.center = _frozen(0.5 * (hi + lo))
        self.radius = _frozen(0.5 * (hi - lo))
        self.reach = _frozen(np.maximum(-lo, hi))
        self.n = int(lo.shape[0])
        self.symmetric = bool(np.array_equal(lo, -hi))

    @classmethod
    def symmetric_bound(cls, u_max: ArrayLike, n: int) -> ThrustBox:
        """The box ``-u_max <= u <= u_max``.

        Parameters
        ----------
        u_max : array_like
            A scalar or ``n`` positive bounds [N].
        n : int
            The number of thrusters.

        Returns
        -------
        ThrustBox
            The symmetric box.
        """
        hi = np.broadcast_to(_bound("u_max", u_max, allow_scalar=True), (n,))
        return cls(-hi, hi)

    @classmethod
    def of_model(cls, model: Any) -> ThrustBox:
        """The box of a model's ``thrust_lower`` and ``thrust_upper``.

        Parameters
        ----------
        model : VehicleModel
            The vehicle.

        Returns
        -------
        ThrustBox
            Its thrust bounds.
        """
        return cls(model.thrust_lower, model.thrust_upper)

    def __repr__(self) -> str:
        return f"ThrustBox(lower={self.lower.tolist()}, upper={self.upper.tolist()})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ThrustBox):
            return NotImplemented
        return bool(np.array_equal(self.lower, other.lower) and np.array_equal(self.upper, other.upper))

    __hash__ = None  # type: ignore[assignment]

    # --- the normalization w = (u - c) / r -----------------------------------------------------
    def normalize(self, u: FloatArray) -> FloatArray:
        """``w = (u - c) / r``, broadcast over leading axes.

        Parameters
        ----------
        u : ndarray, shape (..., n)
            Thrusts [N].

        Returns
        -------
        ndarray, shape (..., n)
            The normalized thrusts (``-1 <= w <= 1`` inside the box).
        """
        return (u - self.center) / self.radius

    def thrust(self, w: FloatArray) -> FloatArray:
        """``u = c + r w``, the inverse of :meth:`normalize`.

        Parameters
        ----------
        w : ndarray, shape (..., n)
            Normalized thrusts.

        Returns
        -------
        ndarray, shape (..., n)
            The thrusts [N].
        """
        if self.symmetric:  # c = 0: w * u_max, as the symmetric formulation always computed it
            return w * self.radius
        return w * self.radius + self.center

    # --- membership ----------------------------------------------------------------------------
    def clip(self, u: FloatArray) -> FloatArray:
        """``u`` clipped to the box (a new array).

        Parameters
        ----------
        u : ndarray, shape (..., n)
            Thrusts [N].

        Returns
        -------
        ndarray, shape (..., n)
            ``min(max(u, lower), upper)``.
        """
        return np.clip(u, self.lower, self.upper)

    def excess(self, u: FloatArray) -> FloatArray:
        """How far each thrust is outside the box: ``max(u - upper, lower - u)`` (negative inside).

        Parameters
        ----------
        u : ndarray, shape (n,)
            Thrusts [N].

        Returns
        -------
        ndarray, shape (n,)
            The excess [N]; for a symmetric box ``|u| - u_max``.
        """
        return np.maximum(u - self.upper, self.lower - u)

    def contains(self, u: FloatArray) -> bool:
        """Whether ``lower <= u <= upper`` holds exactly, entry by entry.

        Parameters
        ----------
        u : ndarray, shape (..., n)
            Thrusts [N].

        Returns
        -------
        bool
            True when every entry is inside its bounds.
        """
        return bool(np.all((u >= self.lower) & (u <= self.upper)))

    def most_contracting_vertex(self, g: FloatArray) -> FloatArray:
        """The vertex minimizing ``g u`` over the box: ``lower_i`` where ``g_i > 0``, ``upper_i`` where ``g_i < 0``.

        Where ``g_i = 0`` the thrust is 0 (the paper's ``-u_max sign(g)`` for a symmetric box).

        Parameters
        ----------
        g : ndarray, shape (n,)
            The row of (12e).

        Returns
        -------
        ndarray, shape (n,)
            The vertex [N].
        """
        if self.symmetric:
            return -self.reach * np.sign(g)
        return np.where(g > 0.0, self.lower, np.where(g < 0.0, self.upper, 0.0))


def as_box(bounds: ThrustBox | ArrayLike, n: int | None = None) -> ThrustBox:
    """A :class:`ThrustBox` as given, or the symmetric box of a bound ``u_max``.

    Parameters
    ----------
    bounds : ThrustBox or array_like
        A box, or ``u_max`` (a vector of ``n`` positive bounds, or a scalar with ``n`` given).
    n : int, optional
        The number of thrusters, for a scalar ``u_max``.

    Returns
    -------
    ThrustBox
        The box.
    """
    if isinstance(bounds, ThrustBox):
        return bounds
    arr = _bound("u_max", bounds, allow_scalar=n is not None)
    return ThrustBox.symmetric_bound(arr, n if arr.ndim == 0 else arr.shape[0])  # type: ignore[arg-type]


def _bound(name: str, value: Any, *, allow_scalar: bool = False) -> FloatArray:
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be real numbers, got {show(value)}") from exc
    if arr.ndim > 1 or (arr.ndim == 0 and not allow_scalar):
        raise InvalidArgumentError(f"{name} must be a vector of one bound per thruster, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {show(arr)}")
    if name == "u_max" and np.any(arr <= 0.0):
        raise InvalidArgumentError(f"u_max must be finite and > 0, got {show(arr)}")
    return np.array(arr, dtype=float)


def _frozen(arr: FloatArray) -> FloatArray:
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out
