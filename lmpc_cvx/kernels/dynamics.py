"""Eq. (6) in Fossen's planar form, its Jacobian, and one Euler or RK4 step with its sensitivities.

``eta' = R(psi) nu``, ``nu' = M^-1 (tau - C(nu) nu - D(nu) nu)`` with ``tau = B u + d``,
``C(nu) = [[0, 0, -a_2], [0, 0, a_1], [a_2, -a_1, 0]]`` for ``a = M nu`` and
``D(nu) = D_linear + diag(D_quadratic |nu|)`` (for the Falcon's diagonal ``M`` and ``D`` this is
the paper's eq. (3)-(6)). The readable NumPy reference is :class:`lmpc_cvx.VehicleModel`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import HELPER, KERNEL, STAGE, njit
from .records import Vehicle

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: the ``rk4`` argument of Euler steps known when compiling: a ``None`` argument is a type of
#: its own, and Numba prunes the branches on ``rk4 is None`` before it compiles them, so an
#: Euler run never compiles the RK4 code (the RK4 Jacobian is two thirds of it)
EULER = None


@njit(**STAGE)
def reduce_angle(a: float) -> float:
    """``a`` if ``|a| <= pi``, else the same angle in ``[-pi, pi]``, accurately at any size.

    ``atan2(sin a, cos a)``: libm reduces the argument of ``sin`` and ``cos`` exactly, where
    ``a - 2 pi k`` in floats is off by ``k`` times the rounding of ``2 pi`` (4e-8 rad at
    ``|a| = 1e9``). The NumPy twin is :func:`lmpc_cvx.vehicles.frames.reduce_angle`.
    """
    if abs(a) <= _PI:
        return a
    return math.atan2(math.sin(a), math.cos(a))


@njit(**HELPER)
def wrap(a: float) -> float:
    """An angle wrapped to ``(-pi, pi]`` (after :func:`reduce_angle`, so at any size)."""
    return _PI - (_PI - reduce_angle(a)) % _TWO_PI


@njit(**HELPER)
def coriolis_damping(v: Vehicle, nu: Any, w: Any) -> Any:
    """``C(nu) w + D(nu) w`` (a 3-tuple) for the 3-tuples ``nu`` and ``w``."""
    v0, v1, v2 = nu
    w0, w1, w2 = w
    Dl, Dq, M = v.Dl, v.Dq, v.M
    o0 = Dq[0] * abs(v0) * w0 + Dl[0, 0] * w0 + Dl[0, 1] * w1 + Dl[0, 2] * w2
    o1 = Dq[1] * abs(v1) * w1 + Dl[1, 0] * w0 + Dl[1, 1] * w1 + Dl[1, 2] * w2
    o2 = Dq[2] * abs(v2) * w2 + Dl[2, 0] * w0 + Dl[2, 1] * w1 + Dl[2, 2] * w2
    if v.coriolis:
        a0 = M[0, 0] * v0 + M[0, 1] * v1 + M[0, 2] * v2
        a1 = M[1, 0] * v0 + M[1, 1] * v1 + M[1, 2] * v2
        o0 += -a1 * w2
        o1 += a0 * w2
        o2 += a1 * w0 - a0 * w1
    return o0, o1, o2


@njit(**HELPER)
def xdot(v: Vehicle, x: Any, tau: Any) -> Any:
    """``f(x)`` of eq. (6) (a 6-tuple) for the generalized force ``tau = B u + d`` (a 3-tuple)."""
    c, s = math.cos(x[2]), math.sin(x[2])
    u, w, r = x[3], x[4], x[5]
    f0, f1, f2 = coriolis_damping(v, (u, w, r), (u, w, r))
    d0, d1, d2 = tau[0] - f0, tau[1] - f1, tau[2] - f2
    Minv = v.Minv
    return (
        c * u - s * w,
        s * u + c * w,
        r,
        0.0 + Minv[0, 0] * d0 + Minv[0, 1] * d1 + Minv[0, 2] * d2,
        0.0 + Minv[1, 0] * d0 + Minv[1, 1] * d1 + Minv[1, 2] * d2,
        0.0 + Minv[2, 0] * d0 + Minv[2, 1] * d1 + Minv[2, 2] * d2,
    )


@njit(**HELPER)
def jacobian(v: Vehicle, x: Any, J: Any, dF: Any) -> None:
    """``J = df/dx`` (6 x 6) at ``x``; ``dF`` is 3 x 3 scratch for ``d(C(nu) nu + D(nu) nu)/dnu``."""
    for a in range(6):
        for b in range(6):
            J[a, b] = 0.0
    psi, su, sv, r = x[2], x[3], x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    J[0, 2] = -s * su - c * sv
    J[1, 2] = c * su - s * sv
    J[0, 3], J[0, 4] = c, -s
    J[1, 3], J[1, 4] = s, c
    J[2, 5] = 1.0
    M, Minv, Dl, Dq = v.M, v.Minv, v.Dl, v.Dq
    for i in range(3):
        for j in range(3):
            dF[i, j] = Dl[i, j]
        dF[i, i] += 2.0 * Dq[i] * abs(x[3 + i])
    if v.coriolis:
        a0 = M[0, 0] * su + M[0, 1] * sv + M[0, 2] * r
        a1 = M[1, 0] * su + M[1, 1] * sv + M[1, 2] * r
        for j in range(3):
            dF[0, j] += -r * M[1, j]
            dF[1, j] += r * M[0, j]
            dF[2, j] += su * M[1, j] - sv * M[0, j]
        dF[0, 2] += -a1
        dF[1, 2] += a0
        dF[2, 0] += a1
        dF[2, 1] += -a0
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += Minv[i, k] * dF[k, j]
            J[3 + i, 3 + j] = -acc


@njit(**HELPER)
def thrust_force(B: Any, u: Any) -> Any:
    """``B u``, the generalized force of the thrusts ``u`` (a 3-tuple)."""
    t0 = t1 = t2 = 0.0
    for j in range(B.shape[1]):
        t0 += B[0, j] * u[j]
        t1 += B[1, j] * u[j]
        t2 += B[2, j] * u[j]
    return t0, t1, t2


@njit(**HELPER)
def _ahead(x: Any, h: float, k: Any) -> Any:
    """``x + h k`` (a 6-tuple)."""
    return (x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3], x[4] + h * k[4], x[5] + h * k[5])


@njit(**HELPER)
def integrate(v: Vehicle, x: Any, tau: Any, dt: float, rk4: bool, out: Any) -> None:
    """One Euler or classical RK4 step with ``tau`` held, into ``out`` (shape (6,); it may be ``x``).

    ``rk4`` is a bool, or ``None`` for Euler known when compiling (:data:`EULER`).
    """
    x0 = (x[0], x[1], x[2], x[3], x[4], x[5])  # read before ``out`` is written
    k1 = xdot(v, x0, tau)
    if rk4 is None or not rk4:
        for i in range(6):
            out[i] = x0[i] + dt * k1[i]
        return
    h = 0.5 * dt
    k2 = xdot(v, _ahead(x0, h, k1), tau)
    k3 = xdot(v, _ahead(x0, h, k2), tau)
    k4 = xdot(v, _ahead(x0, dt, k3), tau)
    c = dt / 6.0
    for i in range(6):
        out[i] = x0[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(**HELPER)
def step_into(v: Vehicle, x: Any, u: Any, dt: float, rk4: bool, out: Any) -> None:
    """One Euler or RK4 step with the thrust ``u`` held and no disturbance, into ``out`` (it may be ``x``)."""
    integrate(v, x, thrust_force(v.B, u), dt, rk4, out)


@njit(**KERNEL)
def step(v: Vehicle, x: Any, u: Any, d: Any, dt: float, rk4: bool) -> Any:
    """One Euler or RK4 step ``x+ = F(x, u)`` with the thrust ``u`` and the disturbance ``d`` held.

    Parameters
    ----------
    v : Vehicle
        The vehicle.
    x : ndarray, shape (6,)
        The state.
    u : ndarray, shape (n,)
        The thrust [N].
    d : ndarray, shape (3,)
        The body-frame generalized disturbance force [N, N, N m].
    dt : float
        The step [s].
    rk4 : bool or None
        RK4 (else explicit Euler; ``None``: Euler known when compiling, :data:`EULER`).

    Returns
    -------
    ndarray, shape (6,)
        The next state.
    """
    t0, t1, t2 = thrust_force(v.B, u)
    out = np.empty(6)
    integrate(v, x, (t0 + d[0], t1 + d[1], t2 + d[2]), dt, rk4, out)
    return out


@njit(**STAGE)
def _rk4_stage(J: Any, c: float, K: Any, Ku: Any, Fu: Any, T: Any, Tu: Any) -> None:
    """``K <- J (I + c K)``, ``Ku <- J (c Ku) + Fu``: one stage's sensitivities (``T``, ``Tu`` scratch)."""
    n = Ku.shape[1]
    for a in range(6):
        for b in range(6):
            T[a, b] = (1.0 if a == b else 0.0) + c * K[a, b]
        for i in range(n):
            Tu[a, i] = c * Ku[a, i]
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for j in range(6):
                acc += J[a, j] * T[j, b]
            K[a, b] = acc
        for i in range(n):
            acc = 0.0
            for j in range(6):
                acc += J[a, j] * Tu[j, i]
            Ku[a, i] = acc + Fu[a, i]


@njit(**STAGE)
def _rk4_scratch(n: int) -> Any:
    """The buffers of :func:`_rk4_jacobians`, made once per horizon."""
    return (
        np.empty((6, 6)),
        np.empty((3, 3)),
        np.empty((6, 6)),
        np.empty((6, 6)),
        np.empty((6, 6)),
        np.empty((6, n)),
        np.empty((6, n)),
        np.empty((6, n)),
        np.empty(6),
    )


@njit(**STAGE)
def _rk4_jacobians(v: Vehicle, x: Any, u: Any, dt: float, Fu: Any, A: Any, Bd: Any, scratch: Any) -> None:
    """``(dx+/dx, dx+/du)`` of one RK4 step into ``A`` (6, 6) and ``Bd`` (6, n), by the chain rule.

    The stages' sensitivities ``k_i x = J_i (I + c_i k_(i-1) x)``, ``k_i u = J_i (c_i k_(i-1) u) + Fu``,
    summed as ``k1 + 2 k2 + 2 k3 + k4`` in that order; ``scratch`` from :func:`_rk4_scratch`.
    """
    n = Fu.shape[1]
    h = 0.5 * dt
    J, dF, K, T, S, Ku, Tu, Su, y = scratch
    tau = thrust_force(v.B, u)
    kv = xdot(v, (x[0], x[1], x[2], x[3], x[4], x[5]), tau)
    jacobian(v, x, K, dF)  # k1x = J1, k1u = Fu
    for a in range(6):
        for b in range(6):
            S[a, b] = K[a, b]
        for i in range(n):
            Su[a, i] = Fu[a, i]
            Ku[a, i] = Fu[a, i]
    for stage in range(3):  # k2, k3, k4: the state c k ahead (c = dt/2, dt/2, dt)
        c = dt if stage == 2 else h
        for i in range(6):
            y[i] = x[i] + c * kv[i]
        if stage < 2:
            kv = xdot(v, (y[0], y[1], y[2], y[3], y[4], y[5]), tau)
        jacobian(v, y, J, dF)
        _rk4_stage(J, c, K, Ku, Fu, T, Tu)
        w = 1.0 if stage == 2 else 2.0
        for a in range(6):
            for b in range(6):
                S[a, b] += w * K[a, b]
            for i in range(n):
                Su[a, i] += w * Ku[a, i]
    c6 = dt / 6.0
    for a in range(6):
        for b in range(6):
            A[a, b] = (1.0 if a == b else 0.0) + c6 * S[a, b]
        for i in range(n):
            Bd[a, i] = c6 * Su[a, i]


@njit(**STAGE)
def thrust_jacobian(v: Vehicle, n: int) -> Any:
    """``df/du = [0; M^-1 B]`` (6 x n), the thrusts' Jacobian of eq. (6) (a new array)."""
    Fu = np.empty((6, n))
    Minv, B = v.Minv, v.B
    for a in range(3):
        for i in range(n):
            Fu[a, i] = 0.0
            Fu[3 + a, i] = Minv[a, 0] * B[0, i] + Minv[a, 1] * B[1, i] + Minv[a, 2] * B[2, i]  # M^-1 B
    return Fu


@njit(**STAGE)
def euler_jacobians_into(v: Vehicle, xs: Any, Fu: Any, dt: float, A: Any, Bd: Any) -> None:
    """The Euler step's ``A_k = I + dt J(x_k)``, ``B_k = dt Fu`` along ``xs`` into ``A`` (N, 6, 6), ``Bd`` (N, 6, n).

    ``Fu`` is :func:`thrust_jacobian`; ``xs`` has ``N`` rows or more (the first ``N`` are read).
    """
    n = Fu.shape[1]
    J = np.empty((6, 6))
    dF = np.empty((3, 3))
    for k in range(A.shape[0]):
        jacobian(v, xs[k], J, dF)
        for a in range(6):
            for b in range(6):
                A[k, a, b] = dt * J[a, b]
            A[k, a, a] += 1.0
            for i in range(n):
                Bd[k, a, i] = dt * Fu[a, i]


@njit(**STAGE)
def rk4_jacobians_into(v: Vehicle, xs: Any, us: Any, Fu: Any, dt: float, A: Any, Bd: Any) -> None:
    """The RK4 step's ``(A_k, B_k)`` along ``(xs, us)`` into ``A`` (N, 6, 6) and ``Bd`` (N, 6, n).

    Each step's by :func:`_rk4_jacobians`; ``Fu`` is :func:`thrust_jacobian`.
    """
    scratch = _rk4_scratch(Fu.shape[1])
    for k in range(us.shape[0]):
        _rk4_jacobians(v, xs[k], us[k], dt, Fu, A[k], Bd[k], scratch)
