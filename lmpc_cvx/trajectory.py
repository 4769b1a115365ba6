"""Reference trajectories and the augmented reference of Section III (eq. 7-9).

A :class:`Trajectory` is a planar path ``p(t) = [x_d(t), y_d(t)]`` with its first
three time derivatives. :func:`augmented_reference` lifts it to the full reference
state ``x_d = [x_d, y_d, psi_d, u_d, v_d, r_d]`` of eq. (7), the reference force
``tau_d`` of eq. (8) and the reference thrust ``u_d = B^+ tau_d`` of eq. (9).

Assumption 1 (a speed bounded away from zero) is checked wherever the reference is
evaluated, against :data:`MIN_REFERENCE_SPEED`, and over whole intervals by
:meth:`Trajectory.check_speed`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import make_interp_spline
from scipy.optimize import minimize_scalar

from ._validation import (
    FloatArray,
    all_finite,
    as_interval,
    as_positive,
    as_real,
    as_span,
    as_times,
    float_array,
    show,
)
from .errors import AssumptionViolationError, InvalidArgumentError, TrajectorySpanError
from .kernels import reference as reference_kernels
from .vehicles.model import VehicleModel, as_vehicle_model

PathFunction = Callable[[ArrayLike], ArrayLike]

#: Smallest reference speed ``||p'(t)||_2`` [m/s] accepted wherever the reference is
#: evaluated (Assumption 1: ``||p'|| >= p1_lo > 0``). The heading ``psi_d = atan2(y_d', x_d')``
#: is the direction of ``p'``. For a reference that stops, ``p'`` is zero up to rounding
#: (about 1e-16 to 1e-13 m/s for paths of metres to kilometres), and the direction of that
#: rounding noise is random, so ``psi_d`` flips by up to ``pi`` from one sample to the next.
#: At 1e-6 m/s, seven orders of magnitude above that noise, ``p'`` still fixes ``psi_d`` to
#: about 1e-7 rad, while no vehicle reference is that slow: the Falcon's are 0.1-1 m/s, and
#: the reference yaw rate ``r_d = (p' x p'') / ||p'||^2`` would there already be
#: ``1e6 ||p''||`` rad/s. The threshold is absolute (the library works in SI units, for one
#: vehicle) because a single evaluation time, as in one step of a control law, has no speed
#: scale of its own; :meth:`Trajectory.check_speed` adds a relative test over an interval.
MIN_REFERENCE_SPEED = 1e-6
#: samples per chunk of :meth:`Trajectory.check_speed` (bounds its memory on long intervals)
_CHUNK = 100_000

_MIN_SPEED2 = MIN_REFERENCE_SPEED**2
_ORDERS = ("p", "dp", "ddp", "dddp")


def _speed_error(name: str, t: float, speed: float, bound: str) -> AssumptionViolationError:
    """The error of a reference whose speed vanishes at ``t``; ``bound`` says below what."""
    return AssumptionViolationError(
        f"trajectory {name!r} violates Assumption 1: its speed ||p'(t)|| = {speed:.3g} m/s vanishes at "
        f"t = {t:.6g} s (below {bound}), so the heading reference psi_d = atan2(y_d', x_d') of eq. (7) "
        "is undefined"
    )


class Trajectory:
    """A planar reference ``p(t)`` and its derivatives up to the third (Assumption 1).

    Each of :meth:`p`, :meth:`dp`, :meth:`ddp`, :meth:`dddp` maps a scalar time to an
    array of shape ``(2,)`` and an array of times of shape ``(K,)`` to ``(K, 2)``.

    Parameters
    ----------
    p, dp, ddp, dddp : callable
        The position and its first three derivatives as functions of time.
    name : str
        A label for messages and results.
    fused : callable or None
        Optional ``t -> array of shape (4,) + shape(t) + (2,)`` evaluating all four at
        once, used by :meth:`derivatives`.
    span : tuple of float or None
        ``(t0, t1)`` for a trajectory defined on that interval only (a waypoint spline);
        evaluating it outside raises :class:`~lmpc_cvx.errors.InvalidArgumentError`.

    Raises
    ------
    InvalidArgumentError
        If a function is not callable, or if, evaluated at ``t = 0`` (at the start of
        ``span`` when given), it returns something other than two numbers. A function
        that raises there (e.g. one defined only for ``t > 0``) is checked when evaluated.
    """

    def __init__(
        self,
        p: PathFunction,
        dp: PathFunction,
        ddp: PathFunction,
        dddp: PathFunction,
        *,
        name: str = "custom",
        fused: Callable[[FloatArray], FloatArray] | None = None,
        span: tuple[float, float] | None = None,
    ) -> None:
        for label, fn in zip(_ORDERS, (p, dp, ddp, dddp)):
            if not callable(fn):
                raise InvalidArgumentError(f"{label} must be callable, got {fn!r}")
        if not isinstance(name, str):
            raise InvalidArgumentError(f"name must be a string, got {name!r}")
        if fused is not None and not callable(fused):
            raise InvalidArgumentError(f"fused must be callable or None, got {fused!r}")
        self._fns = (p, dp, ddp, dddp)
        self._fused = fused
        #: a compiled ``(t, params, out)`` writer of :meth:`derivatives` and its parameters (built-ins only)
        self._kernel: tuple[Callable[..., None], FloatArray] | None = None
        self.name = name
        #: ``(t0, t1)`` for a trajectory defined on an interval only, else ``None``
        self.span: tuple[float, float] | None = None if span is None else as_span("span", span)
        probe = np.asarray(0.0 if self.span is None else self.span[0])
        for order, fn in enumerate(self._fns):
            try:
                raw = fn(probe)
            except Exception:  # not defined at the probe time: checked when evaluated
                continue
            self._convert(order, raw, probe)

    def __repr__(self) -> str:
        return f"Trajectory(name={self.name!r})"

    def _check_span(self, t: FloatArray) -> None:
        """Raise if a time lies outside :attr:`span` (by more than rounding)."""
        if self.span is None or t.size == 0:
            return
        t0, t1 = self.span
        tol = 1e-9 * (t1 - t0)
        lo, hi = float(np.min(t)), float(np.max(t))
        if lo < t0 - tol or hi > t1 + tol:
            bad = lo if lo < t0 - tol else hi
            raise TrajectorySpanError(
                f"t = {bad:.6g} s is outside the time span [{t0:g}, {t1:g}] s of trajectory {self.name!r}, "
                "where it is not defined; extend its waypoints to cover every time at which it is "
                "evaluated, a controller's look-ahead included"
            )

    def _convert(self, order: int, raw: object, t_arr: FloatArray) -> FloatArray:
        """The output of the ``order``-th function as an array of shape ``shape(t) + (2,)``."""
        label = _ORDERS[order]
        try:
            out = float_array(raw)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{self.name}.{label}(t) must return numbers, got {show(raw)}") from exc
        expected = t_arr.shape + (2,)
        if out.shape != expected:
            # accept the transposed layout (2, K) from vectorized user callables
            if t_arr.ndim == 1 and out.shape == (2,) + t_arr.shape:
                out = out.T
            elif t_arr.ndim == 1 and out.shape == (2,):
                out = np.broadcast_to(out, expected).copy()
            else:
                raise InvalidArgumentError(f"{self.name}.{label}(t) must return shape {expected}, got {out.shape}")
        return out

    def _eval(self, order: int, t: ArrayLike) -> FloatArray:
        t_arr = as_times("t", t)
        self._check_span(t_arr)
        out = self._convert(order, self._fns[order](t_arr), t_arr)
        if not all_finite(out):
            raise InvalidArgumentError(f"{self.name}.{_ORDERS[order]}(t) returned a non-finite value at t = {show(t)}")
        return out

    def derivatives(self, t: ArrayLike) -> FloatArray:
        """The position and its first three derivatives at once.

        Built-in trajectories evaluate their trigonometric terms once for all four.

        Parameters
        ----------
        t : ArrayLike
            A finite time [s] or a 1-D array of them.

        Returns
        -------
        numpy.ndarray
            Of shape ``(4,) + shape(t) + (2,)``.
        """
        if self._fused is None:
            return np.stack([self._eval(k, t) for k in range(4)])
        t_arr = as_times("t", t)
        self._check_span(t_arr)
        return self._fused(t_arr)

    def p(self, t: ArrayLike) -> FloatArray:
        """Position ``p(t)``.

        Parameters
        ----------
        t : ArrayLike
            A finite time [s] or a 1-D array of ``K`` of them.

        Returns
        -------
        numpy.ndarray
            Shape ``(2,)`` or ``(K, 2)``.
        """
        return self._eval(0, t)

    def dp(self, t: ArrayLike) -> FloatArray:
        """Velocity ``p'(t)``.

        Parameters
        ----------
        t : ArrayLike
            A finite time [s] or a 1-D array of ``K`` of them.

        Returns
        -------
        numpy.ndarray
            Shape ``(2,)`` or ``(K, 2)``.
        """
        return self._eval(1, t)

    def ddp(self, t: ArrayLike) -> FloatArray:
        """Acceleration ``p''(t)``.

        Parameters
        ----------
        t : ArrayLike
            A finite time [s] or a 1-D array of ``K`` of them.

        Returns
        -------
        numpy.ndarray
            Shape ``(2,)`` or ``(K, 2)``.
        """
        return self._eval(2, t)

    def dddp(self, t: ArrayLike) -> FloatArray:
        """Jerk ``p'''(t)``.

        Parameters
        ----------
        t : ArrayLike
            A finite time [s] or a 1-D array of ``K`` of them.

        Returns
        -------
        numpy.ndarray
            Shape ``(2,)`` or ``(K, 2)``.
        """
        return self._eval(3, t)

    # --- constructors ---------------------------------------------------------------------
    @classmethod
    def sine(cls, speed: float = 0.5, amplitude: float = 1.0, omega: float = 0.5) -> Trajectory:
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
        Trajectory
        """
        a, w, c = as_real("amplitude", amplitude), as_real("omega", omega), as_real("speed", speed)

        def _pair(fx: Callable[[FloatArray], FloatArray], fy: Callable[[FloatArray], FloatArray]) -> PathFunction:
            def fn(t: ArrayLike) -> FloatArray:
                t = np.asarray(t, dtype=float)
                return np.stack((fx(t), fy(t)), axis=-1)

            return fn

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

        out = cls(
            _pair(lambda t: c * t, lambda t: a * np.sin(w * t)),
            _pair(lambda t: np.full_like(t, c), lambda t: a * w * np.cos(w * t)),
            _pair(np.zeros_like, lambda t: -a * w**2 * np.sin(w * t)),
            _pair(np.zeros_like, lambda t: -a * w**3 * np.cos(w * t)),
            name="sine",
            fused=fused,
        )
        out._kernel = (reference_kernels.sine_derivatives, np.array([a, w, c]))
        return out

    @classmethod
    def figure_eight(cls, amplitude: float = 1.0, omega: float = 0.5) -> Trajectory:
        """Case II, eq. (44): ``x_d = -a sin(w t)``, ``y_d = a sin(w t / 2)``.

        Parameters
        ----------
        amplitude : float
            ``a`` [m].
        omega : float
            ``w`` [rad/s].

        Returns
        -------
        Trajectory
        """
        a, w = as_real("amplitude", amplitude), as_real("omega", omega)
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

        out = cls(fn(0), fn(1), fn(2), fn(3), name="figure-eight", fused=fused)
        out._kernel = (reference_kernels.figure_eight_derivatives, np.array([a, w]))
        return out

    @classmethod
    def from_callables(
        cls, p: PathFunction, dp: PathFunction, ddp: PathFunction, dddp: PathFunction, *, name: str = "custom"
    ) -> Trajectory:
        """A user-defined trajectory; each callable maps a time ``t`` to an array of 2.

        Callables that only accept a scalar are evaluated point by point for arrays.

        Parameters
        ----------
        p, dp, ddp, dddp : callable
            The position and its first three derivatives.
        name : str
            A label for messages and results.

        Returns
        -------
        Trajectory

        Raises
        ------
        InvalidArgumentError
            If an argument is not callable or returns, at ``t = 0`` or when evaluated,
            anything but two numbers per time; the message names the function.
        """
        if not isinstance(name, str):
            raise InvalidArgumentError(f"name must be a string, got {name!r}")
        fns = (p, dp, ddp, dddp)
        for label, fn in zip(_ORDERS, fns):
            if not callable(fn):
                raise InvalidArgumentError(f"{label} must be callable, got {fn!r}")

        def point(label: str, fn: PathFunction, t: float) -> FloatArray:
            raw = fn(t)
            try:
                out = float_array(raw)
            except (TypeError, ValueError) as exc:
                raise InvalidArgumentError(f"{name}.{label}(t) must return numbers, got {show(raw)}") from exc
            if out.shape != (2,):
                raise InvalidArgumentError(f"{name}.{label}(t) must return shape (2,), got {out.shape} at t = {t:g}")
            return out

        def vectorized(label: str, fn: PathFunction) -> PathFunction:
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
                return np.array([point(label, fn, float(ti)) for ti in t]).reshape(t.shape + (2,))

            return f

        return cls(*(vectorized(label, fn) for label, fn in zip(_ORDERS, fns)), name=name)

    @classmethod
    def from_waypoints(cls, times: ArrayLike, xy: ArrayLike, *, name: str = "waypoints") -> Trajectory:
        """A quintic interpolating spline through waypoints (C^4, smooth to the third derivative).

        The spline is defined on ``[times[0], times[-1]]`` only (its :attr:`span`): a quintic
        extrapolated beyond the waypoints runs off like ``t^5``, so evaluating it outside
        raises :class:`~lmpc_cvx.errors.InvalidArgumentError` rather than warning.

        Parameters
        ----------
        times : ArrayLike
            Strictly increasing finite times [s], at least 6 of them.
        xy : ArrayLike
            Waypoints [m], shape ``(len(times), 2)``.
        name : str
            A label for messages and results.

        Returns
        -------
        Trajectory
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
        spline = make_interp_spline(t, pts, k=5)
        derivs = [spline] + [spline.derivative(k) for k in (1, 2, 3)]
        return cls(*(lambda tt, s=s: s(tt) for s in derivs), name=name, span=(float(t[0]), float(t[-1])))

    # --- Assumption 1 -----------------------------------------------------------------------
    def check_speed(self, t0: float, t1: float, *, samples_per_second: float = 50.0, rtol: float = 1e-6) -> float:
        """Check Assumption 1 (``||p'(t)|| > 0``) on ``[t0, t1]``; return the smallest speed.

        The speed is sampled on a grid and refined around every local minimum. Unlike the
        check at each evaluation time (:func:`augmented_reference`), this also finds a
        speed that vanishes between samples (a reference that reverses along a line).

        Parameters
        ----------
        t0, t1 : float
            The interval [s], ``t1 > t0``.
        samples_per_second : float
            Grid density, ``> 0``.
        rtol : float
            Relative threshold, ``>= 0``: the speed must exceed ``rtol`` times the largest
            speed on the interval, as well as :data:`MIN_REFERENCE_SPEED`.

        Returns
        -------
        float
            The smallest speed ``||p'(t)||_2`` [m/s] on the interval.

        Raises
        ------
        AssumptionViolationError
            If the speed vanishes somewhere in the interval; the message names the time
            and the speed.
        """
        t0, t1 = as_interval(t0, t1)
        density = as_positive("samples_per_second", samples_per_second)
        rtol = as_positive("rtol", rtol, allow_zero=True)
        n = max(int(np.ceil((t1 - t0) * density)) + 1, 3)
        edges = np.linspace(t0, t1, -(-(n - 1) // _CHUNK) + 1)  # chunks of at most _CHUNK samples
        t_min, v_min, top = t0, np.inf, 0.0
        for a, b in itertools.pairwise(edges.tolist()):
            grid = np.linspace(a, b, max(int(np.ceil((b - a) * density)) + 1, 3))
            speed = np.linalg.norm(self.dp(grid), axis=-1)
            top = max(top, float(speed.max()))
            k = int(np.argmin(speed))
            if speed[k] < v_min:
                t_min, v_min = float(grid[k]), float(speed[k])
            # refine around every local minimum of the sampled speed: a reference that reverses
            # along a line stops between two samples, possibly not at the slowest sample
            m = grid.size
            inner = np.flatnonzero((speed[1:-1] <= speed[:-2]) & (speed[1:-1] <= speed[2:])) + 1
            for j in sorted({0, m - 1, k, *inner.tolist()}):
                lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, m - 1)]
                res = minimize_scalar(
                    lambda s: float(np.linalg.norm(self.dp(s))),
                    bounds=(lo, hi),
                    method="bounded",
                    options={"xatol": 1e-10},
                )
                if res.fun < v_min:
                    t_min, v_min = float(res.x), float(res.fun)
        scale = max(top, 1e-12)
        if v_min < MIN_REFERENCE_SPEED:
            raise _speed_error(self.name, t_min, v_min, f"MIN_REFERENCE_SPEED = {MIN_REFERENCE_SPEED:g} m/s")
        if v_min <= rtol * scale:
            raise _speed_error(self.name, t_min, v_min, f"rtol = {rtol:g} times the largest speed {scale:.3g} m/s")
        return v_min


@dataclass(frozen=True)
class AugmentedReference:
    """The reference of eq. (7)-(9) at one time or a batch of times (leading axis).

    Attributes
    ----------
    t : FloatArray
        The time(s) [s].
    eta : FloatArray
        ``[x_d, y_d, psi_d]``, ``psi_d`` in ``(-pi, pi]``.
    eta_dot : FloatArray
        ``d/dt eta_d = R(psi_d) v_d``.
    eta_ddot : FloatArray
        ``d^2/dt^2 eta_d``.
    nu : FloatArray
        ``v_d = [u_d, 0, r_d]``.
    nu_dot : FloatArray
        ``d/dt v_d``.
    model : VehicleModel
        The vehicle of ``tau_d`` and ``u_d``.
    """

    t: FloatArray
    eta: FloatArray
    eta_dot: FloatArray
    eta_ddot: FloatArray
    nu: FloatArray
    nu_dot: FloatArray
    model: VehicleModel = field(repr=False, compare=False)

    @cached_property
    def tau(self) -> FloatArray:
        """The reference force of eq. (8): ``M v_d_dot + C(v_d) v_d + D(v_d) v_d`` (g = 0)."""
        return inertia_force(self.model, self.nu_dot) + self.model.coriolis_damping_force(self.nu)

    @cached_property
    def thrust(self) -> FloatArray:
        """The reference thrust ``u_d = B^+ tau_d`` of eq. (9)."""
        return self.tau @ self.model.B_pinv.T

    def at(self, k: int) -> AugmentedReference:
        """The ``k``-th sample of a batched reference.

        Parameters
        ----------
        k : int
            The index of the time.

        Returns
        -------
        AugmentedReference
        """
        return AugmentedReference(
            self.t[k], self.eta[k], self.eta_dot[k], self.eta_ddot[k], self.nu[k], self.nu_dot[k], model=self.model
        )

    @property
    def state(self) -> FloatArray:
        """The full reference state ``x_d = [eta_d, v_d]`` of eq. (7)."""
        return np.concatenate((self.eta, self.nu), axis=-1)


def augmented_reference(model: VehicleModel, trajectory: Trajectory, t: ArrayLike) -> AugmentedReference:
    """Eq. (7)-(9): heading, body velocities, their derivatives, ``tau_d`` and ``u_d``.

    ``psi_d = atan2(y_d', x_d')``, ``u_d = ||p'||``, ``v_d = 0``,
    ``r_d = (x_d' y_d'' - y_d' x_d'') / ||p'||^2`` (eq. 7); the derivatives of ``u_d`` and
    ``r_d`` follow eq. (10); ``tau_d = M v_d' + C(v_d) v_d + D(v_d) v_d`` (eq. 8, g = 0).

    Parameters
    ----------
    model : VehicleModel
        The vehicle whose ``M``, ``C``, ``D`` and ``B`` give ``tau_d`` and ``u_d``.
    trajectory : Trajectory
        The planar reference.
    t : ArrayLike
        A finite time [s] or a 1-D array of them: the times at which the controllers use
        the reference.

    Returns
    -------
    AugmentedReference

    Raises
    ------
    AssumptionViolationError
        If the speed ``||p'(t)||`` is below :data:`MIN_REFERENCE_SPEED` at one of the
        times; the message names the first such time and its speed.
    """
    model = as_vehicle_model("model", model)
    trajectory = as_trajectory("trajectory", trajectory)
    t_arr = as_times("t", t)
    D = trajectory.derivatives(t_arr)
    dx, dy = D[1, ..., 0], D[1, ..., 1]
    ddx, ddy = D[2, ..., 0], D[2, ..., 1]
    speed2 = dx * dx + dy * dy
    if t_arr.size and not np.min(speed2) >= _MIN_SPEED2:
        k = int(np.argmax(~(speed2.reshape(-1) >= _MIN_SPEED2)))  # the first slow time
        raise _speed_error(
            trajectory.name,
            float(t_arr.reshape(-1)[k]),
            float(np.sqrt(speed2.reshape(-1)[k])),
            f"MIN_REFERENCE_SPEED = {MIN_REFERENCE_SPEED:g} m/s",
        )
    inv2 = 1.0 / speed2
    speed = np.sqrt(speed2)
    cross = dx * ddy - dy * ddx
    dot = dx * ddx + dy * ddy
    r_d = cross * inv2
    shape = t_arr.shape + (3,)
    eta, eta_dot, eta_ddot = np.empty(shape), np.empty(shape), np.empty(shape)
    nu, nu_dot = np.zeros(shape), np.zeros(shape)
    eta[..., :2] = D[0]
    eta[..., 2] = np.arctan2(dy, dx)
    eta_dot[..., :2] = D[1]
    eta_dot[..., 2] = r_d
    eta_ddot[..., :2] = D[2]
    # eq. (10): the derivative of r_d
    eta_ddot[..., 2] = (dx * D[3, ..., 1] - dy * D[3, ..., 0]) * inv2 - 2.0 * dot * cross * inv2 * inv2
    nu[..., 0] = speed
    nu[..., 2] = r_d
    nu_dot[..., 0] = dot / speed
    nu_dot[..., 2] = eta_ddot[..., 2]
    return AugmentedReference(t_arr, eta, eta_dot, eta_ddot, nu, nu_dot, model=model)


def inertia_force(model: VehicleModel, acceleration: FloatArray) -> FloatArray:
    """``M a`` for a batch of accelerations ``a`` (``(..., 3)``), as ``a M^T``.

    For the Falcon's diagonal ``M`` of eq. (2) this is the product entry by entry, exactly
    (the off-diagonal zeros add nothing).

    Parameters
    ----------
    model : VehicleModel
        The model whose ``M`` is used.
    acceleration : ndarray, shape (..., 3)
        Body accelerations.

    Returns
    -------
    ndarray, shape (..., 3)
        The inertial force [N, N, N m].
    """
    return acceleration @ model.M.T


def as_trajectory(name: str, value: Any) -> Trajectory:
    """Return ``value`` if it is a :class:`Trajectory`, else raise.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : Any
        The candidate trajectory (``None`` is rejected too).

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidArgumentError
        If ``value`` is not a :class:`Trajectory`.
    """
    if not isinstance(value, Trajectory):
        raise InvalidArgumentError(f"{name} must be a Trajectory, got {type(value).__name__}")
    return value
