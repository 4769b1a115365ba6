"""Compiled kernels of one LMPC step's end: the plan and the certified first thrust of a QP solution (Numba).

The readable reference is NumPy again: the thrusts of
:meth:`~lmpc_cvx.formulation.CondensedQP.thrusts` (``u_k = c + diag(r) w_k``), the
linearized states of :meth:`~lmpc_cvx.formulation.CondensedQP.states` and
:meth:`~lmpc_cvx.formulation.SparseQP.states`, the objective of
:meth:`solvers.QP.objective` and the accepting branch of :func:`~lmpc_cvx.certify.certify`
(:func:`~lmpc_cvx.compiled_qp.certify_first`). The thrusts are computed with the same
floating-point operations as :meth:`~lmpc_cvx.thrust.ThrustBox.thrust`, so the certified
thrust is bitwise the one of the readable route; the states and the objective are sums in
another order (equal to about 1e-15 relative).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .compiled import njit as njit
from .compiled_qp import _predicted, certify_first


@njit(cache=True)
def _thrusts(w: Any, offset: int, radius: Any, center: Any, symmetric: bool, thrusts: Any) -> None:
    """``u_k = c + diag(r) w_k`` of the normalized thrusts ``w = z[offset:]``, into ``thrusts`` ``(N, n)``."""
    N, n = thrusts.shape
    for k in range(N):
        for i in range(n):
            a = w[offset + k * n + i] * radius[i]
            thrusts[k, i] = a if symmetric else a + center[i]


@njit(cache=True)
def finish_condensed(
    z: Any,
    h_aux: Any,
    check: bool,
    bound_rtol: float,
    rtol: float,
    thrusts: Any,
    states: Any,
    thrust: Any,
    g: Any,
    lower: Any,
    upper: Any,
    reach: Any,
    x_bar: Any,
    radius: Any,
    center: Any,
    symmetric: bool,
    G: Any,
    w_bar: Any,
    H: Any,
    f: Any,
) -> Any:
    """The plan, the objective and the certified first thrust of a condensed QP's solution.

    Parameters
    ----------
    z : ndarray, shape (nN,)
        The solution ``w = (w_0, .., w_{N-1})``.
    h_aux : ndarray, shape (n,)
        The auxiliary thrust of (12e).
    check : bool
        Whether (12e) is imposed.
    bound_rtol, rtol : float
        ``BOUND_PROJECTION_RTOL`` and ``CONTRACTION_RTOL``.
    thrusts : ndarray, shape (N, n)
        Out: the planned thrusts [N].
    states : ndarray, shape (N + 1, 6)
        Out: the linearized prediction ``x_bar_0``, ``x_bar_k + G_k (w - w_bar)``.
    thrust : ndarray, shape (n,)
        Out: the first thrust clipped to the box (see :func:`~lmpc_cvx.compiled_qp.certify_first`).
    g : ndarray, shape (n,)
        The row of (12e) at the measured state.
    lower, upper, reach : ndarray, shape (n,)
        The box's bounds and ``max(|lower|, upper)``.
    x_bar : ndarray, shape (N + 1, 6)
        The warm start's states.
    radius, center : ndarray, shape (n,)
        The thrust box's half-widths and center.
    symmetric : bool
        Whether the box is symmetric (``c = 0``).
    G : ndarray, shape (N, 6, nN)
        The prediction matrix of the QP (``dx_{k+1} = G_k (w - w_bar)``; its blocks ``G_kj``
        with ``j > k`` are zero and not read).
    w_bar : ndarray, shape (nN,)
        The warm start's normalized thrusts.
    H, f : ndarray
        The QP's Hessian and gradient (as solved, cost-scaled).

    Returns
    -------
    code : int
        0 or 1: accepted (1 after clipping a rounding excess); 2: left to
        :func:`~lmpc_cvx.certify.certify`.
    violation, scale : float
        ``g (u_0 - h_aux)`` and ``sum |g_i| reach_i``.
    objective : float
        ``0.5 z'Hz + f'z``.
    """
    m = z.shape[0]
    _thrusts(z, 0, radius, center, symmetric, thrusts)
    N = G.shape[0]
    nx = x_bar.shape[1]
    for a in range(nx):
        states[0, a] = x_bar[0, a]
    n = m // N
    dw = np.empty(m)
    for c in range(m):
        dw[c] = z[c] - w_bar[c]
    for k in range(N):
        s = _predicted(G, k, (k + 1) * n, dw)  # G_kj = 0 for j > k
        for a in range(nx):
            states[k + 1, a] = x_bar[k + 1, a] + s[a]
    quad = 0.0
    lin = 0.0
    i = 0
    while i + 4 <= m:  # four rows of H z side by side, each summed in the order of j
        H0, H1, H2, H3 = H[i], H[i + 1], H[i + 2], H[i + 3]
        a0 = a1 = a2 = a3 = 0.0
        for j in range(m):
            zj = z[j]
            a0 += H0[j] * zj
            a1 += H1[j] * zj
            a2 += H2[j] * zj
            a3 += H3[j] * zj
        for k, acc in ((0, a0), (1, a1), (2, a2), (3, a3)):
            quad += z[i + k] * acc
            lin += f[i + k] * z[i + k]
        i += 4
    for r in range(i, m):
        acc = 0.0
        for j in range(m):
            acc += H[r, j] * z[j]
        quad += z[r] * acc
        lin += f[r] * z[r]
    code, violation, scale = certify_first(
        thrusts[0], g, h_aux, lower, upper, radius, reach, bound_rtol, rtol, check, thrust
    )
    return code, violation, scale, 0.5 * quad + lin


@njit(cache=True)
def finish_sparse(
    z: Any,
    h_aux: Any,
    check: bool,
    bound_rtol: float,
    rtol: float,
    thrusts: Any,
    states: Any,
    thrust: Any,
    g: Any,
    lower: Any,
    upper: Any,
    reach: Any,
    x_bar: Any,
    radius: Any,
    center: Any,
    symmetric: bool,
    P_data: Any,
    P_indices: Any,
    P_indptr: Any,
    q: Any,
) -> Any:
    """:func:`finish_condensed` for a sparse QP's solution ``(dx_1, .., dx_N, w_0, .., w_{N-1})``.

    Parameters
    ----------
    z : ndarray, shape ((6 + n) N,)
        The solution.
    h_aux, check, bound_rtol, rtol, thrusts, states, thrust, g, lower, upper, reach
        As :func:`finish_condensed`.
    x_bar : ndarray, shape (N + 1, 6)
        The warm start's states (``x_k = x_bar_k + dx_k``).
    radius, center, symmetric
        The thrust box (see :func:`finish_condensed`).
    P_data, P_indices, P_indptr : ndarray
        The QP's Hessian in CSC form (as solved, cost-scaled).
    q : ndarray
        The QP's gradient.

    Returns
    -------
    code : int
    violation, scale, objective : float
        As :func:`finish_condensed`.
    """
    N, nx = x_bar.shape[0] - 1, x_bar.shape[1]
    offset = N * nx
    _thrusts(z, offset, radius, center, symmetric, thrusts)
    for a in range(nx):
        states[0, a] = x_bar[0, a]
    for k in range(N):
        for a in range(nx):
            states[k + 1, a] = x_bar[k + 1, a] + z[k * nx + a]
    quad = 0.0
    lin = 0.0
    for j in range(z.shape[0]):
        zj = z[j]
        for p in range(P_indptr[j], P_indptr[j + 1]):
            quad += P_data[p] * z[P_indices[p]] * zj
        lin += q[j] * zj
    code, violation, scale = certify_first(
        thrusts[0], g, h_aux, lower, upper, radius, reach, bound_rtol, rtol, check, thrust
    )
    return code, violation, scale, 0.5 * quad + lin
