"""Whether an answer a solver calls optimal meets the tolerance its backend was given.

Some solvers report success for answers that miss the requested tolerance. OSQP keeps a
polished point when its residuals beat ADMM's, whatever its duality gap (measured: gaps of
1e-4 to 2e-3 at ``eps_abs = 1e-6, eps_rel = 0`` on 36 of 300 random MPC QPs); HiGHS's
active-set QP solver stops on its own measures of a regularized problem (stationarity
errors of 1e-7 at a tolerance of 1e-9). A backend with ``verifies_optimal`` (OSQP, HiGHS and
cvxpy's OSQP) checks each ``OPTIMAL`` answer here, with OSQP's criteria and its scaling of
the relative parts (the measures of :mod:`solvers.qp`)::

    primal residual <= eps_abs + eps_rel max(||A z||, ||z||)
    dual residual   <= eps_abs + eps_rel max(||P z||, ||A'y||, ||y_bounds||, ||q||)
    duality gap     <= eps_abs + eps_rel max(|z'P z|, |q'z|, |support terms|)

(infinity norms), each with the factor :data:`SLACK`, and reports a miss as
``OPTIMAL_INACCURATE``, naming the measure. Without multipliers only the primal residual
is checked.
"""

from __future__ import annotations

import numpy as np

from .problem import QP
from .solution import QPSolution, Status

__all__ = ["SLACK", "shortfall", "verified"]

#: a measure may exceed its tolerance by this factor: residuals defined slightly otherwise
#: than by the solver (the bound rows, the norms of the scaling) and rounding do not count
SLACK = 10.0


def _support(lo: np.ndarray, hi: np.ndarray, y: np.ndarray) -> float:
    """``sum(hi max(y, 0) + lo min(y, 0))`` over the finite sides (the dual cost terms)."""
    up, down = np.isfinite(hi), np.isfinite(lo)
    return float(hi[up] @ np.maximum(y[up], 0.0) + lo[down] @ np.minimum(y[down], 0.0))


def shortfall(
    qp: QP, z: np.ndarray, y: np.ndarray | None, y_bounds: np.ndarray | None, eps_abs: float, eps_rel: float
) -> str | None:
    """The first measure by which ``(z, y, y_bounds)`` misses the tolerance, or ``None``.

    Parameters
    ----------
    qp : QP
        The problem.
    z : ndarray, shape (n,)
        The primal answer, finite.
    y, y_bounds : ndarray or None
        The multipliers of the rows and of the bounds (:mod:`solvers.qp`'s convention);
        ``None`` counts as zero, and without ``y`` only the primal residual is checked.
    eps_abs, eps_rel : float
        The tolerances the backend was given.

    Returns
    -------
    str or None
        For example ``"duality gap 1.3e-04 > 10 x tolerance 1e-06"``.
    """
    Az = qp.A @ z
    lb, ub = qp.bounds()
    primal = 0.0
    for excess in (qp.l - Az, Az - qp.u, lb - z, z - ub):
        if excess.size:
            primal = max(primal, float(np.max(excess)))
    scale = max(_norm(Az), _norm(z))
    found = _compare("primal residual", primal, eps_abs + eps_rel * scale)
    if found is not None or y is None:
        return found
    Pz = qp.P @ z
    Aty = qp.A.T @ y
    r = Pz + qp.q + Aty
    support = _support(qp.l, qp.u, y)
    if y_bounds is not None:
        r = r + y_bounds
        support += _support(lb, ub, y_bounds)
    scale = max(_norm(Pz), _norm(Aty), _norm(qp.q), 0.0 if y_bounds is None else _norm(y_bounds))
    found = _compare("dual residual", _norm(r), eps_abs + eps_rel * scale)
    if found is not None:
        return found
    zPz, qz = float(z @ Pz), float(qp.q @ z)
    gap = abs(zPz + qz + support)
    return _compare("duality gap", gap, eps_abs + eps_rel * max(abs(zPz), abs(qz), abs(support)))


def _norm(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0


def _compare(measure: str, value: float, tolerance: float) -> str | None:
    if value <= SLACK * tolerance:
        return None
    return f"{measure} {value:.2g} > {SLACK:g} x tolerance {tolerance:.2g}"


def verified(qp: QP, sol: QPSolution, eps_abs: float, eps_rel: float) -> QPSolution:
    """``sol``, made ``OPTIMAL_INACCURATE`` if it is called optimal but misses the tolerance.

    The measure it misses is appended to the message; the check never raises (a failure of
    it is a miss, explained).

    Parameters
    ----------
    qp : QP
        The problem.
    sol : QPSolution
        The backend's answer (changed in place).
    eps_abs, eps_rel : float
        The tolerances of :func:`shortfall`.

    Returns
    -------
    QPSolution
        ``sol``.
    """
    if sol.status is Status.OPTIMAL and sol.x is not None:
        try:
            miss = shortfall(qp, sol.x, sol.y, sol.y_bounds, eps_abs, eps_rel)
        except Exception as exc:  # the check must not turn an answer into a crash
            miss = f"the accuracy check failed ({type(exc).__name__}: {exc})"
        if miss is not None:
            sol.status = Status.OPTIMAL_INACCURATE
            sol.message = f"{sol.message}; {miss}" if sol.message else miss
    return sol
