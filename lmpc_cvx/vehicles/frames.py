"""The two frames of the planar state: the inertial pose ``eta`` and the body velocities ``nu``.

The state is ``x = [eta, nu] = [x, y, psi, surge, sway, r]`` (paper eq. 1): position and
heading in the inertial frame, velocities in the body frame, related by the rotation
``eta_dot = R(psi) nu`` of eq. (2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_array

NX = 6  #: state dimension: ``eta`` (3) and ``nu`` (3)


def rotation(psi: ArrayLike) -> FloatArray:
    """The rotation matrix ``R(psi)`` of eq. (2).

    Parameters
    ----------
    psi : ArrayLike
        A heading [rad] or an array of them.

    Returns
    -------
    numpy.ndarray
        Shape ``shape(psi) + (3, 3)``.
    """
    psi = as_array("psi", psi)
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros(psi.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap an angle (or array of angles) to ``(-pi, pi]``, accurately at any size (:func:`reduce_angle`).

    Parameters
    ----------
    angle : ArrayLike
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        The wrapped angles, shaped like ``angle``.
    """
    a = reduce_angle(as_array("angle", angle))
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return w


def reduce_angle(angle: ArrayLike) -> FloatArray:
    """An angle (or array of angles) as is where ``|angle| <= pi``, else the same angle in ``[-pi, pi]``.

    ``arctan2(sin a, cos a)``: the argument of ``sin`` and ``cos`` is reduced exactly, where
    ``a - 2 pi k`` in floats is off by ``k`` times the rounding of ``2 pi`` (4e-8 rad at
    ``|a| = 1e9``), so the result is accurate at any size. The kernels' twin is
    :func:`lmpc_cvx.kernels.dynamics.reduce_angle`.

    Parameters
    ----------
    angle : ArrayLike
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        The angles, shaped like ``angle``.
    """
    a = as_array("angle", angle)
    return np.where(np.abs(a) <= np.pi, a, np.arctan2(np.sin(a), np.cos(a)))
