"""One check of every backend answer, on every step: the solution vector, or the fallback reason.

:func:`checked_answer` takes what a backend returned (a :class:`~solvers.QPSolution` from
``solve``, a :class:`~solvers.LeanAnswer` from ``resolve``, or anything else) and checks its
type, status, size, dtype and finiteness; the reasons are those of docs/certification.md's table.
"""

from __future__ import annotations

import numpy as np

from solvers.backend import LeanAnswer
from solvers.qp import QPSolution, Status

from .._validation import all_finite
from ..control.certify import FallbackReason
from ..control.horizon import Outcome
from ..kernels.finish import finite

#: the fallback reason of each non-usable QP status (usable ones map to None)
STATUS_REASONS: dict[Status, str | None] = {
    Status.OPTIMAL: None,
    Status.OPTIMAL_INACCURATE: None,
    Status.PRIMAL_INFEASIBLE: FallbackReason.INFEASIBLE,
    Status.DUAL_INFEASIBLE: FallbackReason.INFEASIBLE,
    Status.MAX_ITERATIONS: FallbackReason.NOT_SOLVED,
    Status.TIME_LIMIT: FallbackReason.NOT_SOLVED,
    Status.NUMERICAL_ERROR: FallbackReason.NOT_SOLVED,
    Status.SOLVER_ERROR: FallbackReason.SOLVER_ERROR,
    Status.UNKNOWN: FallbackReason.NOT_SOLVED,
}


#: The dtype of a usable solution (NumPy's float64 descriptor; an equal one of another identity,
#: e.g. of an explicit byte order, takes the full check).
_FLOAT64 = np.dtype(np.float64)


def _lean(answer: LeanAnswer, n: int) -> Outcome | None:
    """The outcome of a well-formed usable lean answer, or None to check it field by field.

    ``z.strides == (8,)`` is C-contiguity for the float64 vectors of two entries or more (the
    ones of a QP; shorter ones take the full check).
    """
    z, status = answer.x, answer.status
    if (
        (status is Status.OPTIMAL or status is Status.OPTIMAL_INACCURATE)
        and type(z) is np.ndarray
        and z.dtype is _FLOAT64
        and z.shape == (n,)
        and z.strides == (8,)
        and (answer.iterations is None or type(answer.iterations) is int)
        and type(answer.message) is str
        and finite(z)
    ):
        iterations = 0 if answer.iterations is None else answer.iterations
        return Outcome(thrust=z, status=status.value, message=answer.message, iterations=iterations)
    return None


def checked_answer(answer: object, n: int) -> Outcome:
    """A backend's answer checked field by field: the solution vector or a fallback reason.

    Anything malformed (not a :class:`~solvers.qp.QPSolution`, a status that is not a
    :class:`~solvers.qp.Status`, ``x`` of the wrong size or type, complex or non-finite)
    is a fallback reason, never an exception; a complex ``x`` is never cast to real.

    Parameters
    ----------
    answer : object
        What the backend's ``solve`` (or ``resolve``) returned.
    n : int
        The number of variables of the QP.

    Returns
    -------
    Outcome
        With ``thrust`` holding the full solution vector ``z`` (shape ``(n,)``) when usable,
        else ``reason`` set.
    """
    if type(answer) is LeanAnswer:  # the usual answer of resolve
        done = _lean(answer, n)
        if done is not None:
            return done
        answer = QPSolution(status=answer.status, x=answer.x, iterations=answer.iterations, message=answer.message)
    if type(answer) is QPSolution:  # the common case: a well-formed usable answer of the right size
        z, status = answer.x, answer.status
        if (
            (status is Status.OPTIMAL or status is Status.OPTIMAL_INACCURATE)
            and type(z) is np.ndarray
            and z.dtype is _FLOAT64
            and z.shape == (n,)
            and type(answer.iterations) is int
            and type(answer.message) is str
            and (answer.objective is None or type(answer.objective) is float)
            and finite(z)
        ):
            return Outcome(
                thrust=z.copy(),
                status=status.value,
                message=answer.message,
                iterations=answer.iterations,
                objective=answer.objective,
            )
    if not isinstance(answer, QPSolution):
        return Outcome(
            reason=FallbackReason.MALFORMED,
            message=f"the backend returned {type(answer).__name__}, not a solvers.QPSolution",
        )
    status = answer.status
    message = answer.message if isinstance(answer.message, str) else repr(answer.message)
    iterations = answer.iterations if isinstance(answer.iterations, (int, np.integer)) else 0
    if not isinstance(status, Status):
        return Outcome(
            reason=FallbackReason.MALFORMED,
            status=str(status),
            message=f"status {status!r} is not a solvers.Status ({message})",
            iterations=int(iterations),
        )
    base = Outcome(status=status.value, message=message, iterations=int(iterations))
    reason = STATUS_REASONS.get(status, FallbackReason.NOT_SOLVED)
    if reason is not None:
        base.reason = reason
        return base
    z = answer.x
    if z is None:
        base.reason = FallbackReason.NON_FINITE
        return base
    if type(z) is not np.ndarray or z.dtype.kind != "f":  # subclasses (masked, matrix) reshape otherwise
        kind = type(z).__name__ if type(z) is not np.ndarray else f"array of {z.dtype}"
        base.reason, base.message = FallbackReason.MALFORMED, f"x is {kind}, not a real float array ({message})"
        return base
    if z.shape != (n,):
        base.reason, base.message = FallbackReason.WRONG_SIZE, f"x has shape {z.shape}, the QP has {n} variables"
        return base
    z = z.astype(float)
    if not all_finite(z):
        base.reason = FallbackReason.NON_FINITE
        return base
    objective = answer.objective
    base.objective = float(objective) if isinstance(objective, (float, int, np.floating, np.integer)) else None
    base.thrust = z
    return base
