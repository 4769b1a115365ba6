"""The LMPC problem (12) as a time-varying QP, linearized along a warm start (Section III).

At the measured state ``x(t)``:

1. :func:`rollout` - the warm start: the nominal discrete model rolled forward ``N``
   steps under ``h_sat`` (or along a given thrust guess);
2. :func:`linearize` - the discrete model's analytic Jacobians along it,
   ``dx_{k+1} = A_k dx_k + B_k du_k``;
3. :func:`condensed_qp` or :func:`sparse_qp` - the QP of the cost (12a), the bounds
   (12d) and the contraction constraint (12e).

The decision variables are the normalized thrusts ``w_k = u_k / u_max`` (so the
bounds are ``-1 <= w <= 1`` and the numbers are well scaled); the sparse form adds the
state deviations ``dx_1 .. dx_N`` from the warm start.

Cost (12a) discretized as PROTOCOL.md says::

    J = sum_{k=1}^{N} ||x_k - x_d,k||_Q^2 + sum_{k=0}^{N-1} ||u_k||_R^2 + ||x_N - x_d,N||_P^2

with the heading error wrapped to ``(-pi, pi]`` at the warm start, so that the
linearized error ``x_k - x_d,k ~ e_k + dx_k`` never asks for a full turn.

(12e) is exact, not linearized: the rate of ``V2`` is affine in the thrust, so
``dV2/dt(x, u_0) <= dV2/dt(x, h_aux(x))`` reads ``g(x) (u_0 - h_aux(x)) <= 0`` with
``g(x) = s^T R(psi) B`` at the measured state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP

from ._validation import FloatArray
from .backstepping import Backstepping
from .model import NU, NX, FalconModel, wrap_angle
from .reference import AugmentedReference


@dataclass(frozen=True)
class Weights:
    """Stage and terminal weights of (12a): ``Q`` (6x6), ``R`` (4x4), ``P`` (6x6)."""

    Q: FloatArray
    R: FloatArray
    P: FloatArray


@dataclass(frozen=True)
class Contraction:
    """The linear form of (12e) at the measured state: ``g (u_0 - h_aux) <= 0``."""

    g: FloatArray  #: s^T R(psi) B, shape (4,)
    h_aux: FloatArray  #: the auxiliary thrust, h_sat(x) (or h(x)), shape (4,)

    @property
    def rhs(self) -> float:
        """``g h_aux``: the largest admissible value of ``g u_0``."""
        return float(self.g @ self.h_aux)

    def violation(self, thrust: FloatArray) -> float:
        """``g (u_0 - h_aux)``; positive means (12e) is violated."""
        return float(self.g @ (thrust - self.h_aux))

    def scale(self, u_max: FloatArray) -> float:
        """``sum |g_i| u_max,i``: the size of ``g u`` over the thrust box, for relative checks."""
        return float(np.abs(self.g) @ u_max)


@dataclass(frozen=True)
class Linearization:
    """The warm start and the discrete model linearized along it."""

    x_bar: FloatArray  #: warm-start states x_0 .. x_N, shape (N+1, 6)
    u_bar: FloatArray  #: warm-start thrusts u_0 .. u_{N-1}, shape (N, 4)
    A: FloatArray  #: dx_{k+1}/dx_k, shape (N, 6, 6)
    B: FloatArray  #: dx_{k+1}/du_k, shape (N, 6, 4)
    error: FloatArray  #: x_bar_k - x_d,k for k = 1..N, heading wrapped, shape (N, 6)

    @property
    def horizon(self) -> int:
        return int(self.u_bar.shape[0])


def rollout(
    model: FalconModel,
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    u_max: FloatArray,
    integrator: str = "euler",
    guess: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Roll the nominal model forward from ``x0``.

    Under ``h_sat`` (clipped to ``u_max``) when ``guess`` is None, else under the
    given thrusts (clipped). ``ref`` holds the reference at ``t_0 .. t_N``.
    Returns states ``(N+1, 6)`` and thrusts ``(N, 4)``.
    """
    horizon = ref.t.shape[0] - 1
    xs = np.empty((horizon + 1, NX))
    us = np.empty((horizon, NU))
    xs[0] = x0
    for k in range(horizon):
        if guess is None:
            us[k] = np.clip(law.h(xs[k], ref.t[k], ref.at(k)), -u_max, u_max)
        else:
            us[k] = np.clip(guess[k], -u_max, u_max)
        xs[k + 1] = model.step(xs[k], us[k], dt, integrator=integrator)
    return xs, us


def tracking_error(x: FloatArray, x_ref: FloatArray) -> FloatArray:
    """``x - x_d`` with the heading component wrapped to ``(-pi, pi]``."""
    e = x - x_ref
    e[..., 2] = wrap_angle(e[..., 2])
    return e


def linearize(
    model: FalconModel,
    x_bar: FloatArray,
    u_bar: FloatArray,
    x_ref: FloatArray,
    dt: float,
    integrator: str = "euler",
) -> Linearization:
    """Jacobians of the discrete step along the warm start (batched over the horizon).

    ``x_ref`` is the reference state at ``t_0 .. t_N`` (shape ``(N+1, 6)``).
    """
    _, A, B = model.step_jacobians(x_bar[:-1], u_bar, dt, integrator=integrator)
    return Linearization(x_bar, u_bar, A, B, tracking_error(x_bar[1:], x_ref[1:]))


def stage_weights(weights: Weights, horizon: int) -> FloatArray:
    """The state weights of stages 1..N: ``Q`` and, at ``k = N``, ``Q + P``; shape (N, 6, 6)."""
    W = np.broadcast_to(weights.Q, (horizon, NX, NX)).copy()
    W[-1] += weights.P
    return W


def prediction_matrix(lin: Linearization, u_max: FloatArray) -> FloatArray:
    """``G`` with ``dx_{1..N} = G (w - w_bar)``: block lower triangular, shape (6N, 4N).

    Block ``(k, j)`` (state ``k+1``, input ``j <= k``) is ``A_k ... A_{j+1} B_j diag(u_max)``.
    """
    N = lin.horizon
    Bs = lin.B * u_max  # scale columns: d x / d w
    G = np.zeros((N * NX, N * NU))
    for j in range(N):
        block = Bs[j]
        G[j * NX : (j + 1) * NX, j * NU : (j + 1) * NU] = block
        for k in range(j + 1, N):
            block = lin.A[k] @ block
            G[k * NX : (k + 1) * NX, j * NU : (j + 1) * NU] = block
    return G


def _contraction_row(contraction: Contraction | None, n: int, u_max: FloatArray) -> tuple[FloatArray, float]:
    """(12e) in ``w_0``, normalized so that its row has unit 2-norm (when nonzero)."""
    row = np.zeros(n)
    if contraction is None:
        return row, np.inf
    gw = contraction.g * u_max
    norm = float(np.linalg.norm(gw))
    if norm == 0.0:  # s = 0: (12e) reads 0 <= 0
        return row, 0.0
    row[:NU] = gw / norm
    return row, contraction.rhs / norm


def condensed_qp(
    lin: Linearization,
    weights: Weights,
    u_max: FloatArray,
    contraction: Contraction | None,
) -> QP:
    """The dense QP in ``w = (u_0, .., u_{N-1}) / u_max`` (4N variables).

    ``0.5 w^T H w + f^T w`` equals ``J`` up to a constant, with
    ``H = 2 (G^T Qbar G + Rbar)`` and ``f = 2 (G^T Qbar (e - G w_bar) + 0)`` where
    ``Rbar`` weighs the absolute thrusts. One row: (12e); box ``-1 <= w <= 1``.
    """
    N = lin.horizon
    n = N * NU
    G = prediction_matrix(lin, u_max)
    W = stage_weights(weights, N)
    Qbar = _block_diag(W)
    Rw = weights.R * np.outer(u_max, u_max)
    w_bar = (lin.u_bar / u_max).reshape(-1)
    e = lin.error.reshape(-1) - G @ w_bar  # x_k - x_d,k = e_k + G (w - w_bar)
    QG = Qbar @ G
    H = G.T @ QG
    for k in range(N):
        H[k * NU : (k + 1) * NU, k * NU : (k + 1) * NU] += Rw
    H = H + H.T  # 2 * symmetric part
    f = 2.0 * (QG.T @ e)
    row, rhs = _contraction_row(contraction, n, u_max)
    return QP(
        P=H,
        q=f,
        A=row[None, :],
        l=np.array([-np.inf]),
        u=np.array([rhs]),
        lb=-np.ones(n),
        ub=np.ones(n),
    )


def sparse_qp(
    lin: Linearization,
    weights: Weights,
    u_max: FloatArray,
    contraction: Contraction | None,
) -> QP:
    """The sparse QP in ``z = (dx_1, .., dx_N, w_0, .., w_{N-1})`` (10N variables).

    Dynamics as equalities ``dx_{k+1} - A_k dx_k - B_k u_max w_k = -B_k u_bar_k``
    (``dx_0 = 0``), the cost ``sum ||e_k + dx_k||_{W_k}^2 + ||u_max w_k||_R^2``, (12e)
    on ``w_0`` and the box ``-1 <= w <= 1``. The sparsity pattern depends on ``N`` only.
    """
    N = lin.horizon
    nx, nw = N * NX, N * NU
    n = nx + nw
    W = stage_weights(weights, N)
    Rw = weights.R * np.outer(u_max, u_max)
    H = sp.block_diag([*(2.0 * W), *([2.0 * Rw] * N)], format="csc")
    f = np.concatenate((2.0 * np.einsum("kij,kj->ki", W, lin.error).reshape(-1), np.zeros(nw)))
    # equality rows: dx_{k+1} - A_k dx_k - B_k u_max w_k = -B_k u_bar_k
    rows, cols, vals = [], [], []
    Bs = lin.B * u_max
    ii, jj = np.meshgrid(np.arange(NX), np.arange(NX), indexing="ij")
    iu, ju = np.meshgrid(np.arange(NX), np.arange(NU), indexing="ij")
    for k in range(N):
        r0 = k * NX
        rows.append(r0 + np.arange(NX))
        cols.append(r0 + np.arange(NX))
        vals.append(np.ones(NX))
        if k > 0:  # -A_k dx_k, dense 6x6 block (pattern fixed)
            rows.append((r0 + ii).ravel())
            cols.append(((k - 1) * NX + jj).ravel())
            vals.append(-lin.A[k].ravel())
        rows.append((r0 + iu).ravel())
        cols.append((nx + k * NU + ju).ravel())
        vals.append(-Bs[k].ravel())
    row, rhs = _contraction_row(contraction, nw, u_max)
    rows.append(np.full(NU, nx))
    cols.append(nx + np.arange(NU))
    vals.append(row[:NU] if contraction is not None else np.zeros(NU))
    A = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nx + 1, n)
    )
    beq = -np.einsum("kij,kj->ki", lin.B, lin.u_bar).reshape(-1)
    lb = np.concatenate((np.full(nx, -np.inf), -np.ones(nw)))
    ub = np.concatenate((np.full(nx, np.inf), np.ones(nw)))
    return QP(
        P=H,
        q=f,
        A=A,
        l=np.concatenate((beq, [-np.inf])),
        u=np.concatenate((beq, [rhs])),
        lb=lb,
        ub=ub,
    )


def thrusts_from_solution(z: FloatArray, horizon: int, u_max: FloatArray, form: str) -> FloatArray:
    """The horizon's thrusts ``(N, 4)`` from a QP solution of either form."""
    w = z[horizon * NX :] if form == "sparse" else z
    return w.reshape(horizon, NU) * u_max


def _block_diag(blocks: FloatArray) -> FloatArray:
    N, a, _ = blocks.shape
    out = np.zeros((N * a, N * a))
    for k in range(N):
        out[k * a : (k + 1) * a, k * a : (k + 1) * a] = blocks[k]
    return out
