"""The LMPC problem (12) as a time-varying QP, linearized along a warm start (Section III).

At the measured state ``x(t)``:

1. :func:`rollout` - the warm start: the nominal discrete model rolled forward ``N``
   steps under ``h_sat`` (or along a given thrust guess);
2. :func:`linearize` - the discrete model's analytic Jacobians along it,
   ``dx_{k+1} = A_k dx_k + B_k du_k``;
3. :func:`condensed_qp` or :func:`sparse_qp` - the QP of the cost (12a), the bounds
   (12d) and the contraction constraint (12e).

The decision variables are the normalized thrusts ``w_k = (u_k - c) / r`` of the
thrust box (:class:`~lmpc_cvx.thrust.ThrustBox`: ``c`` its center, ``r`` its half-width
per thruster), so that every stage's box is ``-1 <= w <= 1`` whatever the vehicle; for the
Falcon's symmetric ``+-u_max``, ``w = u / u_max``. The sparse form adds the state
deviations ``dx_1 .. dx_N`` from the warm start. Where a bound argument is documented as
``bounds``, a :class:`~lmpc_cvx.thrust.ThrustBox` or a symmetric ``u_max`` vector is accepted.

Cost (12a) discretized as docs/protocol.md says::

    J = sum_{k=1}^{N} ||x_k - x_d,k||_Q^2 + sum_{k=0}^{N-1} ||u_k||_R^2 + ||x_N - x_d,N||_P^2

with the heading error wrapped to ``(-pi, pi]`` at the warm start, so that the
linearized error ``x_k - x_d,k ~ e_k + dx_k`` never asks for a full turn.

(12e) is exact, not linearized: the rate of ``V2`` is affine in the thrust, so
``dV2/dt(x, u_0) <= dV2/dt(x, h_aux(x))`` reads ``g(x) (u_0 - h_aux(x)) <= 0`` with
``g(x) = s^T R(psi) B`` at the measured state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP, QPStructure

from ._validation import FloatArray, all_finite
from .backstepping import Backstepping
from .errors import InvalidArgumentError
from .kernels import records
from .kernels.horizon import rollout_into
from .kernels.records import Reference, WarmStart
from .model import NX, FalconModel, wrap_angle
from .reference import AugmentedReference
from .thrust import ThrustBox, as_box
from .vehicles.model import VehicleModel


@dataclass(frozen=True)
class Weights:
    """Stage and terminal weights of (12a): ``Q`` (6x6), ``R`` (n x n), ``P`` (6x6).

    ``J = sum_{k=1}^{N} ||x_k - x_d,k||_Q^2 + sum_{k=0}^{N-1} ||u_k||_R^2 + ||x_N - x_d,N||_P^2``
    with the state ``x = [eta, nu] = [x, y, psi, u, v, r]`` and the thrusts ``u`` in N.

    Attributes
    ----------
    Q : ndarray, shape (6, 6)
        Stage weight of the tracking error ``x_k - x_d,k``.
    R : ndarray, shape (n, n)
        Stage weight of the ``n`` thrusts ``u_k`` [N] (of ``u_k`` itself, not of ``u_k - u_d,k``).
    P : ndarray, shape (6, 6)
        Terminal weight of ``x_N - x_d,N`` (added to ``Q`` at ``k = N``, see :func:`stage_weights`).
    """

    Q: FloatArray
    R: FloatArray
    P: FloatArray


@dataclass(frozen=True)
class Contraction:
    """The linear form of (12e) at the measured state: ``g (u_0 - h_aux) <= 0``.

    The rate of ``V2`` (eq. 21) is affine in the thrust, ``dV2/dt(x, u) = c(x) + g(x) u``, so
    ``dV2/dt(x, u_0) <= dV2/dt(x, h_aux(x))`` is this single half-space in ``u_0``.

    Attributes
    ----------
    g : ndarray, shape (n,)
        ``g(x) = s^T R(psi) B``, with ``s`` of eq. (13c) at the measured state and ``B`` the
        thrust allocation of (5): the thrust's contribution to ``dV2/dt`` is ``g u``.
    h_aux : ndarray, shape (n,)
        The auxiliary thrust [N] that (12e) compares with: ``h_sat(x)`` (the default) or the
        paper's unsaturated ``h(x) = B^+ tau(x)`` of eq. (23).
    """

    g: FloatArray
    h_aux: FloatArray

    @property
    def rhs(self) -> float:
        """float: ``g h_aux``, the largest admissible value of ``g u_0``."""
        return float(self.g @ self.h_aux)

    def violation(self, thrust: FloatArray) -> float:
        """``g (u_0 - h_aux)``; positive means (12e) is violated.

        Parameters
        ----------
        thrust : ndarray, shape (n,)
            The candidate first thrust ``u_0`` [N].

        Returns
        -------
        float
            ``g (thrust - h_aux) = dV2/dt(x, thrust) - dV2/dt(x, h_aux)``.
        """
        return float(self.g @ (thrust - self.h_aux))

    def scale(self, bounds: ThrustBox | FloatArray) -> float:
        """``sum |g_i| reach_i``: the size of ``g u`` over the thrust box, for relative checks.

        ``reach_i = max(|lower_i|, upper_i)`` (``u_max,i`` for a symmetric box).

        Parameters
        ----------
        bounds : ThrustBox or ndarray, shape (n,)
            The thrust box of (12d), or a symmetric bound ``u_max`` [N].

        Returns
        -------
        float
            ``max |g u|`` over the box enlarged to ``|u_i| <= reach_i``, the scale of the
            tolerances on :meth:`violation`.
        """
        reach = bounds.reach if isinstance(bounds, ThrustBox) else bounds
        return float(np.abs(self.g) @ reach)


@dataclass(frozen=True)
class Linearization:
    """The warm start and the discrete model linearized along it.

    The discrete model ``x_{k+1} = F(x_k, u_k)`` becomes ``dx_{k+1} = A_k dx_k + B_k du_k``
    in the deviations ``dx_k = x_k - x_bar_k`` and ``du_k = u_k - u_bar_k``.

    Attributes
    ----------
    x_bar : ndarray, shape (N + 1, 6)
        Warm-start states ``x_bar_0 .. x_bar_N`` (``x_bar_0`` the measured state ``x(t)``).
    u_bar : ndarray, shape (N, n)
        Warm-start thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].
    A : ndarray, shape (N, 6, 6)
        ``A_k = dF/dx`` at ``(x_bar_k, u_bar_k)``, i.e. ``dx_{k+1}/dx_k``, for ``k = 0 .. N-1``.
    B : ndarray, shape (N, 6, n)
        ``B_k = dF/du`` at ``(x_bar_k, u_bar_k)``, i.e. ``dx_{k+1}/du_k`` [per N] (not the
        allocation matrix ``B`` of (5)).
    error : ndarray, shape (N, 6)
        ``e_k = x_bar_k - x_d,k`` for ``k = 1 .. N``, heading wrapped to ``(-pi, pi]``.
    """

    x_bar: FloatArray
    u_bar: FloatArray
    A: FloatArray
    B: FloatArray
    error: FloatArray

    @property
    def horizon(self) -> int:
        """int: The horizon ``N``, the number of warm-start thrusts."""
        return int(self.u_bar.shape[0])


def rollout(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    bounds: ThrustBox | FloatArray,
    integrator: str = "euler",
    guess: FloatArray | None = None,
    first: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Roll the nominal model (``law.model``) forward from ``x0``.

    Under ``h_sat`` (``h`` clipped to the thrust box) when ``guess`` is None, else under the
    given thrusts (clipped): ``x_bar_0 = x0``, ``x_bar_{k+1} = F(x_bar_k, u_bar_k)`` (no
    disturbance) with ``u_bar_k = h_sat(x_bar_k) = clip(h(x_bar_k), lower, upper)``, ``h``
    evaluated with the reference at ``t_k``, or ``u_bar_k = clip(guess_k, lower, upper)``.
    Runs on the compiled kernels (:func:`lmpc_cvx.kernels.horizon.rollout_into`); the NumPy model
    (:func:`_rollout_numpy`, the readable reference).

    Parameters
    ----------
    law : Backstepping
        The auxiliary law ``h(x) = B^+ tau(x)`` of eq. (23); the steps run on its model (the
        controller's nominal model).
    x0 : ndarray, shape (6,)
        The measured state ``x(t) = [eta, nu]``.
    ref : AugmentedReference
        The reference at ``t_0 .. t_N`` (batched, ``N + 1`` samples; it fixes the horizon ``N``).
    dt : float
        The sampling period [s].
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].
    integrator : str
        The discrete model ``F``: ``"euler"`` or ``"rk4"``.
    guess : ndarray, shape (N, n), optional
        A thrust plan [N] to roll out instead of ``h_sat``; clipped to the box.
    first : ndarray, shape (n,), optional
        ``h_sat(x0)`` [N] when the caller has it already; used as ``u_bar_0`` as given
        when ``guess`` is None, ignored otherwise.

    Returns
    -------
    x_bar : ndarray, shape (N + 1, 6)
        The states ``x_bar_0 = x0 .. x_bar_N``.
    u_bar : ndarray, shape (N, n)
        The thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].
    """
    box = as_box(bounds)
    return _rollout_compiled(law, x0, ref, dt, box, integrator, guess, first)


def _rollout_compiled(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    box: ThrustBox,
    integrator: str,
    guess: FloatArray | None,
    first: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """:func:`rollout` on the compiled kernels (:func:`lmpc_cvx.kernels.horizon.rollout_into`), any vehicle."""
    N, n = ref.t.shape[0] - 1, box.n
    plan = np.empty((0, n)) if guess is None else np.ascontiguousarray(guess, dtype=float)
    given = np.empty(0) if (first is None or guess is not None) else np.ascontiguousarray(first, dtype=float)
    reference = Reference(
        np.empty((4, 0, 2)),
        np.ascontiguousarray(ref.eta, dtype=float),
        np.ascontiguousarray(ref.eta_dot, dtype=float),
        np.ascontiguousarray(ref.eta_ddot, dtype=float),
        np.empty((0, 6)),
    )
    ws = WarmStart(np.empty(n), np.empty(n), np.empty(n), np.empty((N + 1, 6)), np.empty((N, n)))
    rollout_into(
        law._vehicle,
        law._gains,
        records.box(box),
        reference,
        np.ascontiguousarray(x0, dtype=float),
        float(dt),
        integrator == "rk4",
        plan,
        given,
        ws,
    )
    return ws.x_bar, ws.u_bar


def _rollout_numpy(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    box: ThrustBox,
    integrator: str,
    guess: FloatArray | None,
    first: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """:func:`rollout` on the model's NumPy methods (any vehicle)."""
    model = law.model
    horizon = ref.t.shape[0] - 1
    plan = None if guess is None else box.clip(np.asarray(guess, dtype=float))
    x = np.array(x0, dtype=float)
    xs, us = np.empty((horizon + 1, NX)), np.empty((horizon, box.n))
    xs[0] = x
    for j in range(horizon):
        if plan is not None:
            u = plan[j]
        elif j == 0 and first is not None:
            u = np.asarray(first, dtype=float)
        else:
            h, _ = law.auxiliary(x, ref.t[j], ref.at(j))
            u = box.clip(h)
        x = model.step(x, u, dt, integrator=integrator)
        xs[j + 1], us[j] = x, u
    return xs, us


def tracking_error(x: FloatArray, x_ref: FloatArray) -> FloatArray:
    """``x - x_d`` with the heading component wrapped to ``(-pi, pi]``.

    Parameters
    ----------
    x : ndarray, shape (..., 6)
        States ``[eta, nu] = [x, y, psi, u, v, r]``.
    x_ref : ndarray, shape (..., 6)
        Reference states ``x_d``, broadcastable against ``x``.

    Returns
    -------
    ndarray, shape (..., 6)
        ``x - x_d``, with ``psi - psi_d`` wrapped to ``(-pi, pi]``.
    """
    e = x - x_ref
    e[..., 2] = wrap_angle(e[..., 2])
    return e


def linearize(
    model: FalconModel | VehicleModel,
    x_bar: FloatArray,
    u_bar: FloatArray,
    x_ref: FloatArray,
    dt: float,
    integrator: str = "euler",
) -> Linearization:
    """Jacobians of the discrete step along the warm start (batched over the horizon).

    ``A_k = dF/dx`` and ``B_k = dF/du`` at ``(x_bar_k, u_bar_k)``, ``k = 0 .. N-1``, analytic
    (``model.discrete_jacobians``), and the errors ``e_k = x_bar_k - x_d,k``,
    ``k = 1 .. N`` (:func:`tracking_error`).

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The prediction model (nominal, no disturbance).
    x_bar : ndarray, shape (N + 1, 6)
        Warm-start states ``x_bar_0 .. x_bar_N``.
    u_bar : ndarray, shape (N, n)
        Warm-start thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].
    x_ref : ndarray, shape (N + 1, 6)
        The reference state ``x_d`` at ``t_0 .. t_N``.
    dt : float
        The sampling period [s].
    integrator : str
        The discrete model ``F``: ``"euler"`` or ``"rk4"``.

    Returns
    -------
    Linearization
        ``x_bar``, ``u_bar``, the Jacobians ``A``, ``B`` and the errors ``e_1 .. e_N``.
    """
    A, B = model.discrete_jacobians(x_bar[:-1], u_bar, dt, integrator=integrator)
    return Linearization(x_bar, u_bar, A, B, tracking_error(x_bar[1:], x_ref[1:]))


def stage_weights(weights: Weights, horizon: int) -> FloatArray:
    """The state weights of stages 1..N: ``Q`` and, at ``k = N``, ``Q + P``; shape (N, 6, 6).

    Parameters
    ----------
    weights : Weights
        ``Q``, ``R`` and ``P`` of (12a).
    horizon : int
        The horizon ``N``.

    Returns
    -------
    ndarray, shape (N, 6, 6)
        ``W_1 .. W_N`` with ``W_k = Q`` for ``k < N`` and ``W_N = Q + P``.
    """
    W = np.broadcast_to(weights.Q, (horizon, NX, NX)).copy()
    W[-1] += weights.P
    return W


def prediction_matrix(lin: Linearization, bounds: ThrustBox | FloatArray) -> FloatArray:
    """``G`` with ``dx_{1..N} = G (w - w_bar)``: block lower triangular, shape (6N, nN).

    Block ``(k, j)`` (state ``k+1``, input ``j <= k``) is ``A_k ... A_{j+1} B_j diag(r)``
    (``u = c + diag(r) w``); built one block row at a time:
    ``G_k = A_k G_{k-1} + [0 .. B_k diag(r) .. 0]``.

    Parameters
    ----------
    lin : Linearization
        The warm start and the Jacobians ``A_k``, ``B_k``.
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box, or a symmetric bound ``u_max`` [N]: the scaling ``u_k = c + diag(r) w_k``.

    Returns
    -------
    G : ndarray, shape (6N, nN)
        Rows ``dx_1 .. dx_N`` (6 each), columns ``w_0 .. w_{N-1}`` (``n`` each).
    """
    box = as_box(bounds)
    N, nu = lin.horizon, box.n
    Bs = lin.B * box.radius  # d x_{k+1} / d w_k
    G = np.zeros((N, NX, N * nu))
    G[0, :, :nu] = Bs[0]
    for k in range(1, N):
        G[k] = lin.A[k] @ G[k - 1]
        G[k, :, k * nu : (k + 1) * nu] = Bs[k]
    return G.reshape(N * NX, N * nu)


def normalized_contraction_row(
    contraction: Contraction | None, bounds: ThrustBox | FloatArray
) -> tuple[FloatArray, float]:
    """(12e) in ``w_0``, normalized so that its row has unit 2-norm (when nonzero).

    With ``u_0 = c + diag(r) w_0``, ``g (u_0 - h_aux) <= 0`` reads ``a w_0 <= b`` with
    ``a = g diag(r) / ||g diag(r)||`` and ``b = g (h_aux - c) / ||g diag(r)||``.

    Parameters
    ----------
    contraction : Contraction or None
        (12e) at the measured state; ``None`` for none (the plain MPC).
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box, or a symmetric bound ``u_max`` [N].

    Returns
    -------
    row : ndarray, shape (n,)
        ``a``; zero when ``contraction`` is None or ``g = 0`` (``s = 0``).
    rhs : float
        ``b``; ``inf`` (a vacuous row) when ``contraction`` is None, ``0.0`` when ``g = 0``.
    """
    box = as_box(bounds)
    if contraction is None:
        return np.zeros(box.n), np.inf
    gw = contraction.g * box.radius
    norm = float(np.linalg.norm(gw))
    if norm == 0.0:  # s = 0: (12e) reads 0 <= 0
        return np.zeros(box.n), 0.0
    rhs = contraction.rhs if box.symmetric else contraction.rhs - float(contraction.g @ box.center)
    return gw / norm, rhs / norm


def thrust_cost(weights: Weights, box: ThrustBox, horizon: int) -> tuple[FloatArray, FloatArray | None]:
    """The thrust term of (12a) in normalized thrusts: ``||c + r w||_R^2 = w^T Rw w + q_u^T w + const``.

    Parameters
    ----------
    weights : Weights
        ``R`` of (12a), ``n x n``.
    box : ThrustBox
        The thrust box (center ``c``, half-widths ``r``).
    horizon : int
        The horizon ``N``.

    Returns
    -------
    Rw : ndarray, shape (n, n)
        ``diag(r) R diag(r)``.
    q_u : ndarray, shape (nN,) or None
        ``2 diag(r) R c`` for each stage; ``None`` for a symmetric box (``c = 0``).

    Raises
    ------
    InvalidArgumentError
        If ``R`` is not ``n x n`` for the box's ``n`` thrusters.
    """
    if weights.R.shape != (box.n, box.n):
        raise InvalidArgumentError(
            f"R must have shape ({box.n}, {box.n}) for the {box.n} thrusters, got shape {weights.R.shape}"
        )
    Rw = weights.R * np.outer(box.radius, box.radius)
    if box.symmetric:
        return Rw, None
    return Rw, np.tile(2.0 * box.radius * (weights.R @ box.center), horizon)


#: the range of the cost's size (:func:`cost_scale`) left unscaled (the paper's Falcon: 1e2 .. 2e5)
UNSCALED_COST = (1e-2, 1e6)
#: the size :func:`cost_scale` brings a cost outside that range to
SCALED_COST = 1e3


def cost_scale(h_max: float, q_max: float) -> float:
    """The factor the QP's cost is multiplied by, so that every vehicle's QP is numerically alike.

    The cost's size is ``m = max(h_max, q_max)``, the largest diagonal entry of the Hessian
    and the largest gradient entry at ``w = 0``. The factor is ``1`` while ``m`` lies in
    :data:`UNSCALED_COST`, otherwise the power of two that brings ``m`` nearest
    :data:`SCALED_COST`. A power of two scales every number exactly, so the minimizer is the
    same and only the solvers' absolute tolerances see the change. A 6000-tonne vessel gives
    ``m ~ 1e6 .. 1e8``; scaled, its QPs are solved as reliably as the Falcon's.

    Parameters
    ----------
    h_max : float
        The largest diagonal entry of the Hessian.
    q_max : float
        The largest absolute entry of the linear term.

    Returns
    -------
    float
        The factor, ``1.0`` or a power of two.
    """
    size = max(h_max, q_max)
    lo, hi = UNSCALED_COST
    if not math.isfinite(size) or lo <= size <= hi or size <= 0.0:
        return 1.0
    return 2.0 ** -round(math.log2(size / SCALED_COST))


class CondensedQP:
    """Builds the dense QP in ``w = (w_0, .., w_{N-1})``, ``u_k = c + diag(r) w_k`` (nN variables).

    ``0.5 w^T H w + f^T w`` equals ``J`` of (12a) up to a constant, with
    ``H = 2 (G^T Qbar G + Rbar)``, ``f = 2 G^T Qbar (e - G w_bar) + q_u``; one row, (12e) on
    ``w_0``; the box ``-1 <= w <= 1``. What does not change between steps (``Rbar``,
    ``Qbar``, bounds) is computed once here. ``Qbar = blkdiag(W_1 .. W_N)`` (:func:`stage_weights`),
    ``Rbar = blkdiag(diag(r) R diag(r))``, ``q_u`` the thrust cost's linear term for an
    asymmetric box (:func:`thrust_cost`), ``G`` of :func:`prediction_matrix` and
    ``e = (e_1, .., e_N)`` the warm start's errors.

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
        The factor :func:`cost_scale` applied to the cost of the last QP built (chosen at the
        first build, see :meth:`reset_scale`): its objective divided by ``scale`` is (12a) up
        to a constant.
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
        """The run's cost scale (:func:`cost_scale`): chosen at its first QP, then kept in :attr:`scale`.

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

        The cost is multiplied by :func:`cost_scale`, chosen at the first build after
        construction or :meth:`reset_scale` and kept (in :attr:`scale`), so that the QPs of
        one run are scaled alike.

        Parameters
        ----------
        lin : Linearization
            The warm start and the Jacobians at this step.
        contraction : Contraction or None
            (12e) at the measured state; ``None`` drops it (the plain MPC).

        Returns
        -------
        QP
            ``min 0.5 w^T H w + f^T w`` s.t. ``a w_0 <= b`` (:func:`normalized_contraction_row`)
            and ``-1 <= w <= 1``.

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


class SparseQP:
    """Builds the sparse QP in ``z = (dx_1, .., dx_N, w_0, .., w_{N-1})`` ((6 + n)N variables).

    Dynamics as equalities ``dx_{k+1} - A_k dx_k - B_k diag(r) w_k = B_k (c - u_bar_k)``
    (``dx_0 = 0``), the cost ``sum ||e_k + dx_k||_{W_k}^2 + ||c + diag(r) w_k||_R^2``, (12e)
    on ``w_0`` and the box ``-1 <= w <= 1``. The Hessian and the sparsity pattern of
    the constraints depend on ``N`` only and are built once; each step fills numbers.
    ``W_k`` are the weights of :func:`stage_weights` and ``e_k`` the warm start's errors.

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
        The factor :func:`cost_scale` applied to the cost of the last QP built (chosen at the
        first build, see :meth:`reset_scale`): its objective divided by ``scale`` is (12a) up
        to a constant.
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

    def reset_scale(self) -> None:
        """Let the next :meth:`build` choose the cost scale again (a new closed-loop run)."""
        self._fixed_scale = None

    @property
    def fixed_scale(self) -> float | None:
        """float or None: The run's cost scale, once its first QP chose it."""
        return self._fixed_scale

    def fix_scale(self, H: None, q: FloatArray) -> float:
        """The run's cost scale (:func:`cost_scale`): chosen at its first QP, then kept in :attr:`scale`.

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
            (:func:`normalized_contraction_row`) and ``-1 <= w <= 1``.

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


def condensed_qp(
    lin: Linearization, weights: Weights, bounds: ThrustBox | FloatArray, contraction: Contraction | None
) -> QP:
    """One-off :class:`CondensedQP` build (for inspection and tests).

    The cost may be scaled by :func:`cost_scale`; build with :class:`CondensedQP` to read the
    factor (``builder.scale``).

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


def sparse_qp(
    lin: Linearization, weights: Weights, bounds: ThrustBox | FloatArray, contraction: Contraction | None
) -> QP:
    """One-off :class:`SparseQP` build (for inspection and tests).

    The cost may be scaled by :func:`cost_scale`; build with :class:`SparseQP` to read the
    factor (``builder.scale``).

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


def horizon_cost(
    model: FalconModel | VehicleModel,
    x0: FloatArray,
    thrusts: FloatArray,
    x_ref: FloatArray,
    weights: Weights,
    dt: float,
    integrator: str = "euler",
) -> float:
    """The cost (12a) of a thrust plan ``(N, n)`` rolled out on the nonlinear model.

    ``x_ref`` holds the reference states at ``t_0 .. t_N``; heading errors are wrapped.
    With ``x_0 = x0`` and ``x_{k+1} = F(x_k, u_k)`` (no disturbance),
    ``J = sum_{k=1}^{N} ||x_k - x_d,k||_{W_k}^2 + sum_{k=0}^{N-1} ||u_k||_R^2``, ``W_k`` of
    :func:`stage_weights` (``W_N = Q + P``).

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The model the plan is rolled out on.
    x0 : ndarray, shape (6,)
        The initial state ``x_0``.
    thrusts : ndarray, shape (N, n)
        The plan ``u_0 .. u_{N-1}`` [N], applied as given (not clipped).
    x_ref : ndarray, shape (N + 1, 6)
        The reference state ``x_d`` at ``t_0 .. t_N`` (``x_d,0`` is not used).
    weights : Weights
        ``Q``, ``R`` and ``P`` of (12a).
    dt : float
        The sampling period [s].
    integrator : str
        The discrete model ``F``: ``"euler"`` or ``"rk4"``.

    Returns
    -------
    float
        The cost ``J``.
    """
    W = stage_weights(weights, len(thrusts))
    x = np.asarray(x0, dtype=float)
    J = 0.0
    for k, u in enumerate(np.asarray(thrusts, dtype=float)):
        x = model.step(x, u, dt, integrator=integrator)
        e = tracking_error(x, x_ref[k + 1])
        J += float(e @ W[k] @ e + u @ weights.R @ u)
    return J
