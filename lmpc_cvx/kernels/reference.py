"""The augmented reference (7)-(10) on the horizon and the built-in trajectories' derivatives.

The readable NumPy reference is :func:`lmpc_cvx.reference.augmented_reference` and the
trajectories of :class:`lmpc_cvx.Trajectory`.
"""

from __future__ import annotations

import math
from typing import Any

from . import KERNEL, STAGE, njit
from .records import Reference


@njit(**STAGE)
def augment(ref: Reference) -> float:
    """Eq. (7)-(10) from ``ref.D`` into ``ref.eta``, ``ref.eta_dot``, ``ref.eta_ddot`` and ``ref.state``.

    Parameters
    ----------
    ref : Reference
        ``D`` holds the position ``p_d`` and its first three derivatives at ``t_0 .. t_N``; the
        other arrays are written.

    Returns
    -------
    float
        The smallest squared speed ``||p_d'||^2`` over the horizon.
    """
    D, eta, eta1, eta2, state = ref
    slowest = math.inf
    for k in range(D.shape[1]):
        dx, dy = D[1, k, 0], D[1, k, 1]
        ddx, ddy = D[2, k, 0], D[2, k, 1]
        speed2 = dx * dx + dy * dy
        slowest = min(slowest, speed2)
        inv2 = 1.0 / speed2
        cross = dx * ddy - dy * ddx
        dot = dx * ddx + dy * ddy
        r_d = cross * inv2
        eta[k, 0], eta[k, 1], eta[k, 2] = D[0, k, 0], D[0, k, 1], math.atan2(dy, dx)
        eta1[k, 0], eta1[k, 1], eta1[k, 2] = dx, dy, r_d
        eta2[k, 0], eta2[k, 1] = ddx, ddy
        eta2[k, 2] = (dx * D[3, k, 1] - dy * D[3, k, 0]) * inv2 - 2.0 * dot * cross * inv2 * inv2
        state[k, 0], state[k, 1], state[k, 2] = eta[k, 0], eta[k, 1], eta[k, 2]
        state[k, 3], state[k, 4], state[k, 5] = math.sqrt(speed2), 0.0, r_d
    return slowest


@njit(**KERNEL)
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


@njit(**KERNEL)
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


#: The built-in trajectories whose derivatives a step computes in compiled code, by kind.
SINE, FIGURE_EIGHT = 1, 2
