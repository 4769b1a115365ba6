"""A solution's end: the planned thrusts, their linearized prediction, the objective, and the
accepting branch of the certification of the first thrust.

The readable reference: the thrusts of :meth:`~lmpc_cvx.formulation.condensed.CondensedQP.thrusts`
(``u_k = c + diag(r) w_k``, the same floating-point operations as
:meth:`~lmpc_cvx.ThrustBox.thrust`, so the certified thrust is bitwise the same), the states of
:meth:`~lmpc_cvx.formulation.condensed.CondensedQP.states`, the objective of :meth:`solvers.QP.objective`
and :func:`lmpc_cvx.control.certify.certify`, which decides every thrust this branch does not accept.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import HELPER, KERNEL, STAGE, njit
from .qp import predicted
from .records import Answer, Box, Condensed


@njit(**HELPER)
def thrusts_of(w: Any, offset: int, box: Box, thrusts: Any) -> None:
    """``u_k = c + diag(r) w_k`` of the normalized thrusts ``w = z[offset:]``, into ``thrusts`` ``(N, n)``."""
    N, n = thrusts.shape
    for k in range(N):
        for i in range(n):
            a = w[offset + k * n + i] * box.radius[i]
            thrusts[k, i] = a if box.symmetric else a + box.center[i]


@njit(**STAGE)
def certify_first(u0: Any, g: Any, h_aux: Any, box: Box, tolerances: Any, check: bool, u: Any) -> Any:
    """The accepting branch of :func:`~lmpc_cvx.control.certify.certify`; anything else is left to it.

    Parameters
    ----------
    u0 : ndarray, shape (n,)
        The candidate first thrust [N].
    g, h_aux : ndarray, shape (n,)
        (12e) at the measured state.
    box : Box
        The thrust box.
    tolerances : tuple of float
        ``(BOUND_PROJECTION_RTOL, CONTRACTION_RTOL)``: a bound excess up to the first times
        ``radius`` is clipped; (12e) holds to the second times ``sum |g_i| reach_i``.
    check : bool
        Whether (12e) is imposed.
    u : ndarray, shape (n,)
        Out: the candidate clipped to the box.

    Returns
    -------
    code : int
        0: accepted as it is; 1: accepted after clipping a rounding excess; 2: not accepted
        here (non-finite, out of the box, or (12e) not met: the full certification decides).
    violation : float
        ``g (u - h_aux)`` of the clipped candidate.
    scale : float
        ``sum |g_i| reach_i``.
    """
    bound_rtol, rtol = tolerances
    lower, upper = box.lower, box.upper
    clipped = False
    for i in range(u0.shape[0]):
        a = u0[i]
        if not math.isfinite(a):
            return 2, 0.0, 0.0
        excess = max(a - upper[i], lower[i] - a)
        if excess > bound_rtol * box.radius[i]:
            return 2, 0.0, 0.0
        if excess > 0.0:
            clipped = True
        u[i] = min(max(a, lower[i]), upper[i])
    violation = 0.0
    scale = 0.0
    for i in range(u0.shape[0]):
        violation += g[i] * (u[i] - h_aux[i])
        scale += abs(g[i]) * box.reach[i]
    if check and not violation <= rtol * scale:
        return 2, violation, scale
    return (1 if clipped else 0), violation, scale


@njit(**KERNEL)
def certified_first(u0: Any, g: Any, h_aux: Any, box: Box, tolerances: Any, check: bool, u: Any) -> Any:
    """:func:`certify_first`, compiled alone and cached: the entry for calls from Python.

    A stage (``inline="always"``) called from Python is compiled in every process, a second
    or two at the first call; the NMPC's steps and the LMPC's full certification call this
    entry instead, which a later process loads from the cache.
    """
    return certify_first(u0, g, h_aux, box, tolerances, check, u)


@njit(**KERNEL)
def finite(z: Any) -> bool:
    """Whether every entry of a solution ``z`` (1-D) is finite: the last check of an answer.

    Compiled, because in a closed loop it costs about a microsecond where a NumPy reduction
    (``math.isfinite(z.sum())``) costs several.
    """
    for i in range(z.shape[0]):
        if not math.isfinite(z[i]):
            return False
    return True


@njit(**STAGE)
def dense_objective(H: Any, f: Any, z: Any) -> float:
    """``0.5 z'Hz + f'z``, each row of ``H z`` summed in the order of its column."""
    m = z.shape[0]
    quad = 0.0
    lin = 0.0
    for r in range(m):
        acc = 0.0
        for j in range(m):
            acc += H[r, j] * z[j]
        quad += z[r] * acc
        lin += f[r] * z[r]
    return 0.5 * quad + lin


@njit(**HELPER)
def sparse_objective(P_data: Any, P_indices: Any, P_indptr: Any, q: Any, z: Any) -> float:
    """``0.5 z'Pz + q'z`` for ``P`` in CSC form (both triangles stored)."""
    quad = 0.0
    lin = 0.0
    for j in range(z.shape[0]):
        zj = z[j]
        for p in range(P_indptr[j], P_indptr[j + 1]):
            quad += P_data[p] * z[P_indices[p]] * zj
        lin += q[j] * zj
    return 0.5 * quad + lin


@njit(**STAGE)
def condensed_plan(z: Any, box: Box, x_bar: Any, qp: Condensed, out: Answer) -> None:
    """The plan of a condensed solution ``z = w``: thrusts and ``x_bar_0``, ``x_bar_k + G_k (w - w_bar)``."""
    m = z.shape[0]
    thrusts_of(z, m - m, box, out.thrusts)  # a run-time 0: the int64 offset of sparse_plan, one compiled thrusts_of
    G, states = qp.G, out.states
    N, nx = G.shape[0], x_bar.shape[1]
    for a in range(nx):
        states[0, a] = x_bar[0, a]
    n = m // N
    dw = np.empty(m)
    for c in range(m):
        dw[c] = z[c] - qp.w_bar[c]
    for k in range(N):
        s = predicted(G, k, (k + 1) * n, dw)  # G_kj = 0 for j > k
        for a in range(nx):
            states[k + 1, a] = x_bar[k + 1, a] + s[a]


@njit(**HELPER)
def sparse_plan(z: Any, box: Box, x_bar: Any, out: Answer) -> None:
    """The plan of a sparse solution ``z = (dx_1 .. dx_N, w_0 .. w_{N-1})``: thrusts and ``x_bar_k + dx_k``."""
    N, nx = x_bar.shape[0] - 1, x_bar.shape[1]
    thrusts_of(z, N * nx, box, out.thrusts)
    states = out.states
    for a in range(nx):
        states[0, a] = x_bar[0, a]
    for k in range(N):
        for a in range(nx):
            states[k + 1, a] = x_bar[k + 1, a] + z[k * nx + a]
