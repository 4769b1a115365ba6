"""Argument checks shared by the public constructors and functions.

Every check raises :class:`~lmpc_cvx.errors.InvalidArgumentError` with a message that
names the argument and shows the offending value; none lets a bare NumPy or Python
conversion error escape.
"""

from __future__ import annotations

import math
from numbers import Real
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidArgumentError

FloatArray = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)


def float_array(value: Any) -> FloatArray:
    """``np.asarray(value, dtype=float)`` that refuses complex numbers instead of dropping their imaginary part.

    Parameters
    ----------
    value : array_like
        Real numbers.

    Returns
    -------
    ndarray
        The values as floats.

    Raises
    ------
    TypeError
        If ``value`` holds complex numbers (callers turn it into an error naming the argument).
    ValueError
        If it cannot be converted (NumPy's own error).
    """
    arr = np.asarray(value)
    if arr.dtype.kind == "c":
        raise TypeError(f"complex numbers are not accepted, got dtype {arr.dtype}")
    return arr.astype(float, copy=False)


def show(value: Any) -> str:
    """A short printable form of ``value`` for error messages (at most 120 characters)."""
    if isinstance(value, np.generic):  # a NumPy scalar reads as the Python number it holds
        value = value.item()
    try:
        text = np.array2string(np.asarray(value), precision=6, threshold=12) if np.ndim(value) else repr(value)
    except Exception:  # ragged or exotic objects: fall back to their repr
        text = repr(value)
    return text if len(text) < 120 else text[:117] + "..."


#: arrays up to this size are checked entry by entry in Python floats (faster than a ufunc)
_SMALL = 16


def all_finite(*arrays: ArrayLike) -> bool:
    """Whether every entry of every array is finite.

    Small arrays (states, thrusts) are checked entry by entry with :func:`math.isfinite`,
    which beats a NumPy reduction at that size. Larger ones take one summing reduction
    each: the sum is finite only if every entry is, as a NaN or an infinity makes it NaN
    or infinite. A sum that is not finite is ambiguous, because large finite entries can
    overflow to infinity (``1e308 + 1e308``), so those arrays are then checked entry by
    entry with :func:`numpy.isfinite`. No floating-point warning is emitted.

    Parameters
    ----------
    *arrays : ArrayLike
        Real arrays of any shape.

    Returns
    -------
    bool
    """
    for a in arrays:
        if not isinstance(a, np.ndarray):
            a = np.asarray(a)
        if a.size <= _SMALL:
            if not all(map(math.isfinite, a.ravel().tolist())):
                return False
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            total = float(np.add.reduce(a, axis=None))
        if not math.isfinite(total) and not bool(np.isfinite(a).all()):
            return False
    return True


def _number(name: str, value: Any) -> float:
    """``value`` as a float if it is a real scalar (not a boolean), else raise."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be a number, got {show(value)}")
    if isinstance(value, Real) or (isinstance(value, np.ndarray) and value.ndim == 0):
        try:
            return float(value)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{name} must be a number, got {show(value)}") from exc
    raise InvalidArgumentError(f"{name} must be a number, got {show(value)}")


def as_real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        A real scalar (Python or NumPy number, or a 0-d array); booleans, strings and
        sequences are rejected.

    Returns
    -------
    float
    """
    v = _number(name, value)
    if not math.isfinite(v):
        raise InvalidArgumentError(f"{name} must be finite, got {show(value)}")
    return v


def as_time(name: str, value: Any) -> float:
    """Return a scalar time [s] as a finite float or raise (see :func:`as_real`).

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        The time.

    Returns
    -------
    float
    """
    if type(value) is float and math.isfinite(value):  # the usual case, without the general checks
        return value
    return as_real(name, value)


def as_interval(t0: Any, t1: Any, names: tuple[str, str] = ("t0", "t1")) -> tuple[float, float]:
    """Return two finite times with ``t1 > t0`` or raise.

    Parameters
    ----------
    t0, t1 : Any
        The interval's ends.
    names : tuple of str
        Their names, for the messages.

    Returns
    -------
    tuple of float
    """
    a, b = as_time(names[0], t0), as_time(names[1], t1)
    if not b > a:
        raise InvalidArgumentError(
            f"{names[1]} must be greater than {names[0]}, got {names[0]}={a!r}, {names[1]}={b!r}"
        )
    return a, b


def as_span(name: str, value: Any) -> tuple[float, float]:
    """Return a pair ``(t0, t1)`` of finite times with ``t1 > t0`` or raise.

    Parameters
    ----------
    name : str
        The argument's name; the ends are reported as ``name[0]`` and ``name[1]``.
    value : Any
        A sequence of two times.

    Returns
    -------
    tuple of float
    """
    try:
        t0, t1 = value
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a pair (t0, t1), got {value!r}") from exc
    return as_interval(t0, t1, (f"{name}[0]", f"{name}[1]"))


def as_times(name: str, value: ArrayLike) -> FloatArray:
    """Return a scalar time or a 1-D array of times as a finite float array or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : ArrayLike
        A time or a sequence of times.

    Returns
    -------
    numpy.ndarray
        Of shape ``()`` or ``(K,)``.
    """
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a real number or a 1-D array of them, got {show(value)}") from exc
    if arr.ndim > 1:
        raise InvalidArgumentError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    if not all_finite(arr):
        raise InvalidArgumentError(f"{name} must be finite, got {show(value)}")
    return arr


def as_array(name: str, value: ArrayLike, size: int | None = None) -> FloatArray:
    """Return ``value`` as a float array, optionally with a last axis of ``size``, or raise.

    For functions vectorized over leading axes (a single vector or a batch of them);
    the entries are not required to be finite.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : ArrayLike
        The array.
    size : int or None
        The required length of the last axis; ``None`` accepts any shape.

    Returns
    -------
    numpy.ndarray
    """
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        what = "a numeric array" if size is None else f"a numeric array with a last axis of {size}"
        raise InvalidArgumentError(f"{name} must be {what}, got {show(value)}") from exc
    if size is not None and (arr.ndim == 0 or arr.shape[-1] != size):
        raise InvalidArgumentError(f"{name} must have shape ({size},) or (..., {size}), got shape {arr.shape}")
    return arr


def as_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """Return ``value`` as a finite float vector of length ``size`` or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : ArrayLike
        The vector.
    size : int
        Its required length.

    Returns
    -------
    numpy.ndarray
        Of shape ``(size,)``.
    """
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,):
        if all(map(math.isfinite, value.tolist())):  # the usual case, without the general checks
            return value
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a real numeric vector of length {size}, got {show(value)}") from exc
    if arr.shape != (size,):
        raise InvalidArgumentError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not all_finite(arr):
        raise InvalidArgumentError(f"{name} must be finite, got {show(arr)}")
    return arr


def as_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a positive (or non-negative) finite float or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        A real scalar (see :func:`as_real`).
    allow_zero : bool
        Accept ``0``.

    Returns
    -------
    float
    """
    v = _number(name, value)
    if not (math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidArgumentError(f"{name} must be finite and {bound}, got {show(value)}")
    return v


#: the longest sampling period [s] a controller or a run accepts. A minute is beyond the
#: control loop of any marine vehicle (the presets sample at 0.1 s and 1 s), and the work
#: a run does before its first step (the speed check of Assumption 1 over the whole span)
#: grows with ``steps * dt``.
MAX_DT = 60.0


def as_dt(name: str, value: Any) -> float:
    """Return ``value`` as a sampling period in ``(0, MAX_DT]`` [s] or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        A real scalar (see :func:`as_real`).

    Returns
    -------
    float
    """
    v = _number(name, value)
    if not (math.isfinite(v) and 0.0 < v <= MAX_DT):
        raise InvalidArgumentError(f"{name} must be > 0 and at most MAX_DT = {MAX_DT:g} s, got {show(value)}")
    return v


def as_count(name: str, value: Any, *, minimum: int = 1) -> int:
    """Return ``value`` as an integer >= ``minimum`` or raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        A Python or NumPy integer (not a boolean).
    minimum : int
        The smallest admitted value.

    Returns
    -------
    int
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_flag(name: str, value: Any) -> bool:
    """Return ``value`` as a bool or raise; only ``True``, ``False`` (or NumPy booleans) are accepted.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        The flag.

    Returns
    -------
    bool
    """
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def as_weight(name: str, value: ArrayLike, size: int | None, *, definite: bool) -> FloatArray:
    """Return a symmetric weight matrix of shape ``(size, size)``.

    A vector of length ``size`` or a scalar is taken as the diagonal. With ``size=None``
    the order is the value's own (a vector's length, a matrix's order) and a scalar is
    returned as a 0-d array, to be expanded once the order is known. The matrix
    must be symmetric and positive definite (``definite=True``) or positive
    semidefinite (``definite=False``), as the paper requires of Q, R, P, Kp, Kd.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : ArrayLike
        A matrix, a diagonal or a scalar.
    size : int or None
        The matrix's order; ``None`` accepts any order.
    definite : bool
        Require positive definiteness (else semidefiniteness).

    Returns
    -------
    numpy.ndarray
        Of shape ``(size, size)``.
    """
    try:
        arr = float_array(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a real numeric matrix, got {show(value)}") from exc
    if arr.ndim == 0 and size is None:
        if not np.isfinite(arr):
            raise InvalidArgumentError(f"{name} must be finite, got {show(value)}")
        if arr < 0.0 or (definite and arr == 0.0):
            kind = "definite" if definite else "semidefinite"
            raise InvalidArgumentError(f"{name} must be positive {kind}, got the scalar {show(value)}")
        return np.array(arr, dtype=float)
    if arr.ndim == 0 and size is not None:
        arr = np.full(size, float(arr))
    if size is None:
        if arr.ndim not in (1, 2) or (arr.ndim == 2 and arr.shape[0] != arr.shape[1]):
            raise InvalidArgumentError(f"{name} must be a scalar, a diagonal or a square matrix, got shape {arr.shape}")
        size = int(arr.shape[0])
    if arr.ndim == 1:
        if arr.shape != (size,):
            raise InvalidArgumentError(f"{name} as a diagonal must have length {size}, got shape {arr.shape}")
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise InvalidArgumentError(f"{name} must have shape ({size}, {size}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {show(arr)}")
    scale = max(1.0, float(np.max(np.abs(arr))))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
        raise InvalidArgumentError(f"{name} must be symmetric, got {show(arr)}")
    eig_min = float(np.linalg.eigvalsh(arr).min())
    if definite and eig_min <= 0.0:
        raise InvalidArgumentError(f"{name} must be positive definite, got smallest eigenvalue {eig_min:.6g}")
    if not definite and eig_min < -1e-12 * scale:
        raise InvalidArgumentError(f"{name} must be positive semidefinite, got smallest eigenvalue {eig_min:.6g}")
    return arr
