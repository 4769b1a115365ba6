"""Compiled kernels of the per-step path for any vehicle (Numba), checked against the NumPy model.

The warm start of every LMPC and NMPC step rolls the nominal model out ``N`` times under the
auxiliary law ``h_sat``, and the linearization evaluates the Jacobians of ``N`` steps: small
3- and 6-vectors, where NumPy's per-call overhead dominates. These kernels compute the same
formulas as :class:`~lmpc_cvx.VehicleModel` (eq. (1)-(6) in Fossen's general form) and the
general law (23) of :class:`~lmpc_cvx.Backstepping`, in loops that Numba compiles
(``@njit(cache=True)``: a process compiles once per machine, later processes load the cache).
The NumPy implementation stays the readable reference; the tests compare the two to 1e-12.

Every vehicle takes these, the Falcon included (the ``falcon`` preset of the one model). Without
Numba installed, everything runs on the NumPy model (:data:`AVAILABLE` is False).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from solvers._compiled import AVAILABLE as AVAILABLE  # whether Numba is installed
from solvers._compiled import njit as njit  # Numba's njit, or without Numba the plain function

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _wrap(a: float) -> float:
    return _PI - (_PI - a) % _TWO_PI


@njit(cache=True)
def _cd(v0: float, v1: float, v2: float, w0: float, w1: float, w2: float, M: Any, Dl: Any, Dq: Any, cor: bool) -> Any:
    """``C(nu) w + D(nu) w`` for ``nu = (v0, v1, v2)``, with ``C`` the planar skew form of ``a = M nu``."""
    o0 = Dq[0] * abs(v0) * w0 + Dl[0, 0] * w0 + Dl[0, 1] * w1 + Dl[0, 2] * w2
    o1 = Dq[1] * abs(v1) * w1 + Dl[1, 0] * w0 + Dl[1, 1] * w1 + Dl[1, 2] * w2
    o2 = Dq[2] * abs(v2) * w2 + Dl[2, 0] * w0 + Dl[2, 1] * w1 + Dl[2, 2] * w2
    if cor:
        a0 = M[0, 0] * v0 + M[0, 1] * v1 + M[0, 2] * v2
        a1 = M[1, 0] * v0 + M[1, 1] * v1 + M[1, 2] * v2
        o0 += -a1 * w2
        o1 += a0 * w2
        o2 += a1 * w0 - a0 * w1
    return o0, o1, o2


@njit(cache=True)
def _xdot(x: Any, t0: float, t1: float, t2: float, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool) -> Any:
    """``f(x)`` (a 6-tuple) for the generalized force ``tau = (t0, t1, t2)`` (``B u + d``); ``x`` indexable."""
    c, s = math.cos(x[2]), math.sin(x[2])
    u, v, r = x[3], x[4], x[5]
    f0, f1, f2 = _cd(u, v, r, u, v, r, M, Dl, Dq, cor)
    d0, d1, d2 = t0 - f0, t1 - f1, t2 - f2
    return (
        c * u - s * v,
        s * u + c * v,
        r,
        0.0 + Minv[0, 0] * d0 + Minv[0, 1] * d1 + Minv[0, 2] * d2,
        0.0 + Minv[1, 0] * d0 + Minv[1, 1] * d1 + Minv[1, 2] * d2,
        0.0 + Minv[2, 0] * d0 + Minv[2, 1] * d1 + Minv[2, 2] * d2,
    )


@njit(cache=True)
def _jac(x: Any, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, J: Any, dF: Any) -> None:
    """``J = df/dx`` (6 x 6), as :meth:`VehicleModel.jacobian_state` (``dF``: 3 x 3 scratch)."""
    J[:, :] = 0.0
    psi, su, sv, r = x[2], x[3], x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    J[0, 2] = -s * su - c * sv
    J[1, 2] = c * su - s * sv
    J[0, 3], J[0, 4] = c, -s
    J[1, 3], J[1, 4] = s, c
    J[2, 5] = 1.0
    for i in range(3):
        for j in range(3):
            dF[i, j] = Dl[i, j]
        dF[i, i] += 2.0 * Dq[i] * abs(x[3 + i])
    if cor:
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


@njit(cache=True)
def _tau(B: Any, u: Any) -> Any:
    """``B u``, the generalized force of the thrusts ``u`` (a 3-tuple)."""
    t0 = t1 = t2 = 0.0
    for j in range(B.shape[1]):
        t0 += B[0, j] * u[j]
        t1 += B[1, j] * u[j]
        t2 += B[2, j] * u[j]
    return t0, t1, t2


@njit(cache=True)
def step(x: Any, u: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any) -> Any:
    """One Euler or RK4 step of the general model with the thrust ``u`` held (no disturbance).

    Parameters
    ----------
    x : ndarray, shape (6,)
        The state.
    u : ndarray, shape (n,)
        The thrust [N].
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    M, Minv, Dl, Dq, cor, B : arrays and bool
        The model's numbers (:func:`vehicle_arrays`).

    Returns
    -------
    ndarray, shape (6,)
        The next state.
    """
    out = np.empty(6)
    step_into(x, u, dt, rk4, M, Minv, Dl, Dq, cor, B, out)
    return out


@njit(cache=True)
def step_into(
    x: Any, u: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any, out: Any
) -> None:
    """:func:`step` written into ``out`` (shape (6,); it may be ``x``)."""
    t0, t1, t2 = _tau(B, u)
    _integrate(x, t0, t1, t2, dt, rk4, M, Minv, Dl, Dq, cor, out)


@njit(cache=True)
def _integrate(
    x: Any,
    t0: float,
    t1: float,
    t2: float,
    dt: float,
    rk4: bool,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    out: Any,
) -> None:
    """One Euler or RK4 step with the generalized force ``(t0, t1, t2)`` held, into ``out`` (it may be ``x``)."""
    k1 = _xdot(x, t0, t1, t2, M, Minv, Dl, Dq, cor)
    if not rk4:
        for i in range(6):
            out[i] = x[i] + dt * k1[i]
        return
    h = 0.5 * dt
    k2 = _xdot(_ahead(x, h, k1), t0, t1, t2, M, Minv, Dl, Dq, cor)
    k3 = _xdot(_ahead(x, h, k2), t0, t1, t2, M, Minv, Dl, Dq, cor)
    k4 = _xdot(_ahead(x, dt, k3), t0, t1, t2, M, Minv, Dl, Dq, cor)
    c = dt / 6.0
    for i in range(6):
        out[i] = x[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _ahead(x: Any, h: float, k: Any) -> Any:
    """``x + h k`` (a 6-tuple)."""
    return (x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3], x[4] + h * k[4], x[5] + h * k[5])


@njit(cache=True)
def step_disturbed(
    x: Any, u: Any, d: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any
) -> Any:
    """One Euler or RK4 step with the thrust ``u`` and the disturbance ``d`` held (the plant of ``simulate``).

    Parameters
    ----------
    x : ndarray, shape (6,)
        The state.
    u : ndarray, shape (n,)
        The thrust [N].
    d : ndarray, shape (3,)
        The body-frame generalized disturbance force [N, N, N m].
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    M, Minv, Dl, Dq, cor, B : arrays and bool
        The model's numbers (:func:`vehicle_arrays`).

    Returns
    -------
    ndarray, shape (6,)
        The next state.
    """
    t0, t1, t2 = _tau(B, u)
    out = np.empty(6)
    _integrate(x, t0 + d[0], t1 + d[1], t2 + d[2], dt, rk4, M, Minv, Dl, Dq, cor, out)
    return out


@njit(cache=True)
def law(
    x: Any, eta: Any, eta1: Any, eta2: Any, Kp: Any, Kd: Any, M: Any, Dl: Any, Dq: Any, cor: bool, B: Any, Bp: Any
) -> Any:
    """``(h(x), g(x))`` of the general law (23) at one state, as :meth:`Backstepping.auxiliary`.

    Parameters
    ----------
    x : ndarray, shape (6,)
        The state.
    eta, eta1, eta2 : ndarray, shape (3,)
        ``eta_d`` and its first two derivatives at the state's time.
    Kp, Kd : ndarray, shape (3, 3)
        The gains.
    M, Dl, Dq, cor, B, Bp : arrays and bool
        The model's numbers (:func:`vehicle_arrays`).

    Returns
    -------
    h : ndarray, shape (n,)
        ``B^+ tau(x)`` [N].
    g : ndarray, shape (n,)
        ``s^T R(psi) B``, the row of (12e).
    """
    n = B.shape[1]
    h, g = np.empty(n), np.empty(n)
    law_into(x, eta, eta1, eta2, Kp, Kd, M, Dl, Dq, cor, B, Bp, h, g)
    return h, g


@njit(cache=True)
def law_into(
    x: Any,
    eta: Any,
    eta1: Any,
    eta2: Any,
    Kp: Any,
    Kd: Any,
    M: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    Bp: Any,
    h: Any,
    g: Any,
) -> None:
    """:func:`law` written into ``h`` and ``g`` (shape (n,)); its 3-vectors are kept as scalars."""
    psi, r = x[2], x[5]
    c, s_ = math.cos(psi), math.sin(psi)
    # the errors eta - eta_d, eta' - eta_d' and s = eta~' + eta~
    e0, e1, e2 = x[0] - eta[0], x[1] - eta[1], _wrap(x[2] - eta[2])
    ed0 = c * x[3] - s_ * x[4] - eta1[0]
    ed1 = s_ * x[3] + c * x[4] - eta1[1]
    ed2 = x[5] - eta1[2]
    s0, s1, s2 = ed0 + e0, ed1 + e1, ed2 + e2
    # eta_r' = eta_d' - eta~ and eta_r'' = eta_d'' - eta~'
    q0, q1, q2 = eta1[0] - e0, eta1[1] - e1, eta1[2] - e2
    p0, p1, p2 = eta2[0] - ed0, eta2[1] - ed1, eta2[2] - ed2
    # nu_r = R^T eta_r', nu_r' = R^T eta_r'' - r Omega eta_r'
    n0, n1, n2 = c * q0 + s_ * q1, -s_ * q0 + c * q1, q2
    m0 = c * p0 + s_ * p1 - r * (s_ * q0 - c * q1)
    m1 = -s_ * p0 + c * p1 - r * (c * q0 + s_ * q1)
    m2 = p2
    # the feedback Kp eta~ + Kd s (in the earth frame)
    fb0 = 0.0 + (Kp[0, 0] * e0 + Kd[0, 0] * s0) + (Kp[0, 1] * e1 + Kd[0, 1] * s1) + (Kp[0, 2] * e2 + Kd[0, 2] * s2)
    fb1 = 0.0 + (Kp[1, 0] * e0 + Kd[1, 0] * s0) + (Kp[1, 1] * e1 + Kd[1, 1] * s1) + (Kp[1, 2] * e2 + Kd[1, 2] * s2)
    fb2 = 0.0 + (Kp[2, 0] * e0 + Kd[2, 0] * s0) + (Kp[2, 1] * e1 + Kd[2, 1] * s1) + (Kp[2, 2] * e2 + Kd[2, 2] * s2)
    # tau = M nu_r' + C(nu) nu_r + D(nu) nu_r - R^T (Kp eta~ + Kd s)
    cd0, cd1, cd2 = _cd(x[3], x[4], x[5], n0, n1, n2, M, Dl, Dq, cor)
    t0 = (0.0 + M[0, 0] * m0 + M[0, 1] * m1 + M[0, 2] * m2 + cd0) - (c * fb0 + s_ * fb1)
    t1 = (0.0 + M[1, 0] * m0 + M[1, 1] * m1 + M[1, 2] * m2 + cd1) - (-s_ * fb0 + c * fb1)
    t2 = (0.0 + M[2, 0] * m0 + M[2, 1] * m1 + M[2, 2] * m2 + cd2) - fb2
    sb0, sb1, sb2 = c * s0 + s_ * s1, -s_ * s0 + c * s1, s2
    for i in range(B.shape[1]):
        h[i] = Bp[i, 0] * t0 + Bp[i, 1] * t1 + Bp[i, 2] * t2
        g[i] = sb0 * B[0, i] + sb1 * B[1, i] + sb2 * B[2, i]


@njit(cache=True)
def rollout(
    x0: Any,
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
    first: Any,
) -> Any:
    """The warm start of :func:`lmpc_cvx.formulation.rollout` for a general vehicle.

    Parameters
    ----------
    x0 : ndarray, shape (6,)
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
        The model's numbers (:func:`vehicle_arrays`).
    lower, upper : ndarray, shape (n,)
        The thrust box.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out (clipped); empty: under ``h_sat``.
    first : ndarray, shape (n,) or (0,)
        ``h_sat(x0)`` when known (used as ``u_0`` under the law); empty otherwise.

    Returns
    -------
    xs : ndarray, shape (N + 1, 6)
        The states.
    us : ndarray, shape (N, n)
        The thrusts.
    """
    N = eta.shape[0] - 1
    xs = np.empty((N + 1, 6))
    us = np.empty((N, B.shape[1]))
    rollout_into(x0, eta, eta1, eta2, dt, rk4, Kp, Kd, M, Minv, Dl, Dq, cor, B, Bp, lower, upper, plan, first, xs, us)
    return xs, us


@njit(cache=True)
def rollout_into(
    x0: Any,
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
    first: Any,
    xs: Any,
    us: Any,
) -> float:
    """:func:`rollout` written into ``xs`` ``(N + 1, 6)`` and ``us`` ``(N, n)`` (``N = us.shape[0]``).

    Parameters
    ----------
    x0, eta, eta1, eta2, dt, rk4, Kp, Kd, M, Minv, Dl, Dq, cor, B, Bp, lower, upper, plan, first
        As :func:`rollout`.
    xs : ndarray, shape (N + 1, 6)
        Out: the states.
    us : ndarray, shape (N, n)
        Out: the thrusts.

    Returns
    -------
    float
        The largest speed ``|nu|`` along the rollout, ``x0`` included (NaN if it is not finite).
    """
    N, n = us.shape
    xs[0] = x0
    work = np.empty(3 * n)
    u, h, g = work[:n], work[n : 2 * n], work[2 * n :]
    fastest = 0.0
    for i in range(3, 6):
        a = abs(x0[i])
        if not a <= fastest:  # NaN propagates
            fastest = a
    for j in range(N):
        x = xs[j]
        if plan.shape[0] > 0:
            for i in range(n):
                u[i] = min(max(plan[j, i], lower[i]), upper[i])
        elif j == 0 and first.shape[0] > 0:
            u[:] = first  # h_sat(x0) as given
        else:
            law_into(x, eta[j], eta1[j], eta2[j], Kp, Kd, M, Dl, Dq, cor, B, Bp, h, g)
            for i in range(n):
                u[i] = min(max(h[i], lower[i]), upper[i])
        step_into(x, u, dt, rk4, M, Minv, Dl, Dq, cor, B, xs[j + 1])
        us[j] = u
        for i in range(3, 6):
            a = abs(xs[j + 1, i])
            if not a <= fastest:
                fastest = a
    return fastest


@njit(cache=True)
def jacobians(xs: Any, us: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any) -> Any:
    """``(A_k, B_k)`` of the discrete step along ``(xs, us)``, as :func:`lmpc_cvx.model.integrate_with_jacobians`.

    Parameters
    ----------
    xs : ndarray, shape (N, 6)
        States ``x_0 .. x_{N-1}``.
    us : ndarray, shape (N, n)
        Thrusts.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    M, Minv, Dl, Dq, cor, B : arrays and bool
        The model's numbers (:func:`vehicle_arrays`).

    Returns
    -------
    A : ndarray, shape (N, 6, 6)
        ``dx+/dx``.
    Bd : ndarray, shape (N, 6, n)
        ``dx+/du``.
    """
    N, n = xs.shape[0], us.shape[1]
    A = np.empty((N, 6, 6))
    Bd = np.empty((N, 6, n))
    jacobians_into(xs, us, dt, rk4, M, Minv, Dl, Dq, cor, B, A, Bd)
    return A, Bd


@njit(cache=True)
def jacobians_into(
    xs: Any, us: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any, A: Any, Bd: Any
) -> None:
    """:func:`jacobians` written into ``A`` ``(N, 6, 6)`` and ``Bd`` ``(N, 6, n)``.

    Parameters
    ----------
    xs : ndarray, shape (N, 6)
        States ``x_0 .. x_{N-1}`` (the first ``N`` rows are used).
    us : ndarray, shape (N, n)
        Thrusts.
    dt : float
        The step [s].
    rk4 : bool
        RK4 (else explicit Euler).
    M, Minv, Dl, Dq, cor, B : arrays and bool
        The model's numbers (:func:`vehicle_arrays`).
    A : ndarray, shape (N, 6, 6)
        Out: ``dx+/dx``.
    Bd : ndarray, shape (N, 6, n)
        Out: ``dx+/du``.
    """
    N, n = us.shape[0], us.shape[1]
    Fu = np.zeros((6, n))
    MB = Minv @ B
    Fu[3:, :] = MB
    J = np.empty((6, 6))
    dF = np.empty((3, 3))
    if not rk4:
        for k in range(N):
            _jac(xs[k], M, Minv, Dl, Dq, cor, J, dF)
            for a in range(6):
                for b in range(6):
                    A[k, a, b] = dt * J[a, b]
                A[k, a, a] += 1.0
                for i in range(n):
                    Bd[k, a, i] = dt * Fu[a, i]
        return
    # RK4: the stages' sensitivities k_i x = J_i (I + c_i k_(i-1) x), k_i u = J_i (c_i k_(i-1) u) + Fu,
    # in buffers made once per call (the products summed in the order of their index)
    h = 0.5 * dt
    K, T, S = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    Ku, Tu, Su = np.empty((6, n)), np.empty((6, n)), np.empty((6, n))
    y = np.empty(6)
    for k in range(N):
        x = xs[k]
        t0, t1, t2 = _tau(B, us[k])
        kv = _xdot(x, t0, t1, t2, M, Minv, Dl, Dq, cor)
        _jac(x, M, Minv, Dl, Dq, cor, K, dF)  # k1x = J1, k1u = Fu
        S[:, :] = K
        Su[:, :] = Fu
        Ku[:, :] = Fu
        for stage in range(3):  # k2, k3, k4: the state c k ahead (c = dt/2, dt/2, dt)
            c = dt if stage == 2 else h
            for i in range(6):
                y[i] = x[i] + c * kv[i]
            if stage < 2:
                kv = _xdot(y, t0, t1, t2, M, Minv, Dl, Dq, cor)
            _jac(y, M, Minv, Dl, Dq, cor, J, dF)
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
            w = 1.0 if stage == 2 else 2.0  # k1 + 2 k2 + 2 k3 + k4, in that order
            for a in range(6):
                for b in range(6):
                    S[a, b] += w * K[a, b]
                for i in range(n):
                    Su[a, i] += w * Ku[a, i]
        c6 = dt / 6.0
        for a in range(6):
            for b in range(6):
                A[k, a, b] = (1.0 if a == b else 0.0) + c6 * S[a, b]
            for i in range(n):
                Bd[k, a, i] = c6 * Su[a, i]


def vehicle_arrays(model: Any, coriolis: bool | None = None) -> tuple[Any, ...]:
    """The numbers of a :class:`~lmpc_cvx.VehicleModel` (or a :class:`~lmpc_cvx.FalconModel`) as the kernels take them.

    Parameters
    ----------
    model : VehicleModel or FalconModel
        The vehicle: its ``M``, ``M_inv``, ``D_linear``, ``D_quadratic``, ``B`` and ``B_pinv``.
    coriolis : bool, optional
        Whether the model has the Coriolis terms; ``None`` reads ``model.params.coriolis``.

    Returns
    -------
    tuple
        ``(M, Minv, D_linear, D_quadratic, coriolis, B, B_pinv)``: contiguous float arrays and a bool.
    """

    def arr(a: Any) -> Any:
        return np.ascontiguousarray(a, dtype=float)

    return (
        arr(model.M),
        arr(model.M_inv),
        arr(model.D_linear),
        arr(model.D_quadratic),
        bool(model.params.coriolis if coriolis is None else coriolis),
        arr(model.B),
        arr(model.B_pinv),
    )


# --- the built-in trajectories' derivatives (the per-step reference) ----------------------------
@njit(cache=True)
def sine_derivatives(t: Any, params: Any, D: Any) -> None:
    """``p_d`` and its first three derivatives of :meth:`~lmpc_cvx.Trajectory.sine` at the times ``t``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Times [s].
    params : ndarray, shape (3,)
        ``(amplitude, omega, speed)``.
    D : ndarray, shape (4, K, 2)
        Out: the derivatives, as the trajectory's ``derivatives``.
    """
    a, w, c = params[0], params[1], params[2]
    for k in range(t.shape[0]):
        sn, cs = a * math.sin(w * t[k]), a * math.cos(w * t[k])
        D[0, k, 0], D[1, k, 0], D[2, k, 0], D[3, k, 0] = c * t[k], c, 0.0, 0.0
        D[0, k, 1], D[1, k, 1], D[2, k, 1], D[3, k, 1] = sn, w * cs, -(w**2) * sn, -(w**3) * cs


@njit(cache=True)
def figure_eight_derivatives(t: Any, params: Any, D: Any) -> None:
    """``p_d`` and its first three derivatives of :meth:`~lmpc_cvx.Trajectory.figure_eight` at the times ``t``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Times [s].
    params : ndarray, shape (2,)
        ``(amplitude, omega)``.
    D : ndarray, shape (4, K, 2)
        Out: the derivatives, as the trajectory's ``derivatives``.
    """
    a, w = params[0], params[1]
    h = 0.5 * w
    for k in range(t.shape[0]):
        s1, c1 = math.sin(w * t[k]), math.cos(w * t[k])
        s2, c2 = math.sin(h * t[k]), math.cos(h * t[k])
        D[0, k, 0], D[1, k, 0], D[2, k, 0], D[3, k, 0] = -a * s1, -a * w * c1, a * w**2 * s1, a * w**3 * c1
        D[0, k, 1], D[1, k, 1], D[2, k, 1], D[3, k, 1] = a * s2, a * h * c2, -a * h**2 * s2, -a * h**3 * c2
