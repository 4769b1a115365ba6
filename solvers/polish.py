r"""A QP's approximate solution refined on the active set it reveals (a polish, as OSQP's).

An interior-point or first-order answer satisfies the optimality conditions to its tolerance
only: it sits a little inside its active constraints, and along weakly curved directions its
error is the dual residual over the curvature, which can be orders of magnitude above the
rounding level. :func:`polished` reads the active set off the point (a bound or a side of a
row within :data:`ACTIVE` of it, every equality row), solves the equality-constrained QP on it,
the KKT system

.. math::

    \begin{bmatrix} P_{FF} & A_{aF}^T \\ A_{aF} & 0 \end{bmatrix}
    \begin{bmatrix} z_F \\ y_a \end{bmatrix} =
    \begin{bmatrix} -q_F - P_{FX} z_X \\ b_a - A_{aX} z_X \end{bmatrix}

(``F`` the free variables, ``X`` those fixed at an active bound, ``a`` the active rows and
``b_a`` their active sides), and accepts the result if it is optimal for the QP: within the
other constraints, with multipliers of the active ones of the right sign (the dual convention
of :mod:`solvers.qp`). Otherwise the active set is corrected as a primal-dual active-set method
does (the violated constraints added, the wrong-signed ones released) and solved again, up to
:data:`ROUNDS` times. A point it cannot make optimal gives ``None``: keep the solver's answer.

For a strictly convex QP an optimal active set determines the solution, so the polished point
is the solution to the accuracy of one linear solve, whatever tolerance the point was found
to. Dense QPs are polished by one compiled kernel (about 10 us for 60 variables), sparse ones
with SciPy's sparse LU.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._compiled import njit
from .problem import QP

__all__ = ["ACTIVE", "ROUNDING", "ROUNDS", "polished"]

#: a side within this distance of the point (relative to ``max(1, |side|)``) is taken as active
ACTIVE = 1e-6
#: the active sets tried (the first read off the point, then each corrected)
ROUNDS = 4
#: the violation of an inactive side, and the wrong sign of an active side's multiplier, that
#: count as rounding (relative to the side's size and to the largest gradient or multiplier)
ROUNDING = 1e-12

# the state of a side: inactive, the upper side active, the lower side active, an equality
_FREE, _UPPER, _LOWER, _EQUAL = 0, 1, 2, 3


def polished(qp: QP, z: np.ndarray) -> np.ndarray | None:
    """The solution of ``qp`` on the active set that ``z`` reveals, if that set is optimal.

    Parameters
    ----------
    qp : QP
        The problem (dense or sparse ``P`` and ``A``).
    z : ndarray, shape (n,)
        An approximate solution (a solver's answer).

    Returns
    -------
    ndarray or None
        The polished solution (a new array), or ``None`` if no active set tried was optimal
        (or its KKT system was singular). A side further than :data:`ACTIVE` from an answer
        of a first-order solver at a loose tolerance may need more corrections than
        :data:`ROUNDS` (OSQP at ``eps = 1e-6`` on 1 of 10 random MPC QPs of 144-234 variables).
    """
    lb, ub = qp.bounds()
    z = np.ascontiguousarray(z, dtype=float)
    if sp.issparse(qp.P) or sp.issparse(qp.A):
        return _polished_sparse(qp, z, lb, ub)
    P, A = np.ascontiguousarray(qp.P, dtype=float), np.ascontiguousarray(qp.A, dtype=float)
    out = np.empty_like(z)
    if _polish_dense(P, qp.q, A, qp.l, qp.u, lb, ub, z, out, ACTIVE, ROUNDING, ROUNDS):
        return out
    return None


@njit(cache=True)
def _side_states(values: Any, lower: Any, upper: Any, active: float, states: Any) -> None:
    """The sides of ``lower <= values <= upper`` within ``active`` (relative) of the values."""
    for i in range(values.shape[0]):
        lo, hi, v = lower[i], upper[i], values[i]
        if lo == hi:
            states[i] = _EQUAL
        elif hi < np.inf and abs(hi - v) <= active * max(1.0, abs(hi)):
            states[i] = _UPPER
        elif lo > -np.inf and abs(v - lo) <= active * max(1.0, abs(lo)):
            states[i] = _LOWER
        else:
            states[i] = _FREE


@njit(cache=True)
def _corrected(
    states: Any, values: Any, lower: Any, upper: Any, multipliers: Any, rounding: float, size: float
) -> bool:
    """The primal-dual active-set correction of ``states``; whether it changed any."""
    changed = False
    for i in range(values.shape[0]):
        s, v, lo, hi, y = states[i], values[i], lower[i], upper[i], multipliers[i]
        if s == _FREE and hi < np.inf and v - hi > rounding * max(1.0, abs(hi)):
            states[i], changed = _UPPER, True
        elif s == _FREE and lo > -np.inf and lo - v > rounding * max(1.0, abs(lo)):
            states[i], changed = _LOWER, True
        elif (s == _UPPER and y < -rounding * size) or (s == _LOWER and y > rounding * size):
            states[i], changed = _FREE, True
    return changed


@njit(cache=True)
def _polish_dense(
    P: Any,
    q: Any,
    A: Any,
    l: Any,
    u: Any,
    lb: Any,
    ub: Any,
    z: Any,
    out: Any,
    active: float,
    rounding: float,
    rounds: int,
) -> bool:
    """:func:`polished` for dense ``P`` and ``A``: the polished point into ``out``; whether it was found."""
    n, m = z.shape[0], A.shape[0]
    vs, rs = np.empty(n, np.int64), np.empty(m, np.int64)
    _side_states(z, lb, ub, active, vs)
    _side_states(A @ z, l, u, active, rs)
    scale = 1.0
    for j in range(n):
        scale = max(scale, abs(q[j]))
    y, yb = np.zeros(m), np.zeros(n)
    free, rows = np.empty(n, np.int64), np.empty(m, np.int64)
    for _ in range(rounds):
        nf = na = 0
        for j in range(n):
            if vs[j] == _FREE:
                free[nf], nf = j, nf + 1
            out[j] = 0.0 if vs[j] == _FREE else (ub[j] if vs[j] == _UPPER else lb[j])
        for i in range(m):
            if rs[i] != _FREE and _touches(A, i, free, nf):  # a row on fixed variables only is their bounds'
                rows[na], na = i, na + 1
        K = np.zeros((nf + na, nf + na))
        rhs = np.empty(nf + na)
        fixed_P = P @ out  # the fixed variables' part (the free ones are 0 in out)
        fixed_A = A @ out
        for a in range(nf):
            rhs[a] = -q[free[a]] - fixed_P[free[a]]
            for b in range(nf):
                K[a, b] = P[free[a], free[b]]
            for b in range(na):
                K[a, nf + b] = A[rows[b], free[a]]
                K[nf + b, a] = A[rows[b], free[a]]
        for b in range(na):
            i = rows[b]
            rhs[nf + b] = (u[i] if rs[i] != _LOWER else l[i]) - fixed_A[i]
        solution = rhs.copy()
        if nf + na > 0:
            try:
                solution[:] = np.linalg.solve(K, rhs)
            except Exception:  # a singular system
                return False
        for a in range(nf):
            out[free[a]] = solution[a]
        y[:] = 0.0
        for b in range(na):
            y[rows[b]] = solution[nf + b]
        g = P @ out + q + A.T @ y  # the bounds' multipliers: P z + q + A'y + y_bounds = 0
        for j in range(n):
            yb[j] = 0.0 if vs[j] == _FREE else -g[j]
        if not np.all(np.isfinite(out)):
            return False
        size = max(scale, np.max(np.abs(yb)), np.max(np.abs(y)) if m else 0.0)
        Az = A @ out
        changed_vars = _corrected(vs, out, lb, ub, yb, rounding, size)
        changed_rows = _corrected(rs, Az, l, u, y, rounding, size)
        if not changed_vars and not changed_rows:
            return _within(Az, l, u, rounding)  # the active rows left out of the system too
    return False


@njit(cache=True)
def _touches(A: Any, i: int, free: Any, nf: int) -> bool:
    """Whether row ``i`` of ``A`` has a nonzero entry on a free variable."""
    for a in range(nf):
        if A[i, free[a]] != 0.0:
            return True
    return False


@njit(cache=True)
def _within(values: Any, lower: Any, upper: Any, rounding: float) -> bool:
    """Whether ``lower <= values <= upper`` holds to rounding (relative to the sides' sizes)."""
    for i in range(values.shape[0]):
        hi, lo = upper[i], lower[i]
        if hi < np.inf and values[i] - hi > rounding * max(1.0, abs(hi)):
            return False
        if lo > -np.inf and lo - values[i] > rounding * max(1.0, abs(lo)):
            return False
    return True


def _polished_sparse(qp: QP, z: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
    """:func:`polished` for a sparse ``P`` or ``A``: the same rounds, the KKT system by sparse LU."""
    P, A = sp.csr_matrix(qp.P), sp.csr_matrix(qp.A)
    vs, rs = np.empty(qp.n, np.int64), np.empty(qp.m, np.int64)
    _side_states(z, lb, ub, ACTIVE, vs)
    _side_states(A @ z, qp.l, qp.u, ACTIVE, rs)
    scale = max(1.0, float(np.max(np.abs(qp.q))))
    for _ in range(ROUNDS):
        free = vs == _FREE
        rows = (rs != _FREE) & (abs(A)[:, free].sum(axis=1).A1 > 0.0)  # a row on fixed variables only is their bounds'
        out = np.where(vs == _UPPER, ub, np.where(vs == _FREE, 0.0, lb))
        side = np.where(rs == _LOWER, qp.l, qp.u)[rows]
        Pf, Af = P[free][:, free], A[rows][:, free]
        rhs = np.concatenate((-qp.q[free] - (P @ out)[free], side - (A @ out)[rows]))
        K = sp.bmat([[Pf, Af.T], [Af, None]], format="csc") if rows.any() else sp.csc_matrix(Pf)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)  # a singular system: NaN, refused below
            try:
                solution = np.asarray(spla.spsolve(K, rhs), dtype=float).reshape(-1)
            except RuntimeError:  # a singular system
                return None
        if not np.all(np.isfinite(solution)):
            return None
        nf = int(free.sum())
        out[free] = solution[:nf]
        y = np.zeros(qp.m)
        y[rows] = solution[nf:]
        yb = np.where(free, 0.0, -(P @ out + qp.q + A.T @ y))
        size = max(scale, float(np.max(np.abs(yb))), float(np.max(np.abs(y), initial=0.0)))
        Az = A @ out
        changed_vars = _corrected(vs, out, lb, ub, yb, ROUNDING, size)
        changed_rows = _corrected(rs, Az, qp.l, qp.u, y, ROUNDING, size)
        if not changed_vars and not changed_rows:
            return out if _within(Az, qp.l, qp.u, ROUNDING) else None
    return None
