"""Argument checks shared by the public constructors and functions."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidArgumentError

FloatArray = NDArray[np.float64]


def _show(value: Any) -> str:
    text = np.array2string(np.asarray(value), precision=6, threshold=12) if np.ndim(value) else repr(value)
    return text if len(text) < 120 else text[:117] + "..."


def all_finite(*arrays: FloatArray) -> bool:
    """Whether every entry of every array is finite (one reduction per array)."""
    return math.isfinite(sum(float(np.add.reduce(a, axis=None)) for a in arrays))


def as_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """Return ``value`` as a finite float vector of length ``size`` or raise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a numeric vector of length {size}, got {_show(value)}") from exc
    if arr.shape != (size,):
        raise InvalidArgumentError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not all_finite(arr):
        raise InvalidArgumentError(f"{name} must be finite, got {_show(arr)}")
    return arr


def as_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a positive (or non-negative) finite float or raise."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from exc
    ok = (v >= 0.0 if allow_zero else v > 0.0) and np.isfinite(v)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidArgumentError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def as_count(name: str, value: Any, *, minimum: int = 1) -> int:
    """Return ``value`` as an integer >= ``minimum`` or raise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_weight(name: str, value: ArrayLike, size: int, *, definite: bool) -> FloatArray:
    """Return a symmetric weight matrix of shape ``(size, size)``.

    A vector of length ``size`` or a scalar is taken as the diagonal. The matrix
    must be symmetric and positive definite (``definite=True``) or positive
    semidefinite (``definite=False``), as the paper requires of Q, R, P, Kp, Kd.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a numeric matrix, got {_show(value)}") from exc
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.ndim == 1:
        if arr.shape != (size,):
            raise InvalidArgumentError(f"{name} as a diagonal must have length {size}, got shape {arr.shape}")
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise InvalidArgumentError(f"{name} must have shape ({size}, {size}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {_show(arr)}")
    scale = max(1.0, float(np.max(np.abs(arr))))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
        raise InvalidArgumentError(f"{name} must be symmetric, got {_show(arr)}")
    eig_min = float(np.linalg.eigvalsh(arr).min())
    if definite and eig_min <= 0.0:
        raise InvalidArgumentError(f"{name} must be positive definite, got smallest eigenvalue {eig_min:.6g}")
    if not definite and eig_min < -1e-12 * scale:
        raise InvalidArgumentError(f"{name} must be positive semidefinite, got smallest eigenvalue {eig_min:.6g}")
    return arr
