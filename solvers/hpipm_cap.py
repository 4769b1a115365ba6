"""The time limit HPIPM lacks, as a cap on its interior point's iterations, and the retry of a failed robust run.

:class:`IterationCap` is a mixin of :class:`~solvers.hpipm_.HPIPMBackend`: the cap on
``iter_max`` from the time left and the time of one iteration, the status of an interior point
stopped by it, and the second run, with ``"balance"``'s settings, of a failed ``"robust"`` one.
"""

from __future__ import annotations

import math
import time
from typing import Any

__all__ = ["TIMED_OUT", "IterationCap"]

#: The status of an interior point stopped by the time limit (not HPIPM's: its own is MAX_ITER).
TIMED_OUT = -1
#: HPIPM's residuals at exit and the tolerances they meet at convergence.
_RESIDUAL_TOLERANCES = (
    ("res_stat", "tol_stat"),
    ("res_eq", "tol_eq"),
    ("res_ineq", "tol_ineq"),
    ("res_comp", "tol_comp"),
)


class IterationCap:
    """The backend's state this mixin reads: its problem, ``iter_max`` and the cap loaded, the time of one iteration."""

    _problem: Any
    _iter_max: int
    _loaded_cap: int
    _per_iteration: float
    _tolerances: dict[str, Any]
    _retry: tuple[str, dict[str, Any]] | None
    _call_time_limit: float | None
    time_limit: float | None

    def _capped(self) -> int:
        """The status of an interior point stopped at the time limit's cap: SUCCESS if its last iterate converged.

        HPIPM reports MAX_ITER whenever it made ``iter_max`` iterations, also when the last one
        met the tolerances; its residuals at exit (every mode but ``"speed_abs"`` computes them)
        say which.
        """
        residuals = self._problem.residuals()
        tolerances = self._tolerances
        met = all(residuals[r] <= tolerances[t] for r, t in _RESIDUAL_TOLERANCES) and tolerances["comp_res_exit"]
        return 0 if met else TIMED_OUT

    def _retried(self, tic: float) -> tuple[int, int]:
        """The interior point again with HPIPM's ``"balance"`` settings (robust's failed), then robust's restored.

        The settings of ``"balance"`` (its ``mu0``, its iterative refinement), then the backend's
        (tolerances, ``iter_max``), are loaded into the IPM argument; the factorization stays the
        workspace's, robust's LQ one (HPIPM copies it into the workspace when it creates it), so
        this is not a fresh ``"balance"`` solve. The call's time limit caps the second run as the first.
        """
        problem = self._problem
        mode, values = self._retry  # type: ignore[misc]
        problem.set_mode("balance", values)
        self._loaded_cap = self._iter_max
        try:
            cap = self._iteration_cap(tic)
            status, iterations = problem.solve()
            if status == 1 and cap < self._iter_max:
                status = self._capped()
            return status, iterations
        finally:
            problem.set_mode(mode, values)
            self._loaded_cap = self._iter_max

    def _iteration_cap(self, tic: float) -> int:
        """The interior point's iterations within the call's time limit (at least one), loaded as ``iter_max``.

        The time limit left after ``tic`` (the start of the solve) over the time of an iteration
        (the last interior point's, or before any, the guess's one factorization), at least one
        and at most the configured ``iter_max``; without a time limit, or before any time was
        measured, that ``iter_max``. An iteration takes about the same time at every iterate
        (one factorization of the same size), so the solve ends within about one iteration of
        the limit; the one iteration run when none fits measures the time of one again, so an
        inflated measurement (a preemption, a first call loading compiled code) does not stay.
        """
        limit = self._call_time_limit if self._call_time_limit is not None else self.time_limit
        cap = self._iter_max
        if limit is not None and math.isfinite(limit) and self._per_iteration > 0.0:
            left = limit - (time.perf_counter() - tic)
            cap = max(1, min(cap, int(left / self._per_iteration)))
        if cap != self._loaded_cap:
            self._problem.set_argument("iter_max", cap)
            self._loaded_cap = cap
        return cap
