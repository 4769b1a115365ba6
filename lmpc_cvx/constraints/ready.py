"""The ready constraints: thrust-rate limits, body-velocity bounds, half-planes on the position."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidArgumentError
from .base import PENALTY_FACTOR, STATE_ATOL, THRUST_RTOL, Built, Constraint, HorizonVariables

__all__ = ["HalfPlane", "ThrustRate", "VelocityBounds", "half_plane", "thrust_rate", "velocity_bounds"]


class ThrustRate(Constraint):
    """``|u_k - u_{k-1}| <= max_step`` per thruster and step, ``u_{-1}`` the last applied thrust (hard).

    At a run's first step no thrust was applied before it, and the first row is relaxed to
    the box (every boxed ``u_0`` satisfies it).

    Parameters
    ----------
    max_step : float or array_like, shape (n,)
        The largest thrust change per sampling period [N], per thruster or for all.
    name : str
        The constraint's name.
    """

    def __init__(self, max_step: ArrayLike, name: str = "thrust_rate") -> None:
        super().__init__(name)
        step = np.asarray(max_step, dtype=float)
        if step.ndim > 1 or not np.all(np.isfinite(step)) or not np.all(step > 0):
            raise InvalidArgumentError(
                f"max_step must be positive and finite (a number or one per thruster), got {max_step!r}"
            )
        self.max_step = step

    def build(self, v: HorizonVariables) -> Built:
        """The rows ``-max_step <= u_k - u_{k-1} <= max_step`` (see :meth:`Constraint.build`).

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        Built
            The rows, hard.
        """
        import cvxpy as cp

        n = v.box.n
        if self.max_step.ndim == 1 and self.max_step.shape != (n,):
            raise InvalidArgumentError(f"max_step has {self.max_step.size} values for the {n} thrusters")
        step = np.broadcast_to(self.max_step, (n,)).astype(float)
        first = cp.Parameter(n, name=f"{self.name}_first", nonneg=True, value=step.copy())
        # at a run's first step u_prev is the box's centre c and the bound its half-width r:
        # every boxed u_0 is within it
        free = v.box.radius.copy()

        def update(first_step: bool) -> None:
            first.value = free if first_step else step

        first_step = v.u[0] - v.u_prev
        rows = [first_step <= first, -first_step <= first]
        if v.horizon > 1:  # two-sided rows rather than abs(), which cvxpy would give variables of its own
            steps, bound = v.u[1:] - v.u[:-1], np.broadcast_to(step, (v.horizon - 1, n))
            rows += [steps <= bound, -steps <= bound]
        return Built(rows, rows, update=update, tolerance=THRUST_RTOL * float(np.max(v.box.reach)))


class _Soft(Constraint):
    """Rows ``expression <= 0``, hard or with an exact L1 penalty (one slack per row)."""

    def __init__(self, name: str, soft: bool, penalty: float | None) -> None:
        super().__init__(name)
        if penalty is not None and not (isinstance(penalty, (int, float)) and np.isfinite(penalty) and penalty > 0):
            raise InvalidArgumentError(f"penalty must be a positive finite number or None, got {penalty!r}")
        self.soft, self.penalty = bool(soft), None if penalty is None else float(penalty)

    def rows(self, v: HorizonVariables) -> Any:
        """The expression that is ``<= 0`` where the constraint holds (see the subclasses).

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        cvxpy.Expression
            The rows.
        """
        raise NotImplementedError

    def build(self, v: HorizonVariables) -> Built:
        """The rows, hard or soft (see :meth:`Constraint.build`).

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        Built
            The rows (with slacks when soft), their hard form and the penalty.
        """
        import cvxpy as cp

        expression = self.rows(v)
        checks = [expression <= 0]
        if not self.soft:
            return Built(checks, checks, tolerance=STATE_ATOL)
        slack = cp.Variable(expression.shape, name=f"{self.name}_slack", nonneg=True)
        penalty = self.penalty
        if penalty is None:
            penalty = PENALTY_FACTOR * float(np.linalg.eigvalsh(v.weights.Q + v.weights.P).max())
        return Built([expression <= slack], checks, penalty * cp.sum(slack), tolerance=STATE_ATOL)


class VelocityBounds(_Soft):
    """``lower <= nu_k <= upper`` on the body velocities ``(u, v, r)`` at stages ``1..N``.

    Parameters
    ----------
    lower, upper : array_like, shape (3,)
        The bounds [m/s, m/s, rad/s]; ``-inf``/``inf`` (or ``None``) for none.
    soft : bool
        With an exact L1 penalty (the default), or hard.
    penalty : float, optional
        The penalty weight of the soft form, per unit of violation in units of (12a); default
        :data:`PENALTY_FACTOR` times the largest eigenvalue of ``Q + P``.
    name : str
        The constraint's name.
    """

    def __init__(
        self,
        lower: ArrayLike | None,
        upper: ArrayLike | None,
        soft: bool = True,
        penalty: float | None = None,
        name: str = "velocity_bounds",
    ) -> None:
        super().__init__(name, soft, penalty)
        lo = np.full(3, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(3, np.inf) if upper is None else np.asarray(upper, dtype=float)
        lo = np.where(np.isnan(lo), -np.inf, lo) if lo.shape == (3,) else lo
        if lo.shape != (3,) or hi.shape != (3,):
            raise InvalidArgumentError(f"lower and upper must have shape (3,), got {lo.shape} and {hi.shape}")
        if np.isnan(hi).any() or not np.all(lo < hi):
            raise InvalidArgumentError(f"velocity bounds need lower < upper, got lower={lower!r}, upper={upper!r}")
        self.lower, self.upper = lo, hi
        self._upper, self._lower = np.flatnonzero(np.isfinite(hi)), np.flatnonzero(np.isfinite(lo))
        if self._upper.size + self._lower.size == 0:
            raise InvalidArgumentError("velocity_bounds: every bound is infinite, there is nothing to impose")

    def rows(self, v: HorizonVariables) -> Any:
        """``nu_k - upper`` and ``lower - nu_k`` for the finite bounds, ``k = 1..N``.

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        cvxpy.Expression, shape (N, m)
            The rows.
        """
        import cvxpy as cp

        nu = v.nu[1:]
        parts = []
        if self._upper.size:
            parts.append(nu[:, self._upper] - self.upper[self._upper])
        if self._lower.size:
            parts.append(self.lower[self._lower] - nu[:, self._lower])
        return parts[0] if len(parts) == 1 else cp.hstack(parts)


class HalfPlane(_Soft):
    """``normal . (x_k, y_k) <= offset`` at stages ``1..N``: the allowed side of a line in the plane.

    A keep-out line is the half-plane on the other side; a corridor is two of them.

    Parameters
    ----------
    normal : array_like, shape (2,)
        The line's outward normal (the forbidden side), nonzero; any length (it is normalized,
        so that a margin is a distance in metres).
    offset : float
        The line's offset: ``normal . (x, y) <= offset`` is allowed.
    soft : bool
        With an exact L1 penalty (the default), or hard.
    penalty : float, optional
        The penalty weight of the soft form (as :class:`VelocityBounds`).
    name : str
        The constraint's name.
    """

    def __init__(
        self,
        normal: ArrayLike,
        offset: float,
        soft: bool = True,
        penalty: float | None = None,
        name: str = "half_plane",
    ) -> None:
        super().__init__(name, soft, penalty)
        a = np.asarray(normal, dtype=float)
        length = float(np.linalg.norm(a)) if a.shape == (2,) else 0.0
        if a.shape != (2,) or not np.isfinite(length) or length == 0.0:
            raise InvalidArgumentError(f"normal must be a finite nonzero vector of shape (2,), got {normal!r}")
        if not np.isfinite(offset):
            raise InvalidArgumentError(f"offset must be finite, got {offset!r}")
        self.normal, self.offset = a / length, float(offset) / length

    def rows(self, v: HorizonVariables) -> Any:
        """``normal . p_k - offset`` for ``k = 1..N`` (see :class:`HalfPlane`).

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        cvxpy.Expression, shape (N,)
            The rows [m].
        """
        return v.x[1:, :2] @ self.normal - self.offset


def thrust_rate(max_step: ArrayLike, *, name: str = "thrust_rate") -> ThrustRate:
    """A thrust-rate limit, the step from the last applied thrust included (see :class:`ThrustRate`).

    Parameters
    ----------
    max_step : float or array_like, shape (n,)
        The largest change per sampling period [N].
    name : str
        The constraint's name.

    Returns
    -------
    ThrustRate
        The constraint.
    """
    return ThrustRate(max_step, name)


def velocity_bounds(
    lower: ArrayLike | None,
    upper: ArrayLike | None,
    soft: bool = True,
    *,
    penalty: float | None = None,
    name: str = "velocity_bounds",
) -> VelocityBounds:
    """Bounds on the body velocities ``(u, v, r)`` of the plan (see :class:`VelocityBounds`).

    Parameters
    ----------
    lower, upper : array_like, shape (3,) or None
        The bounds [m/s, m/s, rad/s] (infinite or ``None``: none).
    soft : bool
        With an exact L1 penalty (the default), or hard.
    penalty : float, optional
        The penalty weight of the soft form, per unit of violation in units of (12a); default
        :data:`PENALTY_FACTOR` times the largest eigenvalue of ``Q + P``.
    name : str
        The constraint's name.

    Returns
    -------
    VelocityBounds
        The constraint.
    """
    return VelocityBounds(lower, upper, soft, penalty, name)


def half_plane(
    normal: ArrayLike, offset: float, soft: bool = True, *, penalty: float | None = None, name: str = "half_plane"
) -> HalfPlane:
    """The plan's positions on one side of a line, ``normal . (x, y) <= offset`` (see :class:`HalfPlane`).

    Parameters
    ----------
    normal : array_like, shape (2,)
        The line's normal, pointing to the forbidden side.
    offset : float
        The offset [m] (for a unit normal; scaled with it otherwise).
    soft : bool
        With an exact L1 penalty (the default), or hard.
    penalty : float, optional
        The penalty weight of the soft form, per unit of violation in units of (12a); default
        :data:`PENALTY_FACTOR` times the largest eigenvalue of ``Q + P``.
    name : str
        The constraint's name.

    Returns
    -------
    HalfPlane
        The constraint.
    """
    return HalfPlane(normal, offset, soft, penalty, name)
