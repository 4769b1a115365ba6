"""Input validation (a QP's fields, a solve's warm start) and the dense-to-sparse conversions of :mod:`solvers.problem`.

Dense matrices are converted to CSC with *every* entry stored explicitly,
zeros included, so that the sparsity pattern handed to a solver depends only
on the shape. This keeps the "same structure, new numbers" update path valid
when a number happens to become zero.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from .errors import InvalidArgumentError, InvalidQPError

if TYPE_CHECKING:
    from .problem import QP

__all__ = [
    "dense_to_csc",
    "dense_upper_to_csc",
    "dense_upper_values",
    "finite_mask_bytes",
    "matrix_arg",
    "point_arg",
    "vector_arg",
    "warm_start_arg",
]

_FLOAT = np.dtype(float)

_HINTS = {
    "l": "one entry per row of A",
    "u": "one entry per row of A",
    "lb": "one entry per variable",
    "ub": "one entry per variable",
}


def _check_real(name: str, dtype: np.dtype) -> None:
    if dtype.kind not in "biuf":
        raise InvalidQPError(f"{name} must hold real numbers, got dtype {dtype}")


def vector_arg(name: str, value: Any, size: int | None, *, allow_inf: bool) -> np.ndarray:
    """Validate a vector field and return a read-only float copy.

    Parameters
    ----------
    name
        Field name, used in error messages.
    value
        The user's value (array-like of shape ``(size,)``).
    size
        Expected length, or ``None`` to accept any length.
    allow_inf
        Whether infinite entries are allowed (NaN never is).

    Raises
    ------
    InvalidQPError
        On a wrong type, shape, NaN or a forbidden infinity.
    """
    if sp.issparse(value):
        raise InvalidQPError(f"{name} must be a dense 1-D array, got a sparse matrix")
    arr = _as_array(name, value)
    _check_real(name, arr.dtype)
    if arr.ndim != 1:
        raise InvalidQPError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        hint = f" ({_HINTS[name]})" if name in _HINTS else ""
        raise InvalidQPError(f"{name} must have shape ({size},){hint}, got {arr.shape}")
    vec = np.array(arr, dtype=float)
    # Cheap checks first (this runs on every QP); locate the culprit only on failure.
    if np.isnan(vec).any():
        raise InvalidQPError(f"{name} contains NaN at index {int(np.flatnonzero(np.isnan(vec))[0])}")
    if not allow_inf and np.isinf(vec).any():
        i = int(np.flatnonzero(np.isinf(vec))[0])
        raise InvalidQPError(f"{name} contains {vec[i]} at index {i}")
    vec.setflags(write=False)
    return vec


def point_arg(name: str, value: Any, size: int, *, copy: bool = True) -> np.ndarray:
    """Validate a caller's point (warm start, primal or dual vector) and return it as floats.

    Parameters
    ----------
    name : str
        Argument name, used in error messages.
    value : array_like
        The caller's value, of shape ``(size,)``.
    size : int
        Expected length.
    copy : bool
        Return a new array (otherwise ``value`` itself when it already is a
        float array).

    Returns
    -------
    ndarray, shape (size,)
        Float array (finiteness is not checked).

    Raises
    ------
    InvalidArgumentError
        If ``value`` is sparse, not an array of real numbers (complex values
        included: the imaginary part is never dropped) or of the wrong shape.
    """
    if sp.issparse(value):
        raise InvalidArgumentError(f"{name} must be a dense 1-D array, got a sparse matrix")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be an array of real numbers ({exc})") from None
    if arr.dtype.kind not in "biuf":
        raise InvalidArgumentError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    if arr.shape != (size,):
        raise InvalidArgumentError(f"{name} must have shape ({size},), got {arr.shape}")
    return np.array(arr, dtype=float) if copy else np.asarray(arr, dtype=float)


def warm_start_arg(qp: QP, warm_start: Any) -> np.ndarray | None:
    """A solve's ``warm_start`` for ``qp``: ``None``, the caller's float64 vector itself, or a checked copy.

    Raises
    ------
    InvalidArgumentError
        If ``warm_start`` is not a finite real vector of shape ``(n,)``.
    """
    if warm_start is None:
        return None
    if type(warm_start) is np.ndarray and warm_start.shape == (qp.q.shape[0],) and _is_float64(warm_start.dtype):
        # ws'ws is finite exactly when ws is, without a warning for inf or NaN (an
        # overflow, beyond 1e154, only sends the point the long way). The point is
        # only read during the call (the native solvers copy it): it is not copied.
        if math.isfinite(warm_start.dot(warm_start)):
            return warm_start
    x0 = point_arg("warm_start", warm_start, qp.n)
    if not np.all(np.isfinite(x0)):
        raise InvalidArgumentError("warm_start must be finite")
    return x0


def _is_float64(dtype: np.dtype) -> bool:
    # Built-in dtypes are singletons, but an unpickled array may carry an equal copy.
    return dtype is _FLOAT or dtype == _FLOAT


def matrix_arg(name: str, value: Any, shape: tuple[int | None, int], hint: str) -> np.ndarray | sp.csc_matrix:
    """Validate a matrix field and return a float copy (dense or CSC).

    Parameters
    ----------
    name
        Field name, used in error messages.
    value
        NumPy array (or nested lists) or any SciPy sparse matrix/array.
    shape
        Expected shape; ``None`` for a free number of rows.
    hint
        Explanation of the expected shape, appended to the error message.

    Raises
    ------
    InvalidQPError
        On a wrong type or shape, or a non-finite entry.
    """
    rows, cols = shape
    if sp.issparse(value):
        _check_real(name, value.dtype)
        sparse = sp.csc_matrix(value, dtype=float, copy=True)
        sparse.sum_duplicates()  # also sorts the indices; keeps explicit zeros
        _check_shape(name, sparse.shape, rows, cols, hint)
        if not np.isfinite(sparse.data).all():
            k = int(np.flatnonzero(~np.isfinite(sparse.data))[0])
            col = int(np.searchsorted(sparse.indptr, k, side="right") - 1)
            raise InvalidQPError(f"{name} contains {sparse.data[k]} at {(int(sparse.indices[k]), col)}")
        return sparse
    arr = _as_array(name, value)
    _check_real(name, arr.dtype)
    if arr.ndim != 2:
        raise InvalidQPError(f"{name} must be a 2-D matrix, got shape {arr.shape}")
    dense = np.array(arr, dtype=float)
    _check_shape(name, dense.shape, rows, cols, hint)
    if not np.isfinite(dense).all():
        i, j = (int(k) for k in np.argwhere(~np.isfinite(dense))[0])
        raise InvalidQPError(f"{name} contains {dense[i, j]} at {(i, j)}")
    dense.setflags(write=False)
    return dense


def _check_shape(name: str, shape: tuple[int, ...], rows: int | None, cols: int, hint: str) -> None:
    if shape[1] != cols or (rows is not None and shape[0] != rows):
        want = f"({rows}, {cols})" if rows is not None else f"(m, {cols})"
        raise InvalidQPError(f"{name} must have shape {want} {hint}, got {shape}")


@lru_cache(maxsize=64)
def _upper_index(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle of an n x n matrix, column by column."""
    counts = np.arange(1, n + 1)
    cols = np.repeat(np.arange(n), counts)
    starts = np.concatenate(([0], np.cumsum(counts)))
    rows = np.arange(cols.size) - np.repeat(starts[:-1], counts)
    return rows.astype(np.int32), cols, starts.astype(np.int32)


def dense_upper_values(P: np.ndarray) -> np.ndarray:
    """Upper-triangle entries of a dense square matrix, column by column (CSC order)."""
    rows, cols, _ = _upper_index(P.shape[0])
    return P[rows, cols]


def dense_upper_to_csc(P: np.ndarray) -> sp.csc_matrix:
    """Upper triangle of a dense square matrix as CSC, all entries explicit."""
    n = P.shape[0]
    rows, _, indptr = _upper_index(n)
    return sp.csc_matrix((dense_upper_values(P), rows.copy(), indptr.copy()), shape=(n, n))


@lru_cache(maxsize=64)
def _full_index(m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    indices = np.tile(np.arange(m, dtype=np.int32), n)
    indptr = (m * np.arange(n + 1)).astype(np.int32)
    return indices, indptr


def dense_to_csc(A: np.ndarray) -> sp.csc_matrix:
    """Dense matrix as CSC with every entry explicit (zeros included)."""
    m, n = A.shape
    indices, indptr = _full_index(m, n)
    return sp.csc_matrix((A.flatten(order="F"), indices.copy(), indptr.copy()), shape=(m, n))


def finite_mask_bytes(*arrays: np.ndarray) -> bytes:
    """Concatenated masks as bytes: ``isfinite`` of float arrays, bool arrays as is.

    The lengths of the arrays are fixed by ``(n, m)``, which are compared
    separately, so plain concatenation is unambiguous.
    """
    return np.concatenate([a if a.dtype == bool else np.isfinite(a) for a in arrays]).tobytes()


def _as_array(name: str, value: object) -> np.ndarray:
    """``np.asarray(value)``, with NumPy's error for ragged or odd input as an :class:`InvalidQPError`."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidQPError(f"{name} must be an array of real numbers ({exc})") from None
