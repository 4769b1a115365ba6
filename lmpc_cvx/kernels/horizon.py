"""The warm start of a step and the model linearized along it.

The warm start rolls the nominal model out from the measured state under the saturated law
``h_sat`` of (23) (or along a given plan, clipped to the box): ``x_bar_0 = x``,
``x_bar_{k+1} = F(x_bar_k, u_bar_k)``. The linearization is ``dx_{k+1} = A_k dx_k + B_k du_k``
along it, with the tracking errors ``e_k = x_bar_k - x_d,k``. The readable NumPy reference is
:func:`lmpc_cvx.formulation.linearization.rollout` and :func:`lmpc_cvx.formulation.linearization.linearize`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import HELPER, KERNEL, STAGE, njit
from .dynamics import euler_jacobians_into, rk4_jacobians_into, step_into, thrust_jacobian, wrap
from .law import law_into
from .linking import optimize_size
from .records import Box, Gains, Linearization, Reference, Vehicle, WarmStart


@njit(**HELPER)
def _fastest(x: Any, fastest: float) -> float:
    """The larger of ``fastest`` and the speeds ``|nu|`` of ``x`` (NaN propagates)."""
    for i in range(3, 6):
        a = abs(x[i])
        if not a <= fastest:
            fastest = a
    return fastest


@njit(**STAGE)
def rollout_into(
    v: Vehicle, K: Gains, box: Box, ref: Reference, x0: Any, dt: float, rk4: bool, plan: Any, first: Any, ws: WarmStart
) -> float:
    """The warm start from ``x0`` into ``ws.x_bar`` ``(N + 1, 6)`` and ``ws.u_bar`` ``(N, n)``.

    Parameters
    ----------
    v : Vehicle
        The nominal vehicle.
    K : Gains
        The gains of the law.
    box : Box
        The thrust box.
    ref : Reference
        The reference at ``t_0 .. t_N``.
    x0 : ndarray, shape (6,)
        The measured state.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out (clipped); empty: under ``h_sat``.
    first : ndarray, shape (n,) or (0,)
        ``h_sat(x0)`` when known (used as ``u_0`` under the law); empty otherwise.
    ws : WarmStart
        Out: ``x_bar`` and ``u_bar`` (``h`` and ``g`` are the law's scratch).

    Returns
    -------
    float
        The largest speed ``|nu|`` along the rollout, ``x0`` included (NaN if it is not finite).
    """
    xs, us = ws.x_bar, ws.u_bar
    N, n = us.shape
    for i in range(6):
        xs[0, i] = x0[i]
    u = np.empty(n)
    h, g = np.empty(n), np.empty(n)
    lower, upper = box.lower, box.upper
    fastest = _fastest(x0, 0.0)
    for j in range(N):
        x = xs[j]
        if plan.shape[0] > 0:
            for i in range(n):
                u[i] = min(max(plan[j, i], lower[i]), upper[i])
        elif j == 0 and first.shape[0] > 0:
            for i in range(n):
                u[i] = first[i]  # h_sat(x0) as given
        else:
            law_into(v, K, x, ref.eta[j], ref.eta_dot[j], ref.eta_ddot[j], h, g)
            for i in range(n):
                u[i] = min(max(h[i], lower[i]), upper[i])
        step_into(v, x, u, dt, rk4, xs[j + 1])
        for i in range(n):
            us[j, i] = u[i]
        fastest = _fastest(xs[j + 1], fastest)
    return fastest


@njit(**HELPER)
def predict(
    v: Vehicle, K: Gains, box: Box, ref: Reference, x: Any, dt: float, rk4: bool, plan: Any, ws: WarmStart
) -> Any:
    """The law at the measured state into ``ws.h``, ``ws.g``, ``ws.h_sat``, then the warm start from it.

    ``u_bar_0 = h_sat(x)`` and ``u_bar_k = h_sat(x_bar_k)`` (or the clipped ``plan`` when one is
    given); the arguments are those of :func:`rollout_into`.

    Returns
    -------
    fastest : float
        The largest speed ``|nu|`` along the warm start, ``x`` included (NaN if it is not finite).
    finite : bool
        Whether ``h(x)`` and ``g(x)`` are finite (else nothing else was computed).
    """
    optimize_size()
    h, g, h_sat = ws.h, ws.g, ws.h_sat
    law_into(v, K, x, ref.eta[0], ref.eta_dot[0], ref.eta_ddot[0], h, g)
    finite = True
    for i in range(h.shape[0]):
        h_sat[i] = min(max(h[i], box.lower[i]), box.upper[i])
        finite = finite and math.isfinite(h[i]) and math.isfinite(g[i])
    if not finite:
        return math.nan, False
    return rollout_into(v, K, box, ref, x, dt, rk4, plan, h_sat, ws), True


@njit(**HELPER)
def linearize(v: Vehicle, ws: WarmStart, state: Any, dt: float, rk4: Any, lin: Linearization) -> None:
    """The Jacobians along the warm start into ``lin.A``, ``lin.B`` and its errors into ``lin.error``.

    Parameters
    ----------
    v : Vehicle
        The nominal vehicle.
    ws : WarmStart
        The warm start (``x_bar``, ``u_bar``).
    state : ndarray, shape (N + 1, 6)
        The reference state ``x_d`` at ``t_0 .. t_N``.
    dt : float
        The step [s].
    rk4 : bool or None
        RK4 (else explicit Euler: ``A_k = I + dt J(x_k)``, ``B_k = dt [0; M^-1 B]``); ``None``
        is Euler known when compiling (:data:`~lmpc_cvx.kernels.dynamics.EULER`: the RK4 code is
        not compiled).
    lin : Linearization
        Out: ``A_k``, ``B_k`` and ``e_k = x_bar_k - x_d,k`` (``k = 1 .. N``, heading wrapped).
    """
    xs, us, error = ws.x_bar, ws.u_bar, lin.error
    N = us.shape[0]
    Fu = thrust_jacobian(v, us.shape[1])
    if rk4 is not None and rk4:
        rk4_jacobians_into(v, xs, us, Fu, dt, lin.A, lin.B)
    else:
        euler_jacobians_into(v, xs, Fu, dt, lin.A, lin.B)
    for k in range(N):
        for i in range(6):
            error[k, i] = xs[k + 1, i] - state[k + 1, i]
        error[k, 2] = wrap(error[k, 2])


@njit(**KERNEL)
def plan_cost(v: Vehicle, x0: Any, us: Any, x_ref: Any, W: Any, R: Any, dt: float, rk4: Any) -> tuple[float, float]:
    """The cost (12a) of the plan ``us`` (N, n) rolled out from ``x0`` on the model (the SQP's merit) and its size.

    ``J = sum_k e_k' W_k e_k + u_k' R u_k`` with ``e_k = x_{k+1} - x_d,k+1`` (heading wrapped),
    ``x_ref`` the reference at ``t_0 .. t_N`` and ``W`` (N, 6, 6) the stage weights. The NumPy
    reference is :func:`lmpc_cvx.formulation.problem.horizon_cost`.

    The size bounds what the rounding of ``J`` scales with: the magnitudes of its terms, and
    the rounding of the states, which grows along the horizon in proportion to the states
    themselves (``(k + 1) |x_k+1|`` and ``|x_d,k+1|``) and enters ``J`` through ``2 |W_k e_k|``::

        size = sum_k |e_k|' |W_k| |e_k| + 2 (k + 1) |W_k e_k|' (|x_k+1| + |x_d,k+1|) + |u_k|' |R| |u_k|

    so that ``J`` is exact to a small multiple of ``eps * size``.
    """
    x = np.empty(6)
    e = np.empty(6)
    for i in range(6):
        x[i] = x0[i]
    J = 0.0
    size = 0.0
    n = us.shape[1]
    for k in range(us.shape[0]):
        u = us[k]
        step_into(v, x, u, dt, rk4, x)
        for a in range(6):
            e[a] = x[a] - x_ref[k + 1, a]
        e[2] = wrap(e[2])
        for a in range(6):
            We = 0.0
            for b in range(6):
                term = e[a] * W[k, a, b] * e[b]
                J += term
                size += abs(term)
                We += W[k, a, b] * e[b]
            size += 2.0 * (k + 1) * abs(We) * (abs(x[a]) + abs(x_ref[k + 1, a]))
        for i in range(n):
            for j in range(n):
                term = u[i] * R[i, j] * u[j]
                J += term
                size += abs(term)
    return J, size
