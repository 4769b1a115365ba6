"""Compiled kernels of one LMPC step's data, from the measured state to the QP's numbers (Numba).

The readable reference of every formula here is in NumPy: the reference (7)-(10) in
:func:`lmpc_cvx.reference.augmented_reference`, the warm start in
:func:`lmpc_cvx.formulation.rollout`, the Jacobians in
:meth:`lmpc_cvx.VehicleModel.discrete_jacobians` and the QPs in
:class:`~lmpc_cvx.formulation.CondensedQP` and :class:`~lmpc_cvx.formulation.SparseQP`. The
kernels write into buffers that :class:`lmpc_cvx.steppath.StepPath` allocates once per
controller, and the tests compare them with the reference to 1e-12.

The condensed QP is formed by recursions over the horizon rather than from the full
prediction matrix ``G`` (``dx_{k+1} = sum_{j<=k} G_kj w_j``, ``G_kj = A_k .. A_{j+1} B_j diag(r)``):

* ``Z_j = W_j + A_{j+1}^T Z_{j+1} A_{j+1}`` (backwards, ``Z_{N-1} = W_{N-1}``) gives the
  Hessian's blocks ``H_ij = 2 G_ji^T Z_j B_j diag(r)`` for ``i <= j``;
* ``v_j = W_j e_j + A_{j+1}^T v_{j+1}`` gives the gradient ``f_i = 2 diag(r) B_i^T v_i``,
  with ``e_k = x_bar_{k+1} - x_d,k+1 - sum_{j<=k} G_kj w_bar_j``;

so a step costs ``O(N^2)`` small products instead of the ``O(N^3)`` of ``G^T Qbar G``.
(Indices here count the states from ``x_1``: ``W_k`` weighs ``x_{k+1}``.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .compiled import _wrap, jacobians_into, law_into, rollout_into
from .compiled import njit as njit


@njit(cache=True)
def augment(D: Any, eta: Any, eta1: Any, eta2: Any, state: Any) -> float:
    """Eq. (7)-(10) of the reference over the horizon, as :func:`~lmpc_cvx.reference.augmented_reference`.

    Parameters
    ----------
    D : ndarray, shape (4, N + 1, 2)
        The position ``p_d`` and its first three derivatives at ``t_0 .. t_N``.
    eta, eta1, eta2 : ndarray, shape (N + 1, 3)
        Out: ``eta_d``, ``eta_d'``, ``eta_d''``.
    state : ndarray, shape (N + 1, 6)
        Out: ``x_d = [eta_d, u_d, 0, r_d]``.

    Returns
    -------
    float
        The smallest squared speed ``||p_d'||^2`` over the horizon.
    """
    slowest = math.inf
    for k in range(D.shape[1]):
        dx, dy = D[1, k, 0], D[1, k, 1]
        ddx, ddy = D[2, k, 0], D[2, k, 1]
        speed2 = dx * dx + dy * dy
        slowest = min(slowest, speed2)
        inv2 = 1.0 / speed2
        cross = dx * ddy - dy * ddx
        dot = dx * ddx + dy * ddy
        r_d = cross * inv2
        eta[k, 0], eta[k, 1], eta[k, 2] = D[0, k, 0], D[0, k, 1], math.atan2(dy, dx)
        eta1[k, 0], eta1[k, 1], eta1[k, 2] = dx, dy, r_d
        eta2[k, 0], eta2[k, 1] = ddx, ddy
        eta2[k, 2] = (dx * D[3, k, 1] - dy * D[3, k, 0]) * inv2 - 2.0 * dot * cross * inv2 * inv2
        state[k, 0], state[k, 1], state[k, 2] = eta[k, 0], eta[k, 1], eta[k, 2]
        state[k, 3], state[k, 4], state[k, 5] = math.sqrt(speed2), 0.0, r_d
    return slowest


@njit(cache=True)
def predict(
    x: Any,
    eta: Any,
    eta1: Any,
    eta2: Any,
    dt: float,
    rk4: bool,
    Kp: Any,
    Kd: Any,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    Bp: Any,
    lower: Any,
    upper: Any,
    plan: Any,
    h: Any,
    g: Any,
    h_sat: Any,
    xs: Any,
    us: Any,
) -> Any:
    """The law (23) at the measured state and the warm start, as :func:`~lmpc_cvx.formulation.rollout`.

    ``h(x)``, ``g(x) = s^T R(psi) B`` and ``h_sat(x)`` at ``x`` with the reference at ``t_0``;
    then ``x_bar_0 = x``, ``x_bar_{k+1} = F(x_bar_k, u_bar_k)`` with ``u_bar_0 = h_sat(x)``
    and ``u_bar_k = h_sat(x_bar_k)`` (or the clipped ``plan`` when one is given).

    Parameters
    ----------
    x : ndarray, shape (6,)
        The measured state.
    eta, eta1, eta2 : ndarray, shape (N + 1, 3)
        The reference and its derivatives at ``t_0 .. t_N``.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    Kp, Kd : ndarray, shape (3, 3)
        The gains of the law.
    M, Minv, Dl, Dq, cor, B, Bp : arrays and bool
        The model's numbers (:func:`lmpc_cvx.compiled.vehicle_arrays`).
    lower, upper : ndarray, shape (n,)
        The thrust box.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out (clipped); empty: under ``h_sat``.
    h, g, h_sat : ndarray, shape (n,)
        Out: the law's thrust, the row of (12e) and the saturated thrust at ``x``.
    xs : ndarray, shape (N + 1, 6)
        Out: the warm-start states.
    us : ndarray, shape (N, n)
        Out: the warm-start thrusts.

    Returns
    -------
    fastest : float
        The largest speed ``|nu|`` along the warm start, ``x`` included (NaN if it is not finite).
    finite : bool
        Whether ``h(x)`` and ``g(x)`` are finite (else nothing else was computed).
    """
    n = B.shape[1]
    law_into(x, eta[0], eta1[0], eta2[0], Kp, Kd, M, Dl, Dq, cor, B, Bp, h, g)
    finite = True
    for i in range(n):
        h_sat[i] = min(max(h[i], lower[i]), upper[i])
        finite = finite and math.isfinite(h[i]) and math.isfinite(g[i])
    if not finite:
        return math.nan, False
    fastest = rollout_into(
        x, eta, eta1, eta2, dt, rk4, Kp, Kd, M, Minv, Dl, Dq, cor, B, Bp, lower, upper, plan, h_sat, xs, us
    )
    return fastest, True


@njit(cache=True)
def linearize(
    xs: Any,
    us: Any,
    state: Any,
    dt: float,
    rk4: bool,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    A_out: Any,
    B_out: Any,
    error: Any,
) -> None:
    """The Jacobians along the warm start and its errors, as :func:`~lmpc_cvx.formulation.linearize`.

    Parameters
    ----------
    xs : ndarray, shape (N + 1, 6)
        The warm-start states.
    us : ndarray, shape (N, n)
        The warm-start thrusts.
    state : ndarray, shape (N + 1, 6)
        The reference state ``x_d`` at ``t_0 .. t_N``.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    M, Minv, Dl, Dq, cor, B : arrays and bool
        The model's numbers.
    A_out : ndarray, shape (N, 6, 6)
        Out: ``A_k``.
    B_out : ndarray, shape (N, 6, n)
        Out: ``B_k`` (per N of thrust).
    error : ndarray, shape (N, 6)
        Out: ``e_k = x_bar_k - x_d,k``, ``k = 1 .. N``, heading wrapped.
    """
    N = us.shape[0]
    jacobians_into(xs[:N], us, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out)
    for k in range(N):
        for i in range(6):
            error[k, i] = xs[k + 1, i] - state[k + 1, i]
        error[k, 2] = _wrap(error[k, 2])


@njit(cache=True)
def _predicted(G: Any, k: int, width: int, v: Any) -> Any:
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


@njit(cache=True)
def condense(
    A: Any,
    Bd: Any,
    error: Any,
    us: Any,
    W: Any,
    center: Any,
    radius: Any,
    symmetric: bool,
    Rbar2: Any,
    q_u: Any,
    G: Any,
    w_bar: Any,
    H: Any,
    f: Any,
    scale: float = 1.0,
) -> bool:
    """The condensed QP's Hessian and gradient, as :meth:`~lmpc_cvx.formulation.CondensedQP.build`.

    Parameters
    ----------
    A : ndarray, shape (N, 6, 6)
        ``A_k``.
    Bd : ndarray, shape (N, 6, n)
        ``B_k``.
    error : ndarray, shape (N, 6)
        The warm start's errors ``e_1 .. e_N``.
    us : ndarray, shape (N, n)
        The warm-start thrusts.
    W : ndarray, shape (N, 6, 6)
        The stage weights (:func:`~lmpc_cvx.formulation.stage_weights`).
    center, radius : ndarray, shape (n,)
        The thrust box.
    symmetric : bool
        Whether the box is symmetric (``c = 0``).
    Rbar2 : ndarray, shape (nN, nN)
        ``2 blkdiag(diag(r) R diag(r))``.
    q_u : ndarray, shape (nN,) or (0,)
        The thrust cost's linear term (empty for a symmetric box).
    G : ndarray, shape (N, 6, nN)
        Out: the prediction matrix's blocks ``G_kj`` (``j <= k``; the others stay zero).
    w_bar : ndarray, shape (nN,)
        Out: the warm start's normalized thrusts.
    H : ndarray, shape (nN, nN)
        Out: ``2 (G^T Qbar G + Rbar)``, symmetric, times ``scale``.
    f : ndarray, shape (nN,)
        Out: ``2 G^T Qbar (e - G w_bar) + q_u``, times ``scale``.
    scale : float
        The cost scale: ``H`` and ``f`` are multiplied by it after the check of their finiteness.

    Returns
    -------
    bool
        Whether ``H`` and ``f`` are finite (before the scaling).
    """
    # Every sum below adds its terms in the order of its index, one product at a time (as the
    # readable formulas read), starting from 0.0 (Z_j's from W_j). The sums over the six state entries are
    # written out, so that each loop over the thrust columns is one pass that vectorizes,
    # reading the six rows of a block side by side.
    N, n = us.shape
    m = N * n
    for k in range(N):
        for i in range(n):
            w_bar[k * n + i] = us[k, i] / radius[i] if symmetric else (us[k, i] - center[i]) / radius[i]
    # G_kj: G_kk = B_k diag(r), G_kj = A_k G_{k-1,j}
    for k in range(N):
        for a in range(6):
            for i in range(n):
                G[k, a, k * n + i] = Bd[k, a, i] * radius[i]
        if k > 0:
            width = k * n
            P0, P1, P2, P3, P4, P5 = G[k - 1, 0], G[k - 1, 1], G[k - 1, 2], G[k - 1, 3], G[k - 1, 4], G[k - 1, 5]
            for a in range(6):
                a0, a1, a2, a3, a4, a5 = A[k, a, 0], A[k, a, 1], A[k, a, 2], A[k, a, 3], A[k, a, 4], A[k, a, 5]
                row = G[k, a]
                for c in range(width):
                    row[c] = 0.0 + a0 * P0[c] + a1 * P1[c] + a2 * P2[c] + a3 * P3[c] + a4 * P4[c] + a5 * P5[c]
    # the linear prediction of w_bar and the linearized errors e_k - G_k w_bar
    e = np.empty((N, 6))
    for k in range(N):
        s0, s1, s2, s3, s4, s5 = _predicted(G, k, (k + 1) * n, w_bar)
        e[k, 0], e[k, 1], e[k, 2] = error[k, 0] - s0, error[k, 1] - s1, error[k, 2] - s2
        e[k, 3], e[k, 4], e[k, 5] = error[k, 3] - s3, error[k, 4] - s4, error[k, 5] - s5
    # backward: Z_j, v_j
    Z = W[N - 1].copy()
    v = np.empty(6)
    vn = np.empty(6)
    for a in range(6):
        acc = 0.0
        for b in range(6):
            acc += W[N - 1, a, b] * e[N - 1, b]
        v[a] = acc
    ZB = np.empty((6, n))
    T = np.empty((6, 6))
    for j in range(N - 1, -1, -1):
        if j < N - 1:
            Aj = A[j + 1]
            # T = Z A, Z = W_j + A^T T
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for c in range(6):
                        acc += Z[a, c] * Aj[c, b]
                    T[a, b] = acc
            for a in range(6):
                for b in range(6):
                    acc = W[j, a, b]
                    for c in range(6):
                        acc += Aj[c, a] * T[c, b]
                    Z[a, b] = acc
            for a in range(6):
                acc = 0.0
                for b in range(6):
                    acc += W[j, a, b] * e[j, b] + Aj[b, a] * v[b]
                vn[a] = acc
            v, vn = vn, v
        # ZB = Z_j G_jj
        for a in range(6):
            for i in range(n):
                acc = 0.0
                for b in range(6):
                    acc += Z[a, b] * G[j, b, j * n + i]
                ZB[a, i] = acc
        # H_ji = 2 G_jj^T Z_j G_ji for the blocks i <= j: the rows of block j, left of its diagonal
        width = (j + 1) * n
        G0, G1, G2, G3, G4, G5 = G[j, 0], G[j, 1], G[j, 2], G[j, 3], G[j, 4], G[j, 5]
        for i in range(n):
            z0, z1, z2, z3, z4, z5 = ZB[0, i], ZB[1, i], ZB[2, i], ZB[3, i], ZB[4, i], ZB[5, i]
            row = H[j * n + i]
            for c in range(width):
                row[c] = 2.0 * (0.0 + G0[c] * z0 + G1[c] * z1 + G2[c] * z2 + G3[c] * z3 + G4[c] * z4 + G5[c] * z5)
        # f_j = 2 G_jj^T v_j
        for i in range(n):
            acc = 0.0
            for a in range(6):
                acc += G[j, a, j * n + i] * v[a]
            f[j * n + i] = 2.0 * acc + (q_u[j * n + i] if q_u.shape[0] > 0 else 0.0)
    for j in range(N):  # the diagonal blocks symmetrized (the next pass mirrors the rest and adds R)
        for i in range(n):
            for i2 in range(i + 1, n):
                s = 0.5 * (H[j * n + i, j * n + i2] + H[j * n + i2, j * n + i])
                H[j * n + i, j * n + i2] = s
                H[j * n + i2, j * n + i] = s
    # one pass over the rows: H_cd from the row itself left of its block's end, from row d (not
    # yet passed) right of it; R added, the finiteness checked, then the cost scale applied
    # (a product by 1.0 changes no bit)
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


@njit(cache=True)
def contraction_row(g: Any, h_aux: Any, center: Any, radius: Any, symmetric: bool, row: Any) -> float:
    """(12e) in ``w_0``, normalized, as :func:`~lmpc_cvx.formulation.normalized_contraction_row`.

    Parameters
    ----------
    g, h_aux : ndarray, shape (n,)
        The row ``g(x)`` and the auxiliary thrust of (12e).
    center, radius : ndarray, shape (n,)
        The thrust box.
    symmetric : bool
        Whether the box is symmetric.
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
        row[i] = g[i] * radius[i]
        norm2 += row[i] * row[i]
    norm = math.sqrt(norm2)
    if norm == 0.0:
        row[:] = 0.0
        return 0.0
    rhs = 0.0
    for i in range(n):
        rhs += g[i] * (h_aux[i] if symmetric else h_aux[i] - center[i])
        row[i] /= norm
    return rhs / norm


@njit(cache=True)
def sparse_values(
    A: Any,
    Bd: Any,
    error: Any,
    us: Any,
    W: Any,
    center: Any,
    radius: Any,
    symmetric: bool,
    vals: Any,
    beq: Any,
    q: Any,
) -> None:
    """The sparse QP's changing numbers, as :meth:`~lmpc_cvx.formulation.SparseQP.build` (unscaled).

    Parameters
    ----------
    A : ndarray, shape (N, 6, 6)
        ``A_k``.
    Bd : ndarray, shape (N, 6, n)
        ``B_k``.
    error : ndarray, shape (N, 6)
        The warm start's errors.
    us : ndarray, shape (N, n)
        The warm-start thrusts.
    W : ndarray, shape (N, 6, 6)
        The stage weights.
    center, radius : ndarray, shape (n,)
        The thrust box.
    symmetric : bool
        Whether the box is symmetric.
    vals : ndarray
        Out: the constraint matrix's entries in the builder's order (before its CSC
        permutation), without the (12e) row's ``n`` entries at the end.
    beq : ndarray, shape (6N,)
        Out: ``B_k (c - u_bar_k)``.
    q : ndarray, shape (6N,)
        Out: the state part of the gradient, ``2 W_k e_k``.
    """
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
                vals[p] = -(Bd[k, a, i] * radius[i])
                p += 1
    for k in range(N):
        for a in range(6):
            acc = 0.0
            for i in range(n):
                du = us[k, i] if symmetric else us[k, i] - center[i]
                acc += Bd[k, a, i] * du
            beq[k * 6 + a] = -acc
            acc = 0.0
            for b in range(6):
                acc += W[k, a, b] * error[k, b]
            q[k * 6 + a] = 2.0 * acc


@njit(cache=True)
def certify_first(
    u0: Any,
    g: Any,
    h_aux: Any,
    lower: Any,
    upper: Any,
    radius: Any,
    reach: Any,
    bound_rtol: float,
    rtol: float,
    check_contraction: bool,
    u: Any,
) -> Any:
    """The accepting branch of :func:`~lmpc_cvx.certify.certify`; anything else is left to it.

    Parameters
    ----------
    u0 : ndarray, shape (n,)
        The candidate first thrust [N].
    g, h_aux : ndarray, shape (n,)
        (12e) at the measured state.
    lower, upper, radius, reach : ndarray, shape (n,)
        The thrust box, its half-widths and ``max(|lower|, upper)``.
    bound_rtol : float
        ``BOUND_PROJECTION_RTOL``: a bound excess up to this fraction of ``radius`` is clipped.
    rtol : float
        ``CONTRACTION_RTOL``.
    check_contraction : bool
        Whether (12e) is imposed.
    u : ndarray, shape (n,)
        Out: the candidate clipped to the box.

    Returns
    -------
    code : int
        0: accepted as it is; 1: accepted after clipping a rounding excess; 2: not accepted
        here (non-finite, out of the box, or (12e) not met to ``rtol``: the full
        certification decides).
    violation : float
        ``g (u - h_aux)`` of the clipped candidate.
    scale : float
        ``sum |g_i| reach_i``.
    """
    n = u0.shape[0]
    clipped = False
    for i in range(n):
        a = u0[i]
        if not math.isfinite(a):
            return 2, 0.0, 0.0
        excess = max(a - upper[i], lower[i] - a)
        if excess > bound_rtol * radius[i]:
            return 2, 0.0, 0.0
        if excess > 0.0:
            clipped = True
        u[i] = min(max(a, lower[i]), upper[i])
    violation = 0.0
    scale = 0.0
    for i in range(n):
        violation += g[i] * (u[i] - h_aux[i])
        scale += abs(g[i]) * reach[i]
    if check_contraction and not violation <= rtol * scale:
        return 2, violation, scale
    return (1 if clipped else 0), violation, scale


# --- the fused phases of a step (one call each, as StepPath makes them) -------------------------
@njit(cache=True)
def warm_start(
    D: Any,
    eta: Any,
    eta1: Any,
    eta2: Any,
    state: Any,
    x: Any,
    dt: float,
    rk4: bool,
    Kp: Any,
    Kd: Any,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    Bp: Any,
    lower: Any,
    upper: Any,
    plan: Any,
    h: Any,
    g: Any,
    h_sat: Any,
    xs: Any,
    us: Any,
) -> Any:
    """:func:`augment` then :func:`predict`: the reference, the law at ``x`` and the warm start.

    Parameters
    ----------
    D : ndarray, shape (4, N + 1, 2)
        The trajectory's derivatives at ``t_0 .. t_N``.
    eta, eta1, eta2, state : ndarray
        Out: the reference (see :func:`augment`).
    x : ndarray, shape (6,)
        The measured state.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    Kp, Kd : ndarray, shape (3, 3)
        The gains.
    M, Minv, Dl, Dq, cor, B, Bp : arrays and bool
        The model's numbers.
    lower, upper : ndarray, shape (n,)
        The thrust box.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out; empty: under ``h_sat``.
    h, g, h_sat, xs, us : ndarray
        Out: as :func:`predict`.

    Returns
    -------
    slowest : float
        The smallest squared reference speed (see :func:`augment`).
    fastest : float
        The largest speed along the warm start (see :func:`predict`).
    finite : bool
        Whether the law is finite at ``x``.
    """
    slowest = augment(D, eta, eta1, eta2, state)
    fastest, finite = predict(
        x, eta, eta1, eta2, dt, rk4, Kp, Kd, M, Minv, Dl, Dq, cor, B, Bp, lower, upper, plan, h, g, h_sat, xs, us
    )
    return slowest, fastest, finite


@njit(cache=True)
def linearize_condensed(
    xs: Any,
    us: Any,
    state: Any,
    dt: float,
    rk4: bool,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    A_out: Any,
    B_out: Any,
    error: Any,
    W: Any,
    center: Any,
    radius: Any,
    symmetric: bool,
    Rbar2: Any,
    q_u: Any,
    G: Any,
    w_bar: Any,
    H: Any,
    f: Any,
    g: Any,
    h_aux: Any,
    contraction: bool,
    row: Any,
    scale: float,
) -> Any:
    """:func:`linearize`, :func:`condense` and :func:`contraction_row`: the condensed QP's numbers.

    Parameters
    ----------
    xs, us, state, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out, error : arrays and scalars
        As :func:`linearize`.
    W, center, radius, symmetric, Rbar2, q_u, G, w_bar, H, f : arrays and scalars
        As :func:`condense`.
    g, h_aux : ndarray, shape (n,)
        (12e) at the measured state.
    contraction : bool
        Whether (12e) is imposed (else the row is zero and its bound infinite).
    row : ndarray, shape (n,)
        Out: the normalized row of (12e) in ``w_0``.
    scale : float
        The cost scale: ``H`` and ``f`` are multiplied by it (after the check of their
        finiteness) unless it is 1.

    Returns
    -------
    finite : bool
        Whether ``H`` and ``f`` are finite (before the scaling).
    rhs : float
        The row's bound.
    """
    linearize(xs, us, state, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out, error)
    finite = condense(A_out, B_out, error, us, W, center, radius, symmetric, Rbar2, q_u, G, w_bar, H, f, scale)
    if not contraction:
        row[:] = 0.0
        return finite, math.inf
    return finite, contraction_row(g, h_aux, center, radius, symmetric, row)


@njit(cache=True)
def linearize_sparse(
    xs: Any,
    us: Any,
    state: Any,
    dt: float,
    rk4: bool,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    A_out: Any,
    B_out: Any,
    error: Any,
    W: Any,
    center: Any,
    radius: Any,
    symmetric: bool,
    vals: Any,
    beq: Any,
    q: Any,
    g: Any,
    h_aux: Any,
    contraction: bool,
    row: Any,
) -> float:
    """:func:`linearize`, :func:`sparse_values` and :func:`contraction_row`: the sparse QP's numbers.

    Parameters
    ----------
    xs, us, state, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out, error : arrays and scalars
        As :func:`linearize`.
    W, center, radius, symmetric, vals, beq, q : arrays and scalars
        As :func:`sparse_values`; the row of (12e) is written at the end of ``vals``.
    g, h_aux : ndarray, shape (n,)
        (12e) at the measured state.
    contraction : bool
        Whether (12e) is imposed.
    row : ndarray, shape (n,)
        Out: the normalized row of (12e) in ``w_0``.

    Returns
    -------
    float
        The row's bound.
    """
    linearize(xs, us, state, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out, error)
    sparse_values(A_out, B_out, error, us, W, center, radius, symmetric, vals, beq, q)
    if not contraction:
        row[:] = 0.0
        rhs = math.inf
    else:
        rhs = contraction_row(g, h_aux, center, radius, symmetric, row)
    n = row.shape[0]
    m = vals.shape[0]
    for i in range(n):
        vals[m - n + i] = row[i]
    return rhs
