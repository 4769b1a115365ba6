"""The functions of the built-in planar paths, for :class:`~lmpc_cvx.trajectory.Trajectory`.

Each builder returns the position and its first three derivatives as functions of time
(:data:`PathFunction`), the way the constructors of :class:`~lmpc_cvx.trajectory.Trajectory`
take them: Case I's sine (eq. 43) and Case II's figure eight (eq. 44), each with a fused
evaluation of all four and its compiled writer (:mod:`lmpc_cvx.kernels.reference`), a quintic
spline through waypoints, and user callables evaluated point by point where they take a
scalar only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, float_array, show
from .errors import InvalidArgumentError
from .kernels import reference as reference_kernels

PathFunction = Callable[[ArrayLike], ArrayLike]
#: the four functions of a path: the position and its first three derivatives
Functions = tuple[PathFunction, PathFunction, PathFunction, PathFunction]
#: a fused evaluation ``t -> (4,) + shape(t) + (2,)`` and a compiled ``(t, params, out)`` writer with its parameters
Fused = tuple[Callable[[FloatArray], FloatArray], tuple[Callable[..., None], FloatArray]]

#: the names of the four functions, in order
ORDERS = ("p", "dp", "ddp", "dddp")


def _pair(fx: Callable[[FloatArray], FloatArray], fy: Callable[[FloatArray], FloatArray]) -> PathFunction:
    def fn(t: ArrayLike) -> FloatArray:
        t = np.asarray(t, dtype=float)
        return np.stack((fx(t), fy(t)), axis=-1)

    return fn


def sine(speed: float, amplitude: float, omega: float) -> tuple[Functions, Fused]:
    """Case I, eq. (43): ``x_d = speed t``, ``y_d = amplitude sin(omega t)``.

    Parameters
    ----------
    speed : float
        Along-track speed [m/s].
    amplitude : float
        Cross-track amplitude [m].
    omega : float
        Angular frequency [rad/s].

    Returns
    -------
    tuple
        The four functions, and the fused evaluation with its compiled writer.
    """
    a, w, c = amplitude, omega, speed

    def fused(t: FloatArray) -> FloatArray:
        sn, cs = a * np.sin(w * t), a * np.cos(w * t)
        out = np.zeros((4,) + t.shape + (2,))
        out[0, ..., 0] = c * t
        out[1, ..., 0] = c
        out[0, ..., 1] = sn
        out[1, ..., 1] = w * cs
        out[2, ..., 1] = -(w**2) * sn
        out[3, ..., 1] = -(w**3) * cs
        return out

    fns = (
        _pair(lambda t: c * t, lambda t: a * np.sin(w * t)),
        _pair(lambda t: np.full_like(t, c), lambda t: a * w * np.cos(w * t)),
        _pair(np.zeros_like, lambda t: -a * w**2 * np.sin(w * t)),
        _pair(np.zeros_like, lambda t: -a * w**3 * np.cos(w * t)),
    )
    return fns, (fused, (reference_kernels.sine_derivatives, np.array([a, w, c])))


def figure_eight(amplitude: float, omega: float) -> tuple[Functions, Fused]:
    """Case II, eq. (44): ``x_d = -a sin(w t)``, ``y_d = a sin(w t / 2)``.

    Parameters
    ----------
    amplitude : float
        ``a`` [m].
    omega : float
        ``w`` [rad/s].

    Returns
    -------
    tuple
        The four functions, and the fused evaluation with its compiled writer.
    """
    a, w = amplitude, omega
    h = 0.5 * w

    def fn(k: int) -> PathFunction:
        # k-th derivative of sin(w t) is w^k sin(w t + k pi/2)
        def f(t: ArrayLike) -> FloatArray:
            t = np.asarray(t, dtype=float)
            xs = -a * w**k * np.sin(w * t + k * np.pi / 2)
            ys = a * h**k * np.sin(h * t + k * np.pi / 2)
            return np.stack((xs, ys), axis=-1)

        return f

    def fused(t: FloatArray) -> FloatArray:
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(h * t), np.cos(h * t)
        out = np.empty((4,) + t.shape + (2,))
        out[0, ..., 0] = -a * s1
        out[1, ..., 0] = -a * w * c1
        out[2, ..., 0] = a * w**2 * s1
        out[3, ..., 0] = a * w**3 * c1
        out[0, ..., 1] = a * s2
        out[1, ..., 1] = a * h * c2
        out[2, ..., 1] = -a * h**2 * s2
        out[3, ..., 1] = -a * h**3 * c2
        return out

    return (fn(0), fn(1), fn(2), fn(3)), (fused, (reference_kernels.figure_eight_derivatives, np.array([a, w])))


def vectorized(name: str, label: str, fn: PathFunction) -> PathFunction:
    """A user's function of time that also takes an array of times (point by point if it must).

    Parameters
    ----------
    name : str
        The trajectory's name, for the messages.
    label : str
        The function's name (one of :data:`ORDERS`), for the messages.
    fn : callable
        The user's function ``t -> array of 2``.

    Returns
    -------
    callable
        ``t -> (2,)`` for a scalar ``t``, ``shape(t) + (2,)`` (or the transposed layout the
        user's function returns) for an array.
    """

    def point(t: float) -> FloatArray:
        raw = fn(t)
        try:
            out = float_array(raw)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{name}.{label}(t) must return numbers, got {show(raw)}") from exc
        if out.shape != (2,):
            raise InvalidArgumentError(f"{name}.{label}(t) must return shape (2,), got {out.shape} at t = {t:g}")
        return out

    def f(t: ArrayLike) -> ArrayLike:
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return fn(float(t))
        try:
            out = float_array(fn(t))
            if out.shape in (t.shape + (2,), (2,) + t.shape) and t.size != 2:
                return out
        except Exception:  # a scalar-only callable: evaluate point by point below
            pass
        return np.array([point(float(ti)) for ti in t]).reshape(t.shape + (2,))

    return f


def waypoint_spline(times: ArrayLike, xy: ArrayLike) -> tuple[Functions, tuple[float, float]]:
    """A quintic interpolating spline through waypoints and its first three derivatives.

    Parameters
    ----------
    times : ArrayLike
        Strictly increasing finite times [s], at least 6 of them.
    xy : ArrayLike
        Waypoints [m], shape ``(len(times), 2)``.

    Returns
    -------
    tuple
        The four functions, and the span ``(times[0], times[-1])`` on which they are defined.

    Raises
    ------
    InvalidArgumentError
        If ``times`` or ``xy`` is not as described.
    """
    try:
        t = float_array(times)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"times must be a 1-D array of numbers, got {show(times)}") from exc
    try:
        pts = float_array(xy)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"xy must be a numeric array of shape (len(times), 2), got {show(xy)}") from exc
    if t.ndim != 1 or t.size < 6:
        raise InvalidArgumentError(f"times must be a 1-D array of at least 6 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InvalidArgumentError(f"times must be finite and strictly increasing, got {show(t)}")
    if pts.shape != (t.size, 2) or not np.all(np.isfinite(pts)):
        raise InvalidArgumentError(f"xy must be a finite array of shape ({t.size}, 2), got shape {pts.shape}")
    from scipy.interpolate import make_interp_spline  # here: importing it costs a process 0.4 s

    spline = make_interp_spline(t, pts, k=5)
    derivs = [spline] + [spline.derivative(k) for k in (1, 2, 3)]
    p, dp, ddp, dddp = (lambda tt, s=s: s(tt) for s in derivs)
    return (p, dp, ddp, dddp), (float(t[0]), float(t[-1]))
