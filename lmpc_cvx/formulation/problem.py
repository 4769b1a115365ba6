"""The data of problem (12): its weights, (12e), the linearization's record and the cost (12a).

The shared pieces of the LMPC's QPs (:mod:`~lmpc_cvx.formulation.condensed`,
:mod:`~lmpc_cvx.formulation.sparse`) and of the NMPC's NLP: :class:`Weights`, :class:`Contraction`
(12e), :class:`Linearization` (what :func:`~lmpc_cvx.formulation.linearization.linearize`
returns), the stage weights, the thrust term in normalized thrusts, the normalized (12e) row, the
cost scale, the tracking error and the cost of a plan on the nonlinear model.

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

from .._validation import FloatArray
from ..errors import InvalidArgumentError
from ..model import NX, FalconModel, wrap_angle
from ..thrust import ThrustBox, as_box
from ..vehicles.model import VehicleModel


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
