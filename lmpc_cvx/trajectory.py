"""Reference trajectories: the planar path of Section III and the check of Assumption 1.

A :class:`Trajectory` is a planar path ``p(t) = [x_d(t), y_d(t)]`` with its first
three time derivatives: the paper's Case I sine (eq. 43) and Case II figure eight (eq. 44),
a quintic spline through waypoints, or the user's functions (their formulas in
:mod:`lmpc_cvx.paths`). :func:`lmpc_cvx.reference.augmented_reference` lifts it to the
reference of eq. (7)-(9).

Assumption 1 (a speed bounded away from zero) is checked wherever the reference is
evaluated, against :data:`MIN_REFERENCE_SPEED`, and over whole intervals by
:meth:`Trajectory.check_speed`.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import paths
from ._validation import (
    FloatArray,
    all_finite,
    as_count,
    as_interval,
    as_positive,
    as_real,
    as_span,
    as_times,
    float_array,
    show,
)
from .errors import AssumptionViolationError, InvalidArgumentError, TrajectorySpanError
from .paths import PathFunction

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
#: the most samples :meth:`Trajectory.check_speed` takes by default (about 10 s of work)
MAX_SPEED_SAMPLES = 10_000_000
#: how many of the slowest local minima of the sampled speed the check refines
_REFINED = 1000

_MIN_SPEED2 = MIN_REFERENCE_SPEED**2
_ORDERS = paths.ORDERS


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
        fns, (fused, kernel) = paths.sine(c, a, w)
        out = cls(*fns, name="sine", fused=fused)
        out._kernel = kernel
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
        fns, (fused, kernel) = paths.figure_eight(a, w)
        out = cls(*fns, name="figure-eight", fused=fused)
        out._kernel = kernel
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
        return cls(*(paths.vectorized(name, label, fn) for label, fn in zip(_ORDERS, fns)), name=name)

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
        fns, span = paths.waypoint_spline(times, xy)
        return cls(*fns, name=name, span=span)

    # --- Assumption 1 -----------------------------------------------------------------------
    def check_speed(
        self,
        t0: float,
        t1: float,
        *,
        samples_per_second: float = 50.0,
        rtol: float = 1e-6,
        max_samples: int = MAX_SPEED_SAMPLES,
    ) -> float:
        """Check Assumption 1 (``||p'(t)|| > 0``) on ``[t0, t1]``; return the smallest speed.

        The speed is sampled on a grid and refined around its 1000 slowest local minima
        (all of them on an interval of the paper's length). Unlike the check at each
        evaluation time (:func:`augmented_reference`), this also finds a speed that
        vanishes between samples (a reference that reverses along a line).

        Parameters
        ----------
        t0, t1 : float
            The interval [s], ``t1 > t0``.
        samples_per_second : float
            Grid density, ``> 0``.
        rtol : float
            Relative threshold, ``>= 0``: the speed must exceed ``rtol`` times the largest
            speed on the interval, as well as :data:`MIN_REFERENCE_SPEED`.
        max_samples : int
            The most samples the grid may have (about 1 us each): a longer interval or a
            denser grid is refused, so that the check's work is bounded.

        Returns
        -------
        float
            The smallest speed ``||p'(t)||_2`` [m/s] on the interval.

        Raises
        ------
        AssumptionViolationError
            If the speed vanishes somewhere in the interval; the message names the time
            and the speed.
        InvalidArgumentError
            If the grid would have more than ``max_samples`` samples.
        """
        t0, t1 = as_interval(t0, t1)
        density = as_positive("samples_per_second", samples_per_second)
        rtol = as_positive("rtol", rtol, allow_zero=True)
        top_count = as_count("max_samples", max_samples, minimum=3)
        wanted = (t1 - t0) * density
        if not wanted < top_count:
            raise InvalidArgumentError(
                f"the interval [{t0:g}, {t1:g}] s at samples_per_second = {density:g} needs {wanted:.3g} samples, "
                f"more than max_samples = {top_count}: lower samples_per_second or split the interval"
            )
        n = max(int(np.ceil(wanted)) + 1, 3)
        t_min, v_min, top, minima = _sampled_speed(self.dp, t0, t1, n, density)
        # refine around the slowest local minima of the sampled speed: a reference that
        # reverses along a line stops between two samples, possibly not at the slowest one
        from scipy.optimize import minimize_scalar  # here: its import costs a tenth of a second

        for _, lo, hi in heapq.nsmallest(_REFINED, minima):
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


def _sampled_speed(
    dp: Callable[[Any], FloatArray], t0: float, t1: float, n: int, density: float
) -> tuple[float, float, float, list[tuple[float, float, float]]]:
    """The speed ``||dp||`` on ``[t0, t1]``: ``n`` samples at ``density`` a second, in chunks of ``_CHUNK``.

    Returns the time and the value of the slowest sample, the largest speed, and the
    :data:`_REFINED` slowest local minima (each chunk's ends and slowest sample included) as
    ``(speed, lo, hi)``, the bracket being the minimum's two neighbours.
    """
    edges = np.linspace(t0, t1, -(-(n - 1) // _CHUNK) + 1)
    t_min, v_min, top = t0, np.inf, 0.0
    minima: list[tuple[float, float, float]] = []
    for a, b in itertools.pairwise(edges.tolist()):
        grid = np.linspace(a, b, max(int(np.ceil((b - a) * density)) + 1, 3))
        speed = np.linalg.norm(dp(grid), axis=-1)
        top = max(top, float(speed.max()))
        k = int(np.argmin(speed))
        if speed[k] < v_min:
            t_min, v_min = float(grid[k]), float(speed[k])
        m = grid.size
        inner = np.flatnonzero((speed[1:-1] <= speed[:-2]) & (speed[1:-1] <= speed[2:])) + 1
        found = np.unique(np.concatenate(([0, m - 1, k], inner)))
        if found.size > _REFINED:
            found = found[np.argpartition(speed[found], _REFINED)[:_REFINED]]
        lo, hi = grid[np.maximum(found - 1, 0)], grid[np.minimum(found + 1, m - 1)]
        minima = heapq.nsmallest(_REFINED, [*minima, *zip(speed[found].tolist(), lo.tolist(), hi.tolist())])
    return t_min, v_min, top, minima
