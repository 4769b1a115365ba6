"""The condensed QP of (12): the normalized thrusts ``w`` only (``nN`` variables).

The prediction is substituted into the cost
(:func:`~lmpc_cvx.formulation.linearization.prediction_matrix`), so the QP has the thrusts' box
and one row, (12e) on ``w_0``.
"""

from __future__ import annotations

import numpy as np

from solvers.qp import QP, QPStructure

from .._validation import FloatArray, all_finite
from ..errors import InvalidArgumentError
from ..model import NX
from ..thrust import ThrustBox, as_box
from .linearization import prediction_matrix
from .problem import (
    Contraction,
    Linearization,
    Weights,
    cost_scale,
    normalized_contraction_row,
    stage_weights,
    thrust_cost,
)


class CondensedQP:
    """Builds the dense QP in ``w = (w_0, .., w_{N-1})``, ``u_k = c + diag(r) w_k`` (nN variables).

    ``0.5 w^T H w + f^T w`` equals ``J`` of (12a) up to a constant, with
    ``H = 2 (G^T Qbar G + Rbar)``, ``f = 2 G^T Qbar (e - G w_bar) + q_u``; one row, (12e) on
    ``w_0``; the box ``-1 <= w <= 1``. What does not change between steps (``Rbar``,
    ``Qbar``, bounds) is computed once here. ``Qbar = blkdiag(W_1 .. W_N)``
    (:func:`~lmpc_cvx.formulation.problem.stage_weights`), ``Rbar = blkdiag(diag(r) R diag(r))``,
    ``q_u`` the thrust cost's linear term for an asymmetric box
    (:func:`~lmpc_cvx.formulation.problem.thrust_cost`), ``G`` of
    :func:`~lmpc_cvx.formulation.linearization.prediction_matrix` and ``e = (e_1, .., e_N)`` the
    warm start's errors.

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
        ``"condensed"``.
    horizon : int
        The horizon ``N``.
    box : ThrustBox
        The thrust box.
    u_max : ndarray, shape (n,)
        The largest thrust magnitude per thruster [N] (the bound of a symmetric box).
    n : int
        The number of variables, ``nN``.
    scale : float
        The factor :func:`~lmpc_cvx.formulation.problem.cost_scale` applied to the cost of the last QP
        built (chosen at the first build, see :meth:`reset_scale`): its objective divided by
        ``scale`` is (12a) up to a constant.
    """

    form = "condensed"

    def __init__(self, horizon: int, weights: Weights, bounds: ThrustBox | FloatArray) -> None:
        box = as_box(bounds)
        self.horizon, self.box, self.u_max = horizon, box, box.reach
        self._nu = box.n
        n = horizon * box.n
        self.n = n
        self._W = stage_weights(weights, horizon)
        Rw, self._q_u = thrust_cost(weights, box, horizon)
        self._Rbar2 = 2.0 * np.kron(np.eye(horizon), Rw)
        self._lb, self._ub = -np.ones(n), np.ones(n)
        self._l = np.array([-np.inf])
        self._structures: dict[bool, QPStructure] = {}
        self.scale = 1.0
        self._fixed_scale: float | None = None

    def reset_scale(self) -> None:
        """Let the next :meth:`build` choose the cost scale again (a new closed-loop run)."""
        self._fixed_scale = None

    @property
    def fixed_scale(self) -> float | None:
        """float or None: The run's cost scale, once its first QP chose it."""
        return self._fixed_scale

    def fix_scale(self, H: FloatArray, q: FloatArray) -> float:
        """The run's cost scale (:func:`~.cost_scale`): chosen at its first QP, then kept in :attr:`scale`.

        Parameters
        ----------
        H, q : ndarray
            The unscaled Hessian and gradient of the run's first QP (read only then).

        Returns
        -------
        float
            The scale.
        """
        if self._fixed_scale is None:  # fixed at the first QP, so it does not switch from step to step
            self._fixed_scale = cost_scale(float(np.max(np.diagonal(H))), float(np.max(np.abs(q)))) if H.size else 1.0
        self.scale = self._fixed_scale
        return self.scale

    def build(self, lin: Linearization, contraction: Contraction | None) -> QP:
        """The QP along ``lin`` with (12e) (``None``: without it).

        The cost is multiplied by :func:`~lmpc_cvx.formulation.problem.cost_scale`, chosen at the first
        build after construction or :meth:`reset_scale` and kept (in :attr:`scale`), so that the
        QPs of one run are scaled alike.

        Parameters
        ----------
        lin : Linearization
            The warm start and the Jacobians at this step.
        contraction : Contraction or None
            (12e) at the measured state; ``None`` drops it (the plain MPC).

        Returns
        -------
        QP
            ``min 0.5 w^T H w + f^T w`` s.t. ``a w_0 <= b``
            (:func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`) and ``-1 <= w <= 1``.

        Raises
        ------
        InvalidArgumentError
            If the linearization produced a non-finite QP.
        """
        N = self.horizon
        G = prediction_matrix(lin, self.box)
        QG = np.einsum("kij,kjn->kin", self._W, G.reshape(N, NX, -1)).reshape(N * NX, -1)
        w_bar = self.initial_point(lin)
        e = lin.error.reshape(-1) - G @ w_bar  # x_k - x_d,k = e_k + G (w - w_bar)
        H = G.T @ QG
        H = H + H.T + self._Rbar2
        row, rhs = normalized_contraction_row(contraction, self.box)
        A = np.zeros((1, self.n))
        A[0, : self._nu] = row
        q = 2.0 * (QG.T @ e)
        if self._q_u is not None:
            q = q + self._q_u
        self.fix_scale(H, q)
        if self.scale != 1.0:
            H, q = H * self.scale, q * self.scale
        if not all_finite(H, q, A):
            raise InvalidArgumentError("the linearization produced a non-finite QP (state or reference out of range)")
        key = contraction is None
        qp = QP.trusted(H, q, A, self._l, np.array([rhs]), self._lb, self._ub, structure=self._structures.get(key))
        self._structures.setdefault(key, qp.structure)
        return qp

    def initial_point(self, lin: Linearization) -> FloatArray:
        """The warm start's thrusts as a point of this QP.

        Parameters
        ----------
        lin : Linearization
            The warm start.

        Returns
        -------
        ndarray, shape (nN,)
            ``w_bar = ((u_bar_0 - c) / r, .., (u_bar_{N-1} - c) / r)``.
        """
        return self.box.normalize(lin.u_bar).reshape(-1)

    def thrusts(self, z: FloatArray) -> FloatArray:
        """The horizon's thrusts ``(N, n)`` from a solution.

        Parameters
        ----------
        z : ndarray, shape (nN,)
            A point of this QP, ``w = (w_0, .., w_{N-1})``.

        Returns
        -------
        ndarray, shape (N, n)
            ``u_k = c + diag(r) w_k`` for ``k = 0 .. N-1`` [N].
        """
        return self.box.thrust(z.reshape(self.horizon, self._nu))

    def states(self, lin: Linearization, z: FloatArray) -> FloatArray:
        """The linearized prediction ``x_bar_k + G (w - w_bar)`` of a solution, ``x_0 .. x_N`` ``(N+1, 6)``.

        Parameters
        ----------
        lin : Linearization
            The linearization the QP was built along.
        z : ndarray, shape (nN,)
            A point of this QP, ``w = (w_0, .., w_{N-1})``.

        Returns
        -------
        ndarray, shape (N + 1, 6)
            ``x_0 = x_bar_0`` (the measured state) and ``x_k = x_bar_k + dx_k``, ``k = 1 .. N``.
        """
        w_bar = self.initial_point(lin)
        dx = (prediction_matrix(lin, self.box) @ (z - w_bar)).reshape(self.horizon, NX)
        return np.vstack((lin.x_bar[:1], lin.x_bar[1:] + dx))


def condensed_qp(
    lin: Linearization, weights: Weights, bounds: ThrustBox | FloatArray, contraction: Contraction | None
) -> QP:
    """One-off :class:`CondensedQP` build (for inspection and tests).

    The cost may be scaled by :func:`~lmpc_cvx.formulation.problem.cost_scale`; build with
    :class:`CondensedQP` to read the factor (``builder.scale``).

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
        The condensed QP in ``w`` (see :meth:`CondensedQP.build`).
    """
    return CondensedQP(lin.horizon, weights, bounds).build(lin, contraction)
