"""Reference trajectories and the augmented reference of Section III (eq. 7-9).

A :class:`Trajectory` is a planar path ``p(t) = [x_d(t), y_d(t)]`` with its first
three time derivatives. :func:`augmented_reference` lifts it to the full reference
state ``x_d = [x_d, y_d, psi_d, u_d, v_d, r_d]`` of eq. (7), the reference force
``tau_d`` of eq. (8) and the reference thrust ``u_d = B^+ tau_d`` of eq. (9).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import make_interp_spline
from scipy.optimize import minimize_scalar

from ._validation import FloatArray
from .errors import AssumptionViolationError, InvalidArgumentError
from .model import FalconModel

PathFunction = Callable[[ArrayLike], ArrayLike]


class Trajectory:
    """A planar reference ``p(t)`` and its derivatives up to the third (Assumption 1).

    Each of :meth:`p`, :meth:`dp`, :meth:`ddp`, :meth:`dddp` maps a scalar time to an
    array of shape ``(2,)`` and an array of times of shape ``(K,)`` to ``(K, 2)``.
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
    ) -> None:
        for label, fn in (("p", p), ("dp", dp), ("ddp", ddp), ("dddp", dddp)):
            if not callable(fn):
                raise InvalidArgumentError(f"{label} must be callable, got {fn!r}")
        self._fns = (p, dp, ddp, dddp)
        self._fused = fused
        self.name = name

    def __repr__(self) -> str:
        return f"Trajectory(name={self.name!r})"

    def _eval(self, order: int, t: ArrayLike) -> FloatArray:
        t_arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t_arr)):
            raise InvalidArgumentError(f"t must be finite, got {t!r}")
        if t_arr.ndim > 1:
            raise InvalidArgumentError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
        out = np.asarray(self._fns[order](t_arr), dtype=float)
        expected = t_arr.shape + (2,)
        if out.shape != expected:
            # accept the transposed layout (2, K) from vectorized user callables
            if t_arr.ndim == 1 and out.shape == (2,) + t_arr.shape:
                out = out.T
            elif t_arr.ndim == 1 and out.shape == (2,):
                out = np.broadcast_to(out, expected).copy()
            else:
                name = ("p", "dp", "ddp", "dddp")[order]
                raise InvalidArgumentError(f"{self.name}.{name}(t) must return shape {expected}, got {out.shape}")
        if not np.all(np.isfinite(out)):
            name = ("p", "dp", "ddp", "dddp")[order]
            raise InvalidArgumentError(f"{self.name}.{name}(t) returned a non-finite value at t = {t!r}")
        return out

    def derivatives(self, t: ArrayLike) -> FloatArray:
        """The position and its first three derivatives at once, shape ``(4,) + shape(t) + (2,)``.

        Built-in trajectories evaluate their trigonometric terms once for all four.
        """
        t_arr = np.asarray(t, dtype=float)
        if self._fused is None or not np.all(np.isfinite(t_arr)) or t_arr.ndim > 1:
            return np.stack([self._eval(k, t) for k in range(4)])  # _eval raises the clear errors
        return self._fused(t_arr)

    def p(self, t: ArrayLike) -> FloatArray:
        """Position ``p(t)``."""
        return self._eval(0, t)

    def dp(self, t: ArrayLike) -> FloatArray:
        """Velocity ``p'(t)``."""
        return self._eval(1, t)

    def ddp(self, t: ArrayLike) -> FloatArray:
        """Acceleration ``p''(t)``."""
        return self._eval(2, t)

    def dddp(self, t: ArrayLike) -> FloatArray:
        """Jerk ``p'''(t)``."""
        return self._eval(3, t)

    # --- constructors ---------------------------------------------------------------------
    @classmethod
    def sine(cls, speed: float = 0.5, amplitude: float = 1.0, omega: float = 0.5) -> Trajectory:
        """Case I, eq. (43): ``x_d = speed t``, ``y_d = amplitude sin(omega t)``."""
        a, w, c = float(amplitude), float(omega), float(speed)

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

        return cls(
            _pair(lambda t: c * t, lambda t: a * np.sin(w * t)),
            _pair(lambda t: np.full_like(t, c), lambda t: a * w * np.cos(w * t)),
            _pair(np.zeros_like, lambda t: -a * w**2 * np.sin(w * t)),
            _pair(np.zeros_like, lambda t: -a * w**3 * np.cos(w * t)),
            name="sine",
            fused=fused,
        )

    @classmethod
    def figure_eight(cls, amplitude: float = 1.0, omega: float = 0.5) -> Trajectory:
        """Case II, eq. (44): ``x_d = -a sin(w t)``, ``y_d = a sin(w t / 2)``."""
        a, w = float(amplitude), float(omega)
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

        return cls(fn(0), fn(1), fn(2), fn(3), name="figure-eight", fused=fused)

    @classmethod
    def from_callables(
        cls, p: PathFunction, dp: PathFunction, ddp: PathFunction, dddp: PathFunction, *, name: str = "custom"
    ) -> Trajectory:
        """A user-defined trajectory; each callable maps ``t`` to an array of 2.

        Callables that only accept a scalar are evaluated point by point for arrays.
        """

        def vectorized(fn: PathFunction) -> PathFunction:
            def f(t: ArrayLike) -> FloatArray:
                t = np.asarray(t, dtype=float)
                if t.ndim == 0:
                    return np.asarray(fn(float(t)), dtype=float)
                try:
                    out = np.asarray(fn(t), dtype=float)
                    if out.shape in (t.shape + (2,), (2,) + t.shape) and t.size != 2:
                        return out
                except Exception:
                    pass
                return np.array([np.asarray(fn(float(ti)), dtype=float) for ti in t]).reshape(t.shape + (2,))

            return f

        return cls(vectorized(p), vectorized(dp), vectorized(ddp), vectorized(dddp), name=name)

    @classmethod
    def from_waypoints(cls, times: ArrayLike, xy: ArrayLike, *, name: str = "waypoints") -> Trajectory:
        """A quintic interpolating spline through waypoints (C^4, smooth to the third derivative).

        Parameters
        ----------
        times:
            Strictly increasing times, at least 6 of them.
        xy:
            Waypoints, shape ``(len(times), 2)``.
        """
        t = np.asarray(times, dtype=float)
        pts = np.asarray(xy, dtype=float)
        if t.ndim != 1 or t.size < 6:
            raise InvalidArgumentError(f"times must be a 1-D array of at least 6 times, got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InvalidArgumentError("times must be finite and strictly increasing")
        if pts.shape != (t.size, 2) or not np.all(np.isfinite(pts)):
            raise InvalidArgumentError(f"xy must be a finite array of shape ({t.size}, 2), got shape {pts.shape}")
        spline = make_interp_spline(t, pts, k=5)
        derivs = [spline] + [spline.derivative(k) for k in (1, 2, 3)]
        return cls(*(lambda tt, s=s: s(tt) for s in derivs), name=name)

    # --- Assumption 1 -----------------------------------------------------------------------
    def check_speed(self, t0: float, t1: float, *, samples_per_second: float = 50.0, rtol: float = 1e-6) -> float:
        """Check Assumption 1 (``||p'(t)|| > 0``) on ``[t0, t1]``; return the smallest speed.

        The speed is sampled on a grid and refined around the slowest sample.

        Raises
        ------
        AssumptionViolationError
            If the speed vanishes (below ``rtol`` times the largest speed) somewhere in
            the span; the message names the time.
        """
        n = max(int(np.ceil((t1 - t0) * samples_per_second)) + 1, 3)
        grid = np.linspace(t0, t1, n)
        speed = np.linalg.norm(self.dp(grid), axis=-1)
        k = int(np.argmin(speed))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, n - 1)]
        res = minimize_scalar(
            lambda s: float(np.linalg.norm(self.dp(s))), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}
        )
        t_min, v_min = (float(res.x), float(res.fun)) if res.fun < speed[k] else (float(grid[k]), float(speed[k]))
        scale = max(float(speed.max()), 1e-12)
        if v_min <= rtol * scale:
            raise AssumptionViolationError(
                f"trajectory {self.name!r} violates Assumption 1: its speed ||p'(t)|| = {v_min:.3g} "
                f"vanishes at t = {t_min:.6g} s, so the heading reference psi_d of eq. (7) is undefined"
            )
        return v_min


@dataclass(frozen=True)
class AugmentedReference:
    """The reference of eq. (7)-(9) at one time or a batch of times (leading axis)."""

    t: FloatArray
    eta: FloatArray  #: [x_d, y_d, psi_d], psi_d in (-pi, pi]
    eta_dot: FloatArray  #: d/dt eta_d = R(psi_d) v_d
    eta_ddot: FloatArray  #: d^2/dt^2 eta_d
    nu: FloatArray  #: v_d = [u_d, 0, r_d]
    nu_dot: FloatArray  #: d/dt v_d
    model: FalconModel = field(repr=False, compare=False)

    @cached_property
    def tau(self) -> FloatArray:
        """The reference force of eq. (8): ``M v_d_dot + C(v_d) v_d + D(v_d) v_d`` (g = 0)."""
        return self.model.M.diagonal() * self.nu_dot + self.model.coriolis_damping_force(self.nu)

    @cached_property
    def thrust(self) -> FloatArray:
        """The reference thrust ``u_d = B^+ tau_d`` of eq. (9)."""
        return self.tau @ self.model.B_pinv.T

    def at(self, k: int) -> AugmentedReference:
        """The ``k``-th sample of a batched reference."""
        return AugmentedReference(
            self.t[k], self.eta[k], self.eta_dot[k], self.eta_ddot[k], self.nu[k], self.nu_dot[k], model=self.model
        )

    @property
    def state(self) -> FloatArray:
        """The full reference state ``x_d = [eta_d, v_d]`` of eq. (7)."""
        return np.concatenate((self.eta, self.nu), axis=-1)


def augmented_reference(model: FalconModel, trajectory: Trajectory, t: ArrayLike) -> AugmentedReference:
    """Eq. (7)-(9): heading, body velocities, their derivatives, ``tau_d`` and ``u_d``.

    ``psi_d = atan2(y_d', x_d')``, ``u_d = ||p'||``, ``v_d = 0``,
    ``r_d = (x_d' y_d'' - y_d' x_d'') / ||p'||^2`` (eq. 7); the derivatives of ``u_d`` and
    ``r_d`` follow eq. (10); ``tau_d = M v_d' + C(v_d) v_d + D(v_d) v_d`` (eq. 8, g = 0).
    """
    t_arr = np.asarray(t, dtype=float)
    D = trajectory.derivatives(t_arr)
    dx, dy = D[1, ..., 0], D[1, ..., 1]
    ddx, ddy = D[2, ..., 0], D[2, ..., 1]
    speed2 = dx * dx + dy * dy
    if np.min(speed2) <= 0.0:
        bad = t_arr if t_arr.ndim == 0 else t_arr[np.argmin(speed2)]
        raise AssumptionViolationError(
            f"trajectory {trajectory.name!r} violates Assumption 1: its speed vanishes at t = {float(bad):.6g} s"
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
