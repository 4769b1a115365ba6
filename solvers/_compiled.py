"""Numba for the backends' compiled kernels, and the check of an answer that runs compiled.

:data:`AVAILABLE` says whether Numba is installed; :func:`njit` is Numba's, or without it
a decorator that leaves the plain Python function (correct but slow: callers that have a
NumPy route take it then).

:func:`all_finite` is the check of a primal answer in
:meth:`~solvers.BackendBase.resolve`: in a closed loop whose steps run a solver
between short stretches of Python, a NumPy reduction on the answer (``x.dot(x)``) costs
3-4 us (its code is no longer in the caches), a compiled loop about 1 us.
"""

from __future__ import annotations

import math
from typing import Any

try:
    from numba import njit

    #: Whether the kernels are compiled (without Numba they run as Python, correct but slow).
    AVAILABLE = True
except ImportError:  # pragma: no cover - numba is a dependency; this keeps the backends usable without it
    AVAILABLE = False

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        """Without Numba: the plain Python function."""
        if args and callable(args[0]):
            return args[0]
        return lambda fn: fn


__all__ = ["AVAILABLE", "all_finite", "njit"]


@njit(cache=True)
def _all_finite(x: Any) -> bool:
    # x_i * 0 is 0 for a finite x_i and NaN for an infinite or NaN one; the sum cannot overflow.
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i] * 0.0
    return total == 0.0


def _finite_square(x: Any) -> bool:
    return math.isfinite(x.dot(x))  # an entry above 1e154 reads as not finite (the checked path decides)


#: ``all_finite(x)``: whether every entry of the float64 vector ``x`` is finite (compiled with
#: Numba; without it ``x.dot(x)`` is finite, which also rejects entries above 1e154).
all_finite = _all_finite if AVAILABLE else _finite_square
