"""The sparse QP of (12): the state deviations ``dx`` and the normalized thrusts ``w``.

The dynamics are equality constraints; the Hessian and the constraints' sparsity pattern depend on
the horizon only and are built once, each step fills the numbers.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP, QPStructure
from solvers.stages import Stages

from .._validation import FloatArray, all_finite
from ..errors import InvalidArgumentError
from ..model import NX
from ..thrust import ThrustBox, as_box
from .problem import (
    Contraction,
    Linearization,
    Weights,
    cost_scale,
    normalized_contraction_row,
    stage_weights,
    thrust_cost,
)


class SparseQP:
    """Builds the sparse QP in ``z = (dx_1, .., dx_N, w_0, .., w_{N-1})`` ((6 + n)N variables).

    Dynamics as equalities ``dx_{k+1} - A_k dx_k - B_k diag(r) w_k = B_k (c - u_bar_k)``
    (``dx_0 = 0``), the cost ``sum ||e_k + dx_k||_{W_k}^2 + ||c + diag(r) w_k||_R^2``, (12e)
    on ``w_0`` and the box ``-1 <= w <= 1``. The Hessian and the sparsity pattern of
    the constraints depend on ``N`` only and are built once; each step fills numbers.
    ``W_k`` are the weights of :func:`~lmpc_cvx.formulation.problem.stage_weights` and ``e_k`` the warm start's errors.

    Parameters
    ----------
    horizon : int
        The horizon ``N``.
    weights : Weights
        ``Q``, ``R`` and ``P`` of (12a).
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].

    Attributes
    ----------
    form : str
        ``"sparse"``.
    horizon : int
        The horizon ``N``.
    box : ThrustBox
        The thrust box.
    u_max : ndarray, shape (n,)
        The largest thrust magnitude per thruster [N] (the bound of a symmetric box).
    n : int
        The number of variables, ``(6 + n_u) N`` (``6N`` state deviations, ``n_u N``
        normalized thrusts for ``n_u`` thrusters).
    scale : float
        The factor :func:`~lmpc_cvx.formulation.problem.cost_scale` applied to the cost of the last QP
        built (chosen at the first build, see :meth:`reset_scale`): its objective divided by
        ``scale`` is (12a) up to a constant.
    stages : solvers.Stages
        The QP's stage structure (:func:`sparse_stages`), carried by every QP it builds.
    """

    form = "sparse"

    def __init__(self, horizon: int, weights: Weights, bounds: ThrustBox | FloatArray) -> None:
        box = as_box(bounds)
        self.horizon, self.box, self.u_max = horizon, box, box.reach
        N, nu = horizon, box.n
        self._nu = nu
        nx, nw = N * NX, N * nu
        self.n = nx + nw
        self._nx = nx
        self._W = stage_weights(weights, N)
        Rw, q_u = thrust_cost(weights, box, N)
        self._q_w = np.zeros(nw) if q_u is None else q_u
        self._H = sp.block_diag([*(2.0 * self._W), *([2.0 * Rw] * N)], format="csc")
        self._h_max = float(self._H.diagonal().max())
        self._scaled_H: dict[float, sp.csc_matrix] = {1.0: self._H}
        self.scale = 1.0
        self._fixed_scale: float | None = None
        rows, cols = [], []
        ii, jj = np.meshgrid(np.arange(NX), np.arange(NX), indexing="ij")
        iu, ju = np.meshgrid(np.arange(NX), np.arange(nu), indexing="ij")
        for k in range(N):
            r0 = k * NX
            rows += [r0 + np.arange(NX)]
            cols += [r0 + np.arange(NX)]
            if k > 0:  # -A_k dx_k: a dense 6x6 block, so the pattern never changes
                rows += [(r0 + ii).ravel()]
                cols += [((k - 1) * NX + jj).ravel()]
            rows += [(r0 + iu).ravel()]
            cols += [(nx + k * nu + ju).ravel()]
        rows += [np.full(nu, nx)]
        cols += [nx + np.arange(nu)]
        r, c = np.concatenate(rows), np.concatenate(cols)
        # CSC order of the entries, so each step only permutes a data vector
        order = np.lexsort((r, c))
        self._perm = order
        self._indices = r[order].astype(np.int32)
        self._indptr = np.searchsorted(c[order], np.arange(self.n + 1)).astype(np.int32)
        self._lb = np.concatenate((np.full(nx, -np.inf), -np.ones(nw)))
        self._ub = np.concatenate((np.full(nx, np.inf), np.ones(nw)))
        self._structures: dict[bool, QPStructure] = {}
        self.stages = sparse_stages(N, nu)

    def reset_scale(self) -> None:
        """Let the next :meth:`build` choose the cost scale again (a new closed-loop run)."""
        self._fixed_scale = None

    @property
    def fixed_scale(self) -> float | None:
        """float or None: The run's cost scale, once its first QP chose it."""
        return self._fixed_scale

    def fix_scale(self, H: None, q: FloatArray) -> float:
        """The run's cost scale (:func:`~.cost_scale`): chosen at its first QP, then kept in :attr:`scale`.

        Parameters
        ----------
        H : None
            Unused: the Hessian is the constant one of the form.
        q : ndarray
            The unscaled gradient of the run's first QP (read only then).

        Returns
        -------
        float
            The scale.
        """
        if self._fixed_scale is None:  # fixed at the first QP, so it does not switch from step to step
            self._fixed_scale = cost_scale(self._h_max, float(np.max(np.abs(q))))
        self.scale = self._fixed_scale
        return self.scale

    def scaled_hessian(self, scale: float) -> sp.csc_matrix:
        """The Hessian times ``scale``, one matrix per factor (so a backend sees the same Hessian again).

        Parameters
        ----------
        scale : float
            The cost scale.

        Returns
        -------
        scipy.sparse.csc_matrix
            ``scale H``.
        """
        H = self._scaled_H.get(scale)
        if H is None:
            H = self._scaled_H.setdefault(scale, (self._H * scale).tocsc())
        return H

    def build(self, lin: Linearization, contraction: Contraction | None) -> QP:
        """The QP along ``lin`` with (12e) (``None``: without it).

        Parameters
        ----------
        lin : Linearization
            The warm start and the Jacobians at this step.
        contraction : Contraction or None
            (12e) at the measured state; ``None`` drops it (the plain MPC).

        Returns
        -------
        QP
            ``min 0.5 z^T H z + q^T z`` s.t. the dynamics equalities, ``a w_0 <= b``
            (:func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`) and ``-1 <= w <= 1``.

        Raises
        ------
        InvalidArgumentError
            If the linearization produced a non-finite QP.
        """
        N = self.horizon
        Bs = lin.B * self.box.radius
        vals = []
        for k in range(N):
            vals.append(np.ones(NX))
            if k > 0:
                vals.append(-lin.A[k].ravel())
            vals.append(-Bs[k].ravel())
        row, rhs = normalized_contraction_row(contraction, self.box)
        vals.append(row)
        data = np.concatenate(vals)[self._perm]
        A = sp.csc_matrix((data, self._indices, self._indptr), shape=(self._nx + 1, self.n))
        du = lin.u_bar if self.box.symmetric else lin.u_bar - self.box.center
        beq = -np.einsum("kij,kj->ki", lin.B, du).reshape(-1)
        q = np.concatenate((2.0 * np.einsum("kij,kj->ki", self._W, lin.error).reshape(-1), self._q_w))
        self.fix_scale(None, q)
        H = self.scaled_hessian(self.scale)
        if self.scale != 1.0:
            q = q * self.scale
        if not all_finite(data, q, beq):
            raise InvalidArgumentError("the linearization produced a non-finite QP (state or reference out of range)")
        key = contraction is None
        qp = QP.trusted(
            H,
            q,
            A,
            np.append(beq, -np.inf),
            np.append(beq, rhs),
            self._lb,
            self._ub,
            structure=self._structures.get(key),
            stages=self.stages,
        )
        self._structures.setdefault(key, qp.structure)
        return qp

    def initial_point(self, lin: Linearization) -> FloatArray:
        """The warm start as a point of this QP (zero state deviations).

        Parameters
        ----------
        lin : Linearization
            The warm start.

        Returns
        -------
        ndarray, shape ((6 + n) N,)
            ``(0, .., 0, w_bar)`` with ``w_bar = ((u_bar_0 - c) / r, .., (u_bar_{N-1} - c) / r)``.
        """
        return np.concatenate((np.zeros(self._nx), self.box.normalize(lin.u_bar).reshape(-1)))

    def thrusts(self, z: FloatArray) -> FloatArray:
        """The horizon's thrusts ``(N, n)`` from a solution.

        Parameters
        ----------
        z : ndarray, shape ((6 + n) N,)
            A point of this QP, ``(dx_1, .., dx_N, w_0, .., w_{N-1})``.

        Returns
        -------
        ndarray, shape (N, n)
            ``u_k = c + diag(r) w_k`` for ``k = 0 .. N-1`` [N].
        """
        return self.box.thrust(z[self._nx :].reshape(self.horizon, self._nu))

    def states(self, lin: Linearization, z: FloatArray) -> FloatArray:
        """The linearized prediction ``x_bar_k + dx_k`` of a solution, ``x_0 .. x_N`` ``(N+1, 6)``.

        Parameters
        ----------
        lin : Linearization
            The linearization the QP was built along.
        z : ndarray, shape ((6 + n) N,)
            A point of this QP, ``(dx_1, .., dx_N, w_0, .., w_{N-1})``.

        Returns
        -------
        ndarray, shape (N + 1, 6)
            ``x_0 = x_bar_0`` (the measured state) and ``x_k = x_bar_k + dx_k``, ``k = 1 .. N``.
        """
        dx = z[: self._nx].reshape(self.horizon, NX)
        return np.vstack((lin.x_bar[:1], lin.x_bar[1:] + dx))


def sparse_stages(horizon: int, nu: int) -> Stages:
    """The stage structure of the sparse QP of (12) in ``z = (dx_1, .., dx_N, w_0, .., w_{N-1})``.

    Stage ``k`` has the state ``dx_k`` (none at ``k = 0``: ``dx_0 = 0``) and the input ``w_k``
    (none at ``k = N``); the dynamics rows of stage ``k`` are the QP's rows ``6k .. 6k + 5``
    (those of ``dx_{k+1}``) and the one general row, (12e) on ``w_0``, is the last row, at
    stage 0.

    Parameters
    ----------
    horizon : int
        The horizon ``N``.
    nu : int
        The number of thrusters.

    Returns
    -------
    solvers.Stages
        ``nx = (0, 6, .., 6)``, ``nu = (n, .., n, 0)``, ``ng = (1, 0, .., 0)`` with the
        permutations of the variables and rows into the stage order.
    """
    N, nX = horizon, horizon * NX
    variables: list[np.ndarray] = [nX + np.arange(nu)]
    for k in range(1, N + 1):
        variables.append((k - 1) * NX + np.arange(NX))
        if k < N:
            variables.append(nX + k * nu + np.arange(nu))
    rows: list[np.ndarray] = [np.arange(NX), np.array([nX])] + [k * NX + np.arange(NX) for k in range(1, N)]
    return Stages(
        (0,) + (NX,) * N,
        (nu,) * N + (0,),
        (1,) + (0,) * N,
        np.concatenate(variables),
        np.concatenate(rows).astype(np.int64),
    )


def sparse_qp(
    lin: Linearization, weights: Weights, bounds: ThrustBox | FloatArray, contraction: Contraction | None
) -> QP:
    """One-off :class:`SparseQP` build (for inspection and tests).

    The cost may be scaled by :func:`~lmpc_cvx.formulation.problem.cost_scale`; build with
    :class:`SparseQP` to read the factor (``builder.scale``).

    Parameters
    ----------
    lin : Linearization
        The warm start and the Jacobians.
    weights : Weights
        ``Q``, ``R`` and ``P`` of (12a).
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].
    contraction : Contraction or None
        (12e) at the measured state; ``None`` drops it.

    Returns
    -------
    QP
        The sparse QP in ``(dx, w)`` (see :meth:`SparseQP.build`).
    """
    return SparseQP(lin.horizon, weights, bounds).build(lin, contraction)
