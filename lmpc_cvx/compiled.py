"""Compiled kernels of the per-step path for any vehicle (Numba), checked against the NumPy model.

The warm start of every LMPC and NMPC step rolls the nominal model out ``N`` times under the
auxiliary law ``h_sat``, and the linearization evaluates the Jacobians of ``N`` steps: small
3- and 6-vectors, where NumPy's per-call overhead dominates. These kernels compute the same
formulas as :class:`~lmpc_cvx.VehicleModel` (eq. (1)-(6) in Fossen's general form) and the
general law (23) of :class:`~lmpc_cvx.Backstepping`, in loops that Numba compiles
(``@njit(cache=True)``: a process compiles once per machine, later processes load the cache).
The NumPy implementation stays the readable reference; the tests compare the two to 1e-12.

The Falcon keeps its own scalar kernels (:mod:`lmpc_cvx._kernels`), so that the paper's
numbers do not change; any other vehicle takes these. Without Numba installed, everything runs
on the NumPy model (:data:`AVAILABLE` is False).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

try:
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover - numba is a dependency; this keeps the library usable without it
    AVAILABLE = False

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        """Without Numba: the plain Python function."""
        if args and callable(args[0]):
            return args[0]
        return lambda fn: fn


_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _wrap(a: float) -> float:
    return _PI - (_PI - a) % _TWO_PI


@njit(cache=True)
def _cd_force(nu: Any, w: Any, M: Any, Dl: Any, Dq: Any, cor: bool, out: Any) -> None:
    """``out = C(nu) w + D(nu) w`` with ``C`` the planar skew form of ``a = M nu``."""
    for i in range(3):
        acc = Dq[i] * abs(nu[i]) * w[i]
        for j in range(3):
            acc += Dl[i, j] * w[j]
        out[i] = acc
    if cor:
        a0 = M[0, 0] * nu[0] + M[0, 1] * nu[1] + M[0, 2] * nu[2]
        a1 = M[1, 0] * nu[0] + M[1, 1] * nu[1] + M[1, 2] * nu[2]
        out[0] += -a1 * w[2]
        out[1] += a0 * w[2]
        out[2] += a1 * w[0] - a0 * w[1]


@njit(cache=True)
def _xdot(x: Any, tau: Any, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, out: Any) -> None:
    """``out = f(x)`` for the generalized force ``tau`` (``B u + d``); ``out`` is not ``x``."""
    psi = x[2]
    c, s = math.cos(psi), math.sin(psi)
    out[0] = c * x[3] - s * x[4]
    out[1] = s * x[3] + c * x[4]
    out[2] = x[5]
    nu = x[3:6]
    f = out[3:6]  # C(nu) nu + D(nu) nu, then M^-1 (tau - it) in its place
    _cd_force(nu, nu, M, Dl, Dq, cor, f)
    f0, f1, f2 = f[0], f[1], f[2]
    for i in range(3):
        acc = 0.0
        acc += Minv[i, 0] * (tau[0] - f0)
        acc += Minv[i, 1] * (tau[1] - f1)
        acc += Minv[i, 2] * (tau[2] - f2)
        out[3 + i] = acc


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
def _tau_of(B: Any, u: Any, out: Any) -> None:
    for i in range(3):
        acc = 0.0
        for j in range(B.shape[1]):
            acc += B[i, j] * u[j]
        out[i] = acc


#: The scratch that :func:`step_into` needs (``tau``, the stages of RK4 and a stage's state).
STEP_WORK = 33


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
    step_into(x, u, dt, rk4, M, Minv, Dl, Dq, cor, B, out, np.empty(STEP_WORK))
    return out


@njit(cache=True)
def step_into(
    x: Any, u: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, B: Any, out: Any, work: Any
) -> None:
    """:func:`step` written into ``out`` (shape (6,), not ``x``), with ``work`` (``STEP_WORK``) as scratch."""
    tau = work[30:33]
    _tau_of(B, u, tau)
    _integrate(x, tau, dt, rk4, M, Minv, Dl, Dq, cor, out, work)


@njit(cache=True)
def _integrate(
    x: Any, tau: Any, dt: float, rk4: bool, M: Any, Minv: Any, Dl: Any, Dq: Any, cor: bool, out: Any, work: Any
) -> None:
    """One Euler or RK4 step with the generalized force ``tau`` held, into ``out`` (``work``: 30 scratch)."""
    k1 = work[0:6]
    _xdot(x, tau, M, Minv, Dl, Dq, cor, k1)
    if not rk4:
        for i in range(6):
            out[i] = x[i] + dt * k1[i]
        return
    k2, k3, k4, y = work[6:12], work[12:18], work[18:24], work[24:30]
    h = 0.5 * dt
    for i in range(6):
        y[i] = x[i] + h * k1[i]
    _xdot(y, tau, M, Minv, Dl, Dq, cor, k2)
    for i in range(6):
        y[i] = x[i] + h * k2[i]
    _xdot(y, tau, M, Minv, Dl, Dq, cor, k3)
    for i in range(6):
        y[i] = x[i] + dt * k3[i]
    _xdot(y, tau, M, Minv, Dl, Dq, cor, k4)
    c = dt / 6.0
    for i in range(6):
        out[i] = x[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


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
    work = np.empty(STEP_WORK)
    tau = work[30:33]
    _tau_of(B, u, tau)
    for i in range(3):
        tau[i] += d[i]
    out = np.empty(6)
    _integrate(x, tau, dt, rk4, M, Minv, Dl, Dq, cor, out, work)
    return out


#: The scratch that :func:`law_into` needs (ten 3-vectors).
LAW_WORK = 30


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
    law_into(x, eta, eta1, eta2, Kp, Kd, M, Dl, Dq, cor, B, Bp, h, g, np.empty(LAW_WORK))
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
    work: Any,
) -> None:
    """:func:`law` written into ``h`` and ``g`` (shape (n,)), with ``work`` (``LAW_WORK``) as scratch."""
    psi, r = x[2], x[5]
    c, s_ = math.cos(psi), math.sin(psi)
    et, etd, s = work[0:3], work[3:6], work[6:9]
    er1, er2, nu_r, nu_r_dot = work[9:12], work[12:15], work[15:18], work[18:21]
    fb, cd, tau = work[21:24], work[24:27], work[27:30]
    et[0], et[1], et[2] = x[0] - eta[0], x[1] - eta[1], _wrap(x[2] - eta[2])
    etd[0] = c * x[3] - s_ * x[4] - eta1[0]
    etd[1] = s_ * x[3] + c * x[4] - eta1[1]
    etd[2] = x[5] - eta1[2]
    for i in range(3):
        s[i] = etd[i] + et[i]
        er1[i] = eta1[i] - et[i]
        er2[i] = eta2[i] - etd[i]
    # nu_r = R^T eta_r', nu_r' = R^T eta_r'' - r Omega eta_r'
    nu_r[0] = c * er1[0] + s_ * er1[1]
    nu_r[1] = -s_ * er1[0] + c * er1[1]
    nu_r[2] = er1[2]
    nu_r_dot[0] = c * er2[0] + s_ * er2[1] - r * (s_ * er1[0] - c * er1[1])
    nu_r_dot[1] = -s_ * er2[0] + c * er2[1] - r * (c * er1[0] + s_ * er1[1])
    nu_r_dot[2] = er2[2]
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += Kp[i, j] * et[j] + Kd[i, j] * s[j]
        fb[i] = acc
    _cd_force(x[3:6], nu_r, M, Dl, Dq, cor, cd)
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += M[i, j] * nu_r_dot[j]
        tau[i] = acc + cd[i]
    tau[0] -= c * fb[0] + s_ * fb[1]
    tau[1] -= -s_ * fb[0] + c * fb[1]
    tau[2] -= fb[2]
    sb0, sb1, sb2 = c * s[0] + s_ * s[1], -s_ * s[0] + c * s[1], s[2]
    for i in range(B.shape[1]):
        h[i] = Bp[i, 0] * tau[0] + Bp[i, 1] * tau[1] + Bp[i, 2] * tau[2]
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
    work = np.empty(3 * n + max(LAW_WORK, STEP_WORK))  # the law's and the step's scratch in turn
    u, h, g, scratch = work[:n], work[n : 2 * n], work[2 * n : 3 * n], work[3 * n :]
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
            law_into(x, eta[j], eta1[j], eta2[j], Kp, Kd, M, Dl, Dq, cor, B, Bp, h, g, scratch)
            for i in range(n):
                u[i] = min(max(h[i], lower[i]), upper[i])
        step_into(x, u, dt, rk4, M, Minv, Dl, Dq, cor, B, xs[j + 1], scratch)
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
    eye = np.eye(6)
    for k in range(N):
        x = xs[k]
        h = 0.5 * dt
        tau = np.empty(3)
        _tau_of(B, us[k], tau)
        k1, k2, k3 = np.empty(6), np.empty(6), np.empty(6)
        J1, J2, J3, J4 = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
        _xdot(x, tau, M, Minv, Dl, Dq, cor, k1)
        _jac(x, M, Minv, Dl, Dq, cor, J1, dF)
        x2 = x + h * k1
        _xdot(x2, tau, M, Minv, Dl, Dq, cor, k2)
        _jac(x2, M, Minv, Dl, Dq, cor, J2, dF)
        x3 = x + h * k2
        _xdot(x3, tau, M, Minv, Dl, Dq, cor, k3)
        _jac(x3, M, Minv, Dl, Dq, cor, J3, dF)
        x4 = x + dt * k3
        _jac(x4, M, Minv, Dl, Dq, cor, J4, dF)
        k1x, k1u = J1, Fu
        k2x, k2u = J2 @ (eye + h * k1x), J2 @ (h * k1u) + Fu
        k3x, k3u = J3 @ (eye + h * k2x), J3 @ (h * k2u) + Fu
        k4x, k4u = J4 @ (eye + dt * k3x), J4 @ (dt * k3u) + Fu
        A[k] = eye + (dt / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        Bd[k] = (dt / 6.0) * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)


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
