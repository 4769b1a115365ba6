"""Backends that go through `CVXPY <https://www.cvxpy.org>`_ (``cvxpy-<solver>``).

One :class:`cvxpy.Problem` is built per QP structure, with
:class:`cvxpy.Parameter` objects for every number, and cached. It is
DPP-compliant (checked with ``problem.is_dpp()``), so CVXPY canonicalizes it
once; each later call only assigns the parameter values and calls
``problem.solve(solver=..., warm_start=True)``, which reuses the
canonicalization and lets the solver warm-start.

Formulation: ``quad_form(x, P)`` with a parameter ``P`` is not DPP, so the
cost is written ``0.5 * sum_squares(F @ x) + q @ x`` with ``P = F'F`` (``F``
from a Cholesky factorization, or from ``numpy.linalg.eigh`` with tiny
negative eigenvalues clipped when ``P`` is only semidefinite). Constraints
are built only for finite sides: ``A_eq x == l``, ``A_u x <= u``,
``A_l x >= l``, ``x[i] == lb[i]`` for fixed variables, ``x[i] <= ub[i]``,
``x[i] >= lb[i]``. Parameters are dense (CVXPY 1.9's sparse parameters warn
on every solve).

Timing: ``setup_time`` is CVXPY's ``compilation_time`` (parameter
propagation into the cached canonical form), ``solve_time`` the solver's own
time (``solver_stats.solve_time``, or the remaining wall time when the
solver does not report it), ``wall_time`` the whole call.

Not offered: ``cvxpy-highs`` (on the reformulated problem HiGHS 1.16's QP
solver ended about 1 solve in 200 with "QP solver claims optimality, but
with ... primal infeasibilities" on QPs that the native ``highs`` backend
solved) and ``cvxpy-proxqp`` (CVXPY 1.9.3's warm-start path for PROXQP
calls ``update`` with an invalid keyword, and without warm start ProxQP
reported a feasible random QP as primal infeasible).
"""

from __future__ import annotations

import time
from abc import abstractmethod
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from .base import BackendBase, RawResult
from .qp import QP, Status

__all__ = [
    "CvxpyBackend",
    "CvxpyClarabelBackend",
    "CvxpyDAQPBackend",
    "CvxpyOSQPBackend",
    "CvxpyPIQPBackend",
]

_STATUS = MappingProxyType(
    {
        "optimal": Status.OPTIMAL,
        "optimal_inaccurate": Status.OPTIMAL_INACCURATE,
        "infeasible": Status.PRIMAL_INFEASIBLE,
        "infeasible_inaccurate": Status.PRIMAL_INFEASIBLE,
        "unbounded": Status.DUAL_INFEASIBLE,
        "unbounded_inaccurate": Status.DUAL_INFEASIBLE,
        # CVXPY does not say which limit (iterations or time) was hit.
        "user_limit": Status.MAX_ITERATIONS,
        "solver_error": Status.SOLVER_ERROR,
    }
)


def cost_factor(P: np.ndarray) -> np.ndarray:
    """A square ``F`` with ``F.T @ F == P`` for a symmetric PSD ``P``.

    Cholesky when ``P`` is positive definite, otherwise an eigendecomposition
    with negative eigenvalues (rounding errors of a PSD matrix) set to zero.
    """
    try:
        return np.linalg.cholesky(P).T
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(P)
        return np.sqrt(np.clip(w, 0.0, None))[:, None] * V.T


class CvxpyBackend(BackendBase):
    """Base of the ``cvxpy-<solver>`` backends (see the module docstring)."""

    package = "cvxpy"
    extra = "cvxpy"
    status_map = _STATUS
    #: CVXPY's name of the solver.
    solver: ClassVar[str]

    @abstractmethod
    def _solver_options(self) -> dict[str, Any]:
        """Keyword arguments for ``problem.solve`` (tolerances, limits)."""

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        cp = self.module()
        n = qp.n
        lb, ub = qp.bounds()
        eq, fixed = qp.eq_rows, qp.fixed_vars
        self._sel = {
            "A_eq": np.flatnonzero(eq),
            "A_u": np.flatnonzero(np.isfinite(qp.u) & ~eq),
            "A_l": np.flatnonzero(np.isfinite(qp.l) & ~eq),
            "x_eq": np.flatnonzero(fixed),
            "x_u": np.flatnonzero(np.isfinite(ub) & ~fixed),
            "x_l": np.flatnonzero(np.isfinite(lb) & ~fixed),
        }
        x = cp.Variable(n, name="x")
        self._F = cp.Parameter((n, n), name="F")
        self._q = cp.Parameter(n, name="q")
        self._mats: dict[str, Any] = {}
        self._rhs: dict[str, Any] = {}
        self._cons: dict[str, Any] = {}
        for key, idx in self._sel.items():
            if idx.size == 0:
                continue
            rhs = self._rhs[key] = cp.Parameter(idx.size, name=f"{key}_rhs")
            if key.startswith("A"):
                mat = self._mats[key] = cp.Parameter((idx.size, n), name=key)
                expr = mat @ x
            else:
                expr = x[idx]
            if key.endswith("eq"):
                self._cons[key] = expr == rhs
            elif key.endswith("u"):
                self._cons[key] = expr <= rhs
            else:
                self._cons[key] = expr >= rhs
        objective = cp.Minimize(0.5 * cp.sum_squares(self._F @ x) + self._q @ x)
        problem = cp.Problem(objective, list(self._cons.values()))
        if not problem.is_dpp():  # pragma: no cover - guards the formulation above
            raise RuntimeError("internal error: the cvxpy formulation is not DPP")
        self._x, self._problem = x, problem
        self._update(qp)

    def _update(self, qp: QP) -> None:
        lb, ub = qp.bounds()
        self._F.value = cost_factor(qp.P_dense())
        self._q.value = qp.q
        A = qp.A_dense()
        sources = {"A_eq": qp.l, "A_u": qp.u, "A_l": qp.l, "x_eq": lb, "x_u": ub, "x_l": lb}
        for key, rhs in self._rhs.items():
            idx = self._sel[key]
            rhs.value = sources[key][idx]
            if key in self._mats:
                self._mats[key].value = A[idx]

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        problem = self._problem
        if warm_start is not None:
            self._x.value = warm_start
        start = time.perf_counter()
        problem.solve(
            solver=self.solver,
            warm_start=True,
            verbose=self.verbose,
            **self._solver_options(),
        )
        wall = time.perf_counter() - start
        stats = problem.solver_stats
        setup = float(problem.compilation_time or 0.0)
        solve = stats.solve_time if stats is not None and stats.solve_time is not None else wall - setup
        y, y_bounds = self._duals(qp)
        return RawResult(
            x=self._x.value,
            y=y,
            y_bounds=y_bounds,
            code=problem.status,
            message=f"{problem.status} ({self.solver})",
            iterations=None if stats is None else stats.num_iters,
            setup_time=setup,
            solve_time=float(solve),
        )

    def _duals(self, qp: QP) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Row and bound multipliers in the sign convention of :mod:`solvers.qp`.

        CVXPY's duals are >= 0 for ``<=`` and ``>=`` constraints and follow
        ``+A'y`` for equalities, so lower sides flip sign.
        """
        y, y_bounds = np.zeros(qp.m), np.zeros(qp.n)
        for key, con in self._cons.items():
            if con.dual_value is None:
                return None, None
            dual = np.asarray(con.dual_value, dtype=float).reshape(-1)
            if not np.all(np.isfinite(dual)):
                return None, None
            target = y if key.startswith("A") else y_bounds
            target[self._sel[key]] += -dual if key.endswith("_l") else dual
        return y, y_bounds

    def _reset(self) -> None:
        self._problem = None


class CvxpyClarabelBackend(CvxpyBackend):
    """Clarabel through CVXPY (tolerances as in :mod:`solvers.clarabel_`)."""

    name = "cvxpy-clarabel"
    solver = "CLARABEL"
    extra_requirements = (("clarabel", "clarabel"),)
    default_eps_abs = 1e-10
    default_eps_rel = 1e-10
    default_max_iter = 200

    def _solver_options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {
            "tol_gap_abs": self.eps_abs,
            "tol_feas": self.eps_abs,
            "tol_gap_rel": self.eps_rel,
            "max_iter": self.max_iter,
        }
        if self.time_limit is not None:
            opts["time_limit"] = self.time_limit
        return opts | self.settings


class CvxpyOSQPBackend(CvxpyBackend):
    """OSQP through CVXPY, with polishing (tolerances as in :mod:`solvers.osqp_`)."""

    name = "cvxpy-osqp"
    solver = "OSQP"
    extra_requirements = (("osqp", "osqp"),)
    default_eps_abs = 1e-7
    default_eps_rel = 1e-7
    default_max_iter = 20000

    def _solver_options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "max_iter": self.max_iter,
            "polishing": True,
        }
        if self.time_limit is not None:
            opts["time_limit"] = self.time_limit
        return opts | self.settings


class CvxpyPIQPBackend(CvxpyBackend):
    """PIQP through CVXPY (tolerances as in :mod:`solvers.piqp_`)."""

    name = "cvxpy-piqp"
    solver = "PIQP"
    extra_requirements = (("piqp", "piqp"),)
    default_eps_abs = 1e-10
    default_eps_rel = 1e-10
    default_max_iter = 250
    supports_time_limit = False

    def _solver_options(self) -> dict[str, Any]:
        return {
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "eps_duality_gap_abs": self.eps_abs,
            "eps_duality_gap_rel": self.eps_rel,
            "max_iter": self.max_iter,
        } | self.settings


class CvxpyDAQPBackend(CvxpyBackend):
    """DAQP through CVXPY (``eps_abs`` is ``primal_tol``, as in :mod:`solvers.daqp_`)."""

    name = "cvxpy-daqp"
    solver = "DAQP"
    extra_requirements = (("daqp", "daqp"),)
    default_eps_abs = 1e-9
    default_eps_rel = 0.0
    default_max_iter = 10000

    def _solver_options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {"primal_tol": self.eps_abs, "iter_limit": self.max_iter}
        if self.time_limit is not None:
            opts["time_limit"] = self.time_limit
        return opts | self.settings
