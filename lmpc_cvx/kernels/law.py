"""The backstepping law (23) and the row ``g`` of the contraction constraint (12e), at one state.

``tau = M nu_r' + C(nu) nu_r + D(nu) nu_r - R^T (K_p eta~ + K_d s)`` with ``eta~ = eta - eta_d``,
``s = eta~' + eta~``, ``eta_r' = eta_d' - eta~``, ``nu_r = R^T eta_r'``; ``h = B^+ tau`` and
``g = s^T R(psi) B``. The readable NumPy reference is :class:`lmpc_cvx.Backstepping`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import HELPER, KERNEL, STAGE, njit
from .dynamics import coriolis_damping, reduce_angle, wrap
from .records import Gains, Vehicle


@njit(**STAGE)
def _feedback(K: Gains, e: Any, s: Any) -> Any:
    """``K_p eta~ + K_d s`` in the earth frame (a 3-tuple), each row summed in the order of its column."""
    Kp, Kd = K.Kp, K.Kd
    e0, e1, e2 = e
    s0, s1, s2 = s
    fb0 = 0.0 + (Kp[0, 0] * e0 + Kd[0, 0] * s0) + (Kp[0, 1] * e1 + Kd[0, 1] * s1) + (Kp[0, 2] * e2 + Kd[0, 2] * s2)
    fb1 = 0.0 + (Kp[1, 0] * e0 + Kd[1, 0] * s0) + (Kp[1, 1] * e1 + Kd[1, 1] * s1) + (Kp[1, 2] * e2 + Kd[1, 2] * s2)
    fb2 = 0.0 + (Kp[2, 0] * e0 + Kd[2, 0] * s0) + (Kp[2, 1] * e1 + Kd[2, 1] * s1) + (Kp[2, 2] * e2 + Kd[2, 2] * s2)
    return fb0, fb1, fb2


@njit(**HELPER)
def law_into(v: Vehicle, K: Gains, x: Any, eta: Any, eta_dot: Any, eta_ddot: Any, h: Any, g: Any) -> None:
    """``h(x)`` of (23) and ``g(x)`` of (12e) into ``h`` and ``g`` (shape (n,)).

    Parameters
    ----------
    v : Vehicle
        The vehicle.
    K : Gains
        The gains.
    x : ndarray, shape (6,)
        The state.
    eta, eta_dot, eta_ddot : ndarray, shape (3,)
        ``eta_d`` and its first two derivatives at the state's time.
    h : ndarray, shape (n,)
        Out: ``B^+ tau(x)`` [N].
    g : ndarray, shape (n,)
        Out: ``s^T R(psi) B``.
    """
    psi, r = x[2], x[5]
    c, s_ = math.cos(psi), math.sin(psi)
    # the errors eta - eta_d, eta' - eta_d' and s = eta~' + eta~; the headings reduced to
    # [-pi, pi] before their difference, so that the law is 2 pi-periodic at any heading
    e0, e1, e2 = x[0] - eta[0], x[1] - eta[1], wrap(reduce_angle(x[2]) - reduce_angle(eta[2]))
    ed0 = c * x[3] - s_ * x[4] - eta_dot[0]
    ed1 = s_ * x[3] + c * x[4] - eta_dot[1]
    ed2 = x[5] - eta_dot[2]
    s0, s1, s2 = ed0 + e0, ed1 + e1, ed2 + e2
    # eta_r' = eta_d' - eta~ and eta_r'' = eta_d'' - eta~'
    q0, q1, q2 = eta_dot[0] - e0, eta_dot[1] - e1, eta_dot[2] - e2
    p0, p1, p2 = eta_ddot[0] - ed0, eta_ddot[1] - ed1, eta_ddot[2] - ed2
    # nu_r = R^T eta_r', nu_r' = R^T eta_r'' - r Omega eta_r'
    n0, n1, n2 = c * q0 + s_ * q1, -s_ * q0 + c * q1, q2
    m0 = c * p0 + s_ * p1 - r * (s_ * q0 - c * q1)
    m1 = -s_ * p0 + c * p1 - r * (c * q0 + s_ * q1)
    m2 = p2
    fb0, fb1, fb2 = _feedback(K, (e0, e1, e2), (s0, s1, s2))
    # tau = M nu_r' + C(nu) nu_r + D(nu) nu_r - R^T (Kp eta~ + Kd s)
    cd0, cd1, cd2 = coriolis_damping(v, (x[3], x[4], x[5]), (n0, n1, n2))
    M, B, Bp = v.M, v.B, v.Bp
    t0 = (0.0 + M[0, 0] * m0 + M[0, 1] * m1 + M[0, 2] * m2 + cd0) - (c * fb0 + s_ * fb1)
    t1 = (0.0 + M[1, 0] * m0 + M[1, 1] * m1 + M[1, 2] * m2 + cd1) - (-s_ * fb0 + c * fb1)
    t2 = (0.0 + M[2, 0] * m0 + M[2, 1] * m1 + M[2, 2] * m2 + cd2) - fb2
    sb0, sb1, sb2 = c * s0 + s_ * s1, -s_ * s0 + c * s1, s2
    for i in range(B.shape[1]):
        h[i] = Bp[i, 0] * t0 + Bp[i, 1] * t1 + Bp[i, 2] * t2
        g[i] = sb0 * B[0, i] + sb1 * B[1, i] + sb2 * B[2, i]


@njit(**KERNEL)
def law(v: Vehicle, K: Gains, x: Any, eta: Any, eta_dot: Any, eta_ddot: Any) -> Any:
    """:func:`law_into` into new arrays: ``(h, g)``, each of shape (n,)."""
    n = v.B.shape[1]
    h, g = np.empty(n), np.empty(n)
    law_into(v, K, x, eta, eta_dot, eta_ddot, h, g)
    return h, g
