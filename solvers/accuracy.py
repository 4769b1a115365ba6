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

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._compiled import njit
from .problem import QP
from .solution import QPSolution, Status

__all__ = ["SLACK", "shortfall", "verified"]

#: a measure may exceed its tolerance by this factor: residuals defined slightly otherwise
#: than by the solver (the bound rows, the norms of the scaling) and rounding do not count
SLACK = 10.0


@njit(cache=True)
def _measures(
    duals: bool, z: Any, y: Any, yb: Any, Az: Any, Pz: Any, Aty: Any, q: Any, l: Any, u: Any, lb: Any, ub: Any
) -> tuple[float, float, float, float, float, float, float]:
    """The measures and their scales in one pass (without ``duals``, the primal ones only).

    Returns the primal residual and its scale, the dual residual and its scale, ``z'Pz``,
    ``q'z`` and the support terms ``sum(hi max(y, 0) + lo min(y, 0))`` over finite sides.
    """
    primal = scale_p = 0.0
    for i in range(Az.shape[0]):
        primal = max(primal, l[i] - Az[i], Az[i] - u[i])
        scale_p = max(scale_p, abs(Az[i]))
    dual = scale_d = zPz = qz = support = 0.0
    for j in range(z.shape[0]):
        primal = max(primal, lb[j] - z[j], z[j] - ub[j])
        scale_p = max(scale_p, abs(z[j]))
        zPz += z[j] * Pz[j]
        qz += q[j] * z[j]
    if duals:
        for i in range(y.shape[0]):
            if y[i] > 0.0 and u[i] < math.inf:
                support += u[i] * y[i]
            elif y[i] < 0.0 and l[i] > -math.inf:
                support += l[i] * y[i]
        for j in range(z.shape[0]):
            r = Pz[j] + q[j] + Aty[j] + yb[j]
            scale_d = max(scale_d, abs(Pz[j]), abs(Aty[j]), abs(q[j]), abs(yb[j]))
            if yb[j] > 0.0 and ub[j] < math.inf:
                support += ub[j] * yb[j]
            elif yb[j] < 0.0 and lb[j] > -math.inf:
                support += lb[j] * yb[j]
            dual = max(dual, abs(r))
    return primal, scale_p, dual, scale_d, zPz, qz, support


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
    lb, ub = qp.bounds()
    z = _float(z)
    duals = y is not None
    y = _float(y) if duals else np.zeros(qp.m)
    Az, Aty = _products(qp.A, z, y, duals)
    Pz = _float(qp.P @ z)
    yb = _float(y_bounds) if duals and y_bounds is not None else np.zeros(qp.n)
    primal, scale_p, dual, scale_d, zPz, qz, support = _measures(
        duals, z, y, yb, Az, Pz, Aty, _float(qp.q), _float(qp.l), _float(qp.u), _float(lb), _float(ub)
    )
    found = _compare("primal residual", primal, eps_abs + eps_rel * scale_p)
    if found is not None or not duals:
        return found
    found = _compare("dual residual", dual, eps_abs + eps_rel * scale_d)
    if found is not None:
        return found
    gap_scale = max(abs(zPz), abs(qz), abs(support))
    return _compare("duality gap", abs(zPz + qz + support), eps_abs + eps_rel * gap_scale)


def _products(A: Any, z: np.ndarray, y: np.ndarray, duals: bool) -> tuple[np.ndarray, np.ndarray]:
    """``A z`` and ``A'y`` (zeros without ``duals``); compiled for a CSC ``A``."""
    if sp.issparse(A) and A.format == "csc":
        Az, Aty = np.zeros(A.shape[0]), np.zeros(A.shape[1])
        _csc_products(A.indptr, A.indices, _float(A.data), z, y, Az, Aty)
        return Az, Aty
    return _float(A @ z), (_float(y @ A) if duals and y.size else np.zeros(z.shape[0]))


@njit(cache=True)
def _csc_products(indptr: Any, indices: Any, data: Any, z: Any, y: Any, Az: Any, Aty: Any) -> None:
    for j in range(indptr.shape[0] - 1):
        zj, total = z[j], 0.0
        for k in range(indptr[j], indptr[j + 1]):
            Az[indices[k]] += data[k] * zj
            total += data[k] * y[indices[k]]
        Aty[j] = total


def _float(v: Any) -> np.ndarray:
    """``v`` as a contiguous float64 vector (a view when it is one)."""
    return np.ascontiguousarray(np.asarray(v, dtype=np.float64).reshape(-1))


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
