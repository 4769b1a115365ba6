"""The QP of one step from the linearization: the condensed Hessian and gradient, the sparse
QP's changing numbers, and the normalized row of (12e).

The condensed QP is formed by recursions over the horizon rather than from the full
prediction matrix ``G`` (``dx_{k+1} = sum_{j<=k} G_kj w_j``, ``G_kj = A_k .. A_{j+1} B_j diag(r)``):

* ``Z_j = W_j + A_{j+1}^T Z_{j+1} A_{j+1}`` (backwards, ``Z_{N-1} = W_{N-1}``) gives the
  Hessian's blocks ``H_ij = 2 G_ji^T Z_j B_j diag(r)`` for ``i <= j``;
* ``v_j = W_j e_j + A_{j+1}^T v_{j+1}`` gives the gradient ``f_i = 2 diag(r) B_i^T v_i``,
  with ``e_k = x_bar_{k+1} - x_d,k+1 - sum_{j<=k} G_kj w_bar_j``;

so a step costs ``O(N^2)`` small products instead of the ``O(N^3)`` of ``G^T Qbar G``.
(Indices here count the states from ``x_1``: ``W_k`` weighs ``x_{k+1}``.) Every sum adds its
terms in the order of its index, one product at a time, starting from 0.0. The readable NumPy
reference is :class:`lmpc_cvx.formulation.condensed.CondensedQP` and :class:`~lmpc_cvx.formulation.sparse.SparseQP`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import HELPER, KERNEL, STAGE, njit
from .records import Box, Condensed, Costs, Linearization


@njit(**HELPER)
def predicted(G: Any, k: int, width: int, v: Any) -> Any:
    """``G_k v`` over the first ``width`` columns (the blocks ``G_kj``, ``j <= k``): a 6-tuple.

    The six sums run side by side, each adding its terms in the order of the column.
    """
    G0, G1, G2, G3, G4, G5 = G[k, 0], G[k, 1], G[k, 2], G[k, 3], G[k, 4], G[k, 5]
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    for c in range(width):
        w = v[c]
        s0 += G0[c] * w
        s1 += G1[c] * w
        s2 += G2[c] * w
        s3 += G3[c] * w
        s4 += G4[c] * w
        s5 += G5[c] * w
    return s0, s1, s2, s3, s4, s5


@njit(**STAGE)
def _backward_step(A: Any, W: Any, e: Any, Z: Any, v: Any, vn: Any, T: Any) -> None:
    """``Z <- W + A^T Z A`` and ``vn <- W e + A^T v`` (``T`` scratch)."""
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for c in range(6):
                acc += Z[a, c] * A[c, b]
            T[a, b] = acc
    for a in range(6):
        for b in range(6):
            acc = W[a, b]
            for c in range(6):
                acc += A[c, a] * T[c, b]
            Z[a, b] = acc
    for a in range(6):
        acc = 0.0
        for b in range(6):
            acc += W[a, b] * e[b] + A[b, a] * v[b]
        vn[a] = acc


@njit(**STAGE)
def _complete(H: Any, f: Any, Rbar2: Any, n: int, scale: float) -> bool:
    """``H`` symmetrized from its lower block triangle plus ``Rbar2``, checked finite, then ``H, f`` scaled.

    The diagonal blocks are symmetrized first; then one pass over the rows takes ``H_cd`` from
    the row itself left of its block's end, from row ``d`` (not yet passed) right of it. A
    product by 1.0 changes no bit. Returns whether ``H`` and ``f`` are finite (before scaling).
    """
    m = f.shape[0]
    for j in range(m // n):
        for i in range(n):
            for i2 in range(i + 1, n):
                s = 0.5 * (H[j * n + i, j * n + i2] + H[j * n + i2, j * n + i])
                H[j * n + i, j * n + i2] = s
                H[j * n + i2, j * n + i] = s
    finite = True
    for c in range(m):
        end = (c // n + 1) * n
        row, R_row = H[c], Rbar2[c]
        for d in range(end):
            h = row[d] + R_row[d]
            finite &= h - h == 0.0  # False for NaN and inf
            row[d] = h * scale
        for d in range(end, m):
            h = H[d, c] + R_row[d]
            finite &= h - h == 0.0
            row[d] = h * scale
        finite &= f[c] - f[c] == 0.0
        f[c] *= scale
    return finite


@njit(**HELPER)
def condense(lin: Linearization, us: Any, costs: Costs, box: Box, qp: Condensed, scale: float) -> bool:
    """The condensed QP's Hessian and gradient into ``qp`` (as :meth:`.CondensedQP.build` builds them).

    Parameters
    ----------
    lin : Linearization
        ``A_k``, ``B_k`` and the warm start's errors ``e_1 .. e_N``.
    us : ndarray, shape (N, n)
        The warm-start thrusts.
    costs : Costs
        The stage weights, ``Rbar2`` and ``q_u``.
    box : Box
        The thrust box.
    qp : Condensed
        Out: ``G``, ``w_bar``, ``H = 2 (G^T Qbar G + Rbar)`` and ``f = 2 G^T Qbar (e - G w_bar) + q_u``,
        both times ``scale``.
    scale : float
        The cost scale, applied after the check of finiteness.

    Returns
    -------
    bool
        Whether ``H`` and ``f`` are finite (before the scaling).
    """
    N, n = us.shape
    nx = qp.G.shape[1]  # 6, read at run time: a loop around a loop of run-time length is not unrolled
    A, Bd, radius, center = lin.A, lin.B, box.radius, box.center
    G, W, w_bar, H, f, q_u = qp.G, costs.W, qp.w_bar, qp.H, qp.f, costs.q_u
    for k in range(N):  # w_bar = (u_bar - c) / r, G_kk = B_k diag(r) and G_kj = A_k G_{k-1,j}
        for i in range(n):
            w_bar[k * n + i] = us[k, i] / radius[i] if box.symmetric else (us[k, i] - center[i]) / radius[i]
        for a in range(nx):
            for i in range(n):
                G[k, a, k * n + i] = Bd[k, a, i] * radius[i]
            for c in range(k * n):
                acc = 0.0
                for b in range(6):
                    acc += A[k, a, b] * G[k - 1, b, c]
                G[k, a, c] = acc
    e = np.empty((N, 6))  # the linearized errors e_k - G_k w_bar
    for k in range(N):
        s = predicted(G, k, (k + 1) * n, w_bar)
        for a in range(6):
            e[k, a] = lin.error[k, a] - s[a]
    Z = np.empty((6, 6))
    for a in range(6):
        for b in range(6):
            Z[a, b] = W[N - 1, a, b]
    v, vn, T, ZB = np.empty(6), np.empty(6), np.empty((6, 6)), np.empty((6, n))
    for a in range(6):
        acc = 0.0
        for b in range(6):
            acc += W[N - 1, a, b] * e[N - 1, b]
        v[a] = acc
    for j in range(N - 1, -1, -1):
        if j < N - 1:
            _backward_step(A[j + 1], W[j], e[j], Z, v, vn, T)
            v, vn = vn, v
        for a in range(nx):  # block row j: H_ji = 2 G_jj^T Z_j G_ji (i <= j), f_j = 2 G_jj^T v_j + q_u,j
            for i in range(n):
                acc = 0.0
                for b in range(6):
                    acc += Z[a, b] * G[j, b, j * n + i]
                ZB[a, i] = acc
        for i in range(n):
            for c in range((j + 1) * n):
                acc = 0.0
                for b in range(6):
                    acc += G[j, b, c] * ZB[b, i]
                H[j * n + i, c] = 2.0 * acc
            acc = 0.0
            for a in range(6):
                acc += G[j, a, j * n + i] * v[a]
            f[j * n + i] = 2.0 * acc + (q_u[j * n + i] if q_u.shape[0] > 0 else 0.0)
    return _complete(qp.H, qp.f, costs.Rbar2, n, scale)


@njit(**STAGE)
def contraction_row(g: Any, h_aux: Any, box: Box, row: Any) -> float:
    """(12e) in ``w_0``, normalized, as :func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`.

    Parameters
    ----------
    g, h_aux : ndarray, shape (n,)
        The row ``g(x)`` and the auxiliary thrust of (12e).
    box : Box
        The thrust box.
    row : ndarray, shape (n,)
        Out: ``g diag(r) / ||g diag(r)||`` (zero when ``g = 0``).

    Returns
    -------
    float
        ``g (h_aux - c) / ||g diag(r)||`` (``0.0`` when ``g = 0``).
    """
    n = g.shape[0]
    norm2 = 0.0
    for i in range(n):
        row[i] = g[i] * box.radius[i]
        norm2 += row[i] * row[i]
    norm = math.sqrt(norm2)
    if norm == 0.0:
        for i in range(n):
            row[i] = 0.0
        return 0.0
    rhs = 0.0
    for i in range(n):
        rhs += g[i] * (h_aux[i] if box.symmetric else h_aux[i] - box.center[i])
        row[i] /= norm
    return rhs / norm


@njit(**HELPER)
def sparse_values(lin: Linearization, us: Any, W: Any, box: Box, vals: Any, beq: Any, q: Any) -> None:
    """The sparse QP's changing numbers, as :meth:`~lmpc_cvx.formulation.sparse.SparseQP.build` (unscaled).

    Parameters
    ----------
    lin : Linearization
        ``A_k``, ``B_k`` and the warm start's errors.
    us : ndarray, shape (N, n)
        The warm-start thrusts.
    W : ndarray, shape (N, 6, 6)
        The stage weights.
    box : Box
        The thrust box.
    vals : ndarray
        Out: the constraint matrix's entries in the builder's order (before its CSC
        permutation), without the (12e) row's ``n`` entries at the end.
    beq : ndarray, shape (6N,)
        Out: ``B_k (c - u_bar_k)``.
    q : ndarray, shape (6N,) or longer
        Out: the state part of the gradient, ``2 W_k e_k``.
    """
    A, Bd, error = lin.A, lin.B, lin.error
    N, n = us.shape
    p = 0
    for k in range(N):
        for _ in range(6):
            vals[p] = 1.0
            p += 1
        if k > 0:
            for a in range(6):
                for b in range(6):
                    vals[p] = -A[k, a, b]
                    p += 1
        for a in range(6):
            for i in range(n):
                vals[p] = -(Bd[k, a, i] * box.radius[i])
                p += 1
    for k in range(N):
        for a in range(6):
            acc = 0.0
            for i in range(n):
                du = us[k, i] if box.symmetric else us[k, i] - box.center[i]
                acc += Bd[k, a, i] * du
            beq[k * 6 + a] = -acc
            acc = 0.0
            for b in range(6):
                acc += W[k, a, b] * error[k, b]
            q[k * 6 + a] = 2.0 * acc


@njit(**KERNEL)
def sparse_rows(vals: Any, perm: Any, data: Any, beq: Any, rhs: float, l: Any, u: Any) -> None:
    """The sparse QP's constraint arrays from :func:`sparse_values`' numbers, in one call.

    Parameters
    ----------
    vals : ndarray
        The constraint matrix's entries in the builder's order.
    perm : ndarray of int
        Per CSC entry, its place in ``vals``.
    data : ndarray
        Out: the CSC matrix's entries, ``vals[perm]``.
    beq : ndarray, shape (6N,)
        The dynamics' right-hand side: both sides of their rows.
    rhs : float
        The right-hand side of (12e)'s row, the upper side of the row after them.
    l, u : ndarray, shape (6N + 1,)
        Out: the rows' sides (the lower side of (12e)'s row is left as it is).
    """
    for i in range(data.shape[0]):
        data[i] = vals[perm[i]]
    nx = beq.shape[0]
    for i in range(nx):
        l[i] = beq[i]
        u[i] = beq[i]
    u[nx] = rhs
