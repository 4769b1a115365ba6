"""The outcome of a solve: the solver-neutral :class:`Status` and the :class:`QPSolution`.

Both are exported by :mod:`solvers.qp`, whose docstring gives the sign convention
of the multipliers and the optimality measures.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InvalidArgumentError
from .problem import QP

__all__ = ["QPSolution", "Status"]


class Status(enum.Enum):
    """Solver-neutral outcome of a solve.

    Each backend maps its native codes to these through one table
    (``status_map``); codes missing from the table become :attr:`UNKNOWN`.
    """

    #: Solved to the requested tolerances.
    OPTIMAL = "optimal"
    #: Solved to reduced tolerances only; ``x`` is usually still usable.
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    #: No point satisfies the constraints (certificate found).
    PRIMAL_INFEASIBLE = "primal_infeasible"
    #: The cost is unbounded below (impossible for a positive definite ``P``).
    DUAL_INFEASIBLE = "dual_infeasible"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    #: The solver stopped on numerical trouble, or returned a non-finite ``x``.
    NUMERICAL_ERROR = "numerical_error"
    #: The solver raised an exception (message in ``QPSolution.message``).
    SOLVER_ERROR = "solver_error"
    UNKNOWN = "unknown"

    @property
    def is_optimal(self) -> bool:
        """bool: True only for :attr:`OPTIMAL`."""
        return self is Status.OPTIMAL

    @property
    def is_usable(self) -> bool:
        """bool: True for :attr:`OPTIMAL` and :attr:`OPTIMAL_INACCURATE`."""
        return self in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)


@dataclass(eq=False)
class QPSolution:
    """Outcome of :meth:`solvers.Backend.solve`.

    Attributes
    ----------
    x : ndarray or None
        Primal solution, ``None`` when the solver gave no finite point.
    y : ndarray or None
        Multipliers of the rows of ``A`` (see :mod:`solvers.qp` for signs).
    y_bounds : ndarray or None
        Multipliers of the variable bounds; ``None`` if the QP has no bounds.
    status : Status
        Solver-neutral status.
    iterations : int or None
        Iterations reported by the solver.
    setup_time : float
        Seconds spent setting the solver up or updating its data (for the
        cvxpy backends: cvxpy's compilation time).
    solve_time : float
        Seconds spent in the solver's solve call.
    objective : float or None
        ``qp.objective(x)`` when ``x`` is not ``None``.
    backend : str
        Name of the backend that produced this solution.
    message : str
        Native status text, or the error message for ``SOLVER_ERROR``; a
        malformed native answer adds what was wrong in square brackets.
    wall_time : float
        Total seconds spent in ``solve`` (setup, solve and conversions).
    extras : dict
        The native solver's own details of this solve (its scalar info
        fields: residuals, iteration counts, timings, ...; for the cvxpy
        backends CVXPY's ``solver_stats``). Keys and meanings are the
        solver's; see each backend's docstring. Empty when none are known.
    qp : QP or None
        The problem this solution answers, set by
        :meth:`solvers.BackendBase.solve` (``None`` for solutions built
        elsewhere). :meth:`primal_residual`, :meth:`dual_residual` and
        :meth:`duality_gap` use it unless they are given a QP. It keeps the
        QP alive as long as the solution is.

    Notes
    -----
    Missing values: :meth:`primal_residual` is ``inf`` without ``x`` (no
    point is infinitely infeasible); :meth:`dual_residual` and
    :meth:`duality_gap` are NaN without ``x`` or without the multipliers
    they need. Both fail any ``<= tolerance`` test.
    """

    x: np.ndarray | None = None
    y: np.ndarray | None = None
    y_bounds: np.ndarray | None = None
    status: Status = Status.UNKNOWN
    iterations: int | None = None
    setup_time: float = 0.0
    solve_time: float = 0.0
    objective: float | None = None
    backend: str = ""
    message: str = ""
    wall_time: float = 0.0
    extras: dict[str, Any] = field(default_factory=dict)
    qp: QP | None = field(default=None, repr=False)

    def primal_residual(self, qp: QP | None = None) -> float:
        """Largest violation of the rows and bounds at ``x`` (see :mod:`solvers.qp`).

        Parameters
        ----------
        qp : QP, optional
            The problem; default :attr:`qp`.

        Returns
        -------
        float
            ``qp.primal_residual(x)``, or ``inf`` when there is no ``x``.

        Raises
        ------
        InvalidArgumentError
            If no QP is given or held, or ``x`` does not fit it.
        """
        qp = self._problem(qp)
        if self.x is None:
            return float("inf")
        return qp.primal_residual(self.x)

    def dual_residual(self, qp: QP | None = None) -> float:
        """Infinity norm of ``P x + q + A'y + y_bounds`` (see :mod:`solvers.qp`).

        Parameters
        ----------
        qp : QP, optional
            The problem; default :attr:`qp`.

        Returns
        -------
        float
            The residual, or NaN when ``x`` or a needed multiplier is missing
            (``y``, and ``y_bounds`` if the QP has bounds).

        Raises
        ------
        InvalidArgumentError
            If no QP is given or held, or a vector does not fit it.
        """
        qp = self._problem(qp)
        if not self._has_duals(qp):
            return float("nan")
        return qp.dual_residual(self.x, self.y, self.y_bounds)

    def duality_gap(self, qp: QP | None = None) -> float:
        """Duality gap at ``(x, y, y_bounds)`` (see :mod:`solvers.qp`).

        Parameters
        ----------
        qp : QP, optional
            The problem; default :attr:`qp`.

        Returns
        -------
        float
            The gap (>= 0), or NaN when ``x`` or a needed multiplier is
            missing (``y``, and ``y_bounds`` if the QP has bounds).

        Raises
        ------
        InvalidArgumentError
            If no QP is given or held, or a vector does not fit it.
        """
        qp = self._problem(qp)
        if not self._has_duals(qp):
            return float("nan")
        return qp.duality_gap(self.x, self.y, self.y_bounds)

    def _problem(self, qp: QP | None) -> QP:
        if qp is None:
            qp = self.qp
        if not isinstance(qp, QP):
            if qp is None:
                raise InvalidArgumentError(
                    "this solution holds no QP: pass the QP it answers, e.g. primal_residual(qp)"
                )
            raise InvalidArgumentError(f"qp must be a solvers.QP, got {type(qp).__name__}")
        return qp

    def _has_duals(self, qp: QP) -> bool:
        return self.x is not None and self.y is not None and (self.y_bounds is not None or not qp.has_bounds)
