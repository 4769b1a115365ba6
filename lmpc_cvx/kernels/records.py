"""The typed records the kernels take: NamedTuples of arrays, one per role.

Numba passes a NamedTuple to a kernel as one typed argument, so a kernel's signature reads
like its math (``law_into(vehicle, gains, x, ...)``) and the layout of a role's arrays is
written once, here. Records of numbers that do not change (:class:`Vehicle`, :class:`Box`,
:class:`Gains`, :class:`Costs`) are built from the public objects by the functions below;
records of buffers (:class:`Reference`, :class:`WarmStart`, :class:`Linearization`,
:class:`Condensed`, :class:`Sparse`, :class:`Answer`) are allocated once per controller by
:mod:`lmpc_cvx.step.buffers`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

Array = Any  #: a contiguous float64 NumPy array (typed loosely: Numba reads the real dtype)


def _arr(a: Any) -> Array:
    """A writable contiguous float64 copy (one array type for every record, so one compiled kernel)."""
    return np.array(a, dtype=float, order="C")


class Vehicle(NamedTuple):
    """A planar vehicle's numbers: ``nu' = M^-1 (B u + d - C(nu) nu - D(nu) nu)`` (eq. (6)).

    Attributes
    ----------
    M, Minv : ndarray, shape (3, 3)
        The inertia ``M_rigid + M_added`` and its inverse.
    Dl : ndarray, shape (3, 3)
        ``D_linear``.
    Dq : ndarray, shape (3,)
        ``D_quadratic`` (``D(nu) = D_linear + diag(D_quadratic |nu|)``).
    coriolis : bool
        Whether ``C(nu)`` (the planar skew form of ``a = M nu``) is in the model.
    B : ndarray, shape (3, n)
        The thruster configuration matrix.
    Bp : ndarray, shape (n, 3)
        Its Moore-Penrose inverse (the allocation of (23)).
    """

    M: Array
    Minv: Array
    Dl: Array
    Dq: Array
    coriolis: bool
    B: Array
    Bp: Array


def vehicle(model: Any) -> Vehicle:
    """The :class:`Vehicle` record of a :class:`~lmpc_cvx.VehicleModel`.

    Parameters
    ----------
    model : VehicleModel
        The vehicle: its ``M``, ``M_inv``, ``D_linear``, ``D_quadratic``, ``vehicle.coriolis``,
        ``B`` and ``B_pinv``.

    Returns
    -------
    Vehicle
    """
    coriolis = model.vehicle.coriolis
    return Vehicle(
        _arr(model.M),
        _arr(model.M_inv),
        _arr(model.D_linear),
        _arr(model.D_quadratic),
        bool(coriolis),
        _arr(model.B),
        _arr(model.B_pinv),
    )


class Box(NamedTuple):
    """The thrust box (12d) ``lower <= u <= upper`` and its normalization ``u = c + diag(r) w``.

    Attributes
    ----------
    lower, upper : ndarray, shape (n,)
        The bounds [N].
    center, radius : ndarray, shape (n,)
        ``c = (upper + lower) / 2`` and ``r = (upper - lower) / 2``.
    reach : ndarray, shape (n,)
        ``max(|lower|, upper)``, the scale of (12e)'s tolerance.
    symmetric : bool
        Whether ``c = 0`` (the normalization is then ``u = diag(r) w`` exactly).
    """

    lower: Array
    upper: Array
    center: Array
    radius: Array
    reach: Array
    symmetric: bool


def box(thrust_box: Any) -> Box:
    """The :class:`Box` record of a :class:`~lmpc_cvx.ThrustBox`.

    Parameters
    ----------
    thrust_box : ThrustBox
        The box.

    Returns
    -------
    Box
    """
    b = thrust_box
    return Box(_arr(b.lower), _arr(b.upper), _arr(b.center), _arr(b.radius), _arr(b.reach), bool(b.symmetric))


class Gains(NamedTuple):
    """The gains ``K_p``, ``K_d`` (3 x 3) of the backstepping law (23)."""

    Kp: Array
    Kd: Array


def gains(Kp: Any, Kd: Any) -> Gains:
    """The :class:`Gains` record of two 3 x 3 matrices.

    Parameters
    ----------
    Kp, Kd : array_like, shape (3, 3)
        The gains.

    Returns
    -------
    Gains
    """
    return Gains(_arr(Kp), _arr(Kd))


class Reference(NamedTuple):
    """The augmented reference (7)-(10) at ``t_0 .. t_N`` (buffers).

    Attributes
    ----------
    D : ndarray, shape (4, N + 1, 2)
        The position ``p_d`` and its first three derivatives.
    eta, eta_dot, eta_ddot : ndarray, shape (N + 1, 3)
        ``eta_d`` and its first two derivatives.
    state : ndarray, shape (N + 1, 6)
        ``x_d = [eta_d, u_d, 0, r_d]``.
    """

    D: Array
    eta: Array
    eta_dot: Array
    eta_ddot: Array
    state: Array


class WarmStart(NamedTuple):
    """The law at the measured state and the warm start along the horizon (buffers).

    Attributes
    ----------
    h, g, h_sat : ndarray, shape (n,)
        ``h(x)`` of (23), the row ``g(x)`` of (12e) and ``h_sat(x)``.
    x_bar : ndarray, shape (N + 1, 6)
        The warm-start states.
    u_bar : ndarray, shape (N, n)
        The warm-start thrusts [N].
    """

    h: Array
    g: Array
    h_sat: Array
    x_bar: Array
    u_bar: Array


class Linearization(NamedTuple):
    """The discrete model linearized along the warm start (buffers).

    Attributes
    ----------
    A : ndarray, shape (N, 6, 6)
        ``A_k = dx+/dx``.
    B : ndarray, shape (N, 6, n)
        ``B_k = dx+/du`` (per N of thrust).
    error : ndarray, shape (N, 6)
        ``e_k = x_bar_k - x_d,k``, ``k = 1 .. N``, heading wrapped.
    """

    A: Array
    B: Array
    error: Array


class Costs(NamedTuple):
    """The cost (12a) on the horizon, in normalized thrusts.

    Attributes
    ----------
    W : ndarray, shape (N, 6, 6)
        The stage weights of ``x_1 .. x_N`` (``Q`` and the terminal ``P``).
    Rbar2 : ndarray, shape (nN, nN)
        ``2 blkdiag(diag(r) R diag(r))`` (empty in the sparse form).
    q_u : ndarray, shape (nN,) or (0,)
        The thrust cost's linear term (empty for a symmetric box).
    """

    W: Array
    Rbar2: Array
    q_u: Array


class Condensed(NamedTuple):
    """The condensed QP's numbers (buffers).

    Attributes
    ----------
    G : ndarray, shape (N, 6, nN)
        The prediction matrix's blocks ``G_kj`` (``j <= k``; the others stay zero).
    w_bar : ndarray, shape (nN,)
        The warm start's normalized thrusts.
    H : ndarray, shape (nN, nN)
        The Hessian ``2 (G^T Qbar G + Rbar)``, cost-scaled.
    f : ndarray, shape (nN,)
        The gradient, cost-scaled.
    """

    G: Array
    w_bar: Array
    H: Array
    f: Array


class Sparse(NamedTuple):
    """The sparse QP's changing numbers (buffers), unscaled.

    Attributes
    ----------
    vals : ndarray
        The constraint matrix's entries in the builder's order (before its CSC permutation),
        the (12e) row's ``n`` entries last.
    beq : ndarray, shape (6N,)
        ``B_k (c - u_bar_k)``: the dynamics rows' right-hand side.
    q : ndarray, shape ((6 + n) N,)
        The gradient (its thrust part fixed at construction).
    """

    vals: Array
    beq: Array
    q: Array


class Answer(NamedTuple):
    """A solution's plan and the candidate first thrust (outputs of :mod:`~lmpc_cvx.kernels.finish`).

    Attributes
    ----------
    thrusts : ndarray, shape (N, n)
        The planned thrusts [N].
    states : ndarray, shape (N + 1, 6)
        Their linearized prediction.
    thrust : ndarray, shape (n,)
        The first thrust clipped to the box [N].
    """

    thrusts: Array
    states: Array
    thrust: Array
