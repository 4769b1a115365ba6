"""Backend for `Clarabel <https://clarabel.org>`_ 0.11 (interior point, sparse).

Clarabel solves ``min 0.5 x'Px + q'x  s.t.  Ax + s = b, s in K``. The QP's
rows are stacked as

* zero cone: ``A[eq] x = l[eq]`` and ``x[fixed] = lb[fixed]``;
* nonnegative cone: ``A[u finite] x <= u``, ``-A[l finite] x <= -l``,
  ``x <= ub`` (finite entries), ``-x <= -lb`` (finite entries),

so infinite sides never reach the solver. ``P`` is passed as its upper
triangle.

Update path: ``DefaultSolver.update(P=, q=, A=, b=)`` with the new nonzero
values (presolve is disabled so that Clarabel allows data updates; it would
only remove rows with infinite bounds, which are never built). Interior-point
methods gain nothing from a primal warm start: it is ignored.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from ._stack import RowStack
from .base import BackendBase, RawResult
from .qp import QP, Status

__all__ = ["ClarabelBackend"]


class ClarabelBackend(BackendBase):
    """Clarabel.

    ``eps_abs`` maps to ``tol_gap_abs`` and ``tol_feas``, ``eps_rel`` to
    ``tol_gap_rel``, ``max_iter`` to ``max_iter``, ``time_limit`` to
    ``time_limit``.
    """

    name = "clarabel"
    package = "clarabel"
    extra = "clarabel"
    # 1e-10, not Clarabel's 1e-8: near-degenerate constraints make x converge
    # like the square root of the gap, and at 1e-8 x was off by up to 1e-4
    # on random test QPs (1.6e-7 at 1e-10) for about one more iteration.
    default_eps_abs = 1e-10
    default_eps_rel = 1e-10
    default_max_iter = 200
    # Keyed by str(clarabel.SolverStatus).
    status_map = MappingProxyType(
        {
            "Solved": Status.OPTIMAL,
            "AlmostSolved": Status.OPTIMAL_INACCURATE,
            "PrimalInfeasible": Status.PRIMAL_INFEASIBLE,
            "AlmostPrimalInfeasible": Status.PRIMAL_INFEASIBLE,
            "DualInfeasible": Status.DUAL_INFEASIBLE,
            "AlmostDualInfeasible": Status.DUAL_INFEASIBLE,
            "MaxIterations": Status.MAX_ITERATIONS,
            "MaxTime": Status.TIME_LIMIT,
            "NumericalError": Status.NUMERICAL_ERROR,
            "InsufficientProgress": Status.NUMERICAL_ERROR,
            "CallbackTerminated": Status.SOLVER_ERROR,
            "Unsolved": Status.SOLVER_ERROR,
        }
    )

    def _native_settings(self) -> Any:
        clarabel = self.module()
        settings = clarabel.DefaultSettings()
        values: dict[str, Any] = {
            "verbose": self.verbose,
            "max_iter": self.max_iter,
            "tol_gap_abs": self.eps_abs,
            "tol_feas": self.eps_abs,
            "tol_gap_rel": self.eps_rel,
            "presolve_enable": False,
            "input_sparse_dropzeros": False,
        }
        if self.time_limit is not None:
            values["time_limit"] = self.time_limit
        values.update(self.settings)
        for key, value in values.items():
            if not hasattr(settings, key):
                raise ValueError(f"unknown Clarabel setting {key!r}")
            setattr(settings, key, value)
        return settings

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        clarabel = self.module()
        lb, ub = qp.bounds()
        eq, fixed = qp.eq_rows, qp.fixed_vars
        # (block, which rhs) in stacking order; the signs of the rhs match the blocks.
        self._rows_eq = np.flatnonzero(eq)
        self._fixed = np.flatnonzero(fixed)
        self._rows_u = np.flatnonzero(np.isfinite(qp.u) & ~eq)
        self._rows_l = np.flatnonzero(np.isfinite(qp.l) & ~eq)
        self._vars_u = np.flatnonzero(np.isfinite(ub) & ~fixed)
        self._vars_l = np.flatnonzero(np.isfinite(lb) & ~fixed)
        self._stack = RowStack(
            qp.A_csc(),
            [
                ("A", self._rows_eq, 1.0),
                ("I", self._fixed, 1.0),
                ("A", self._rows_u, 1.0),
                ("A", self._rows_l, -1.0),
                ("I", self._vars_u, 1.0),
                ("I", self._vars_l, -1.0),
            ],
        )
        n_zero = self._rows_eq.size + self._fixed.size
        n_nonneg = self._stack.shape[0] - n_zero
        cones = []
        if n_zero:
            cones.append(clarabel.ZeroConeT(n_zero))
        if n_nonneg:
            cones.append(clarabel.NonnegativeConeT(n_nonneg))
        self._solver = clarabel.DefaultSolver(
            qp.P_csc_upper(),
            qp.q,
            self._stack.matrix(qp.A_data()),
            self._rhs(qp),
            cones,
            self._native_settings(),
        )
        self._updatable = bool(self._solver.is_data_update_allowed())

    def _rhs(self, qp: QP) -> np.ndarray:
        lb, ub = qp.bounds()
        return np.concatenate(
            (
                qp.l[self._rows_eq],
                lb[self._fixed],
                qp.u[self._rows_u],
                -qp.l[self._rows_l],
                ub[self._vars_u],
                -lb[self._vars_l],
            )
        )

    def _update(self, qp: QP) -> None:
        if not self._updatable:
            self._setup(qp, None)
            return
        self._solver.update(
            P=qp.P_upper_data(),
            q=qp.q,
            A=self._stack.values(qp.A_data()),
            b=self._rhs(qp),
        )

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        sol = self._solver.solve()
        z = np.asarray(sol.z, dtype=float)
        parts = np.split(
            z,
            np.cumsum([self._rows_eq.size, self._fixed.size, self._rows_u.size, self._rows_l.size, self._vars_u.size]),
        )
        z_eq, z_fixed, z_u, z_l, z_vu, z_vl = parts
        y = np.zeros(qp.m)
        y[self._rows_eq] = z_eq
        y[self._rows_u] += z_u
        y[self._rows_l] -= z_l
        y_bounds = np.zeros(qp.n)
        y_bounds[self._fixed] = z_fixed
        y_bounds[self._vars_u] += z_vu
        y_bounds[self._vars_l] -= z_vl
        status = str(sol.status)
        return RawResult(
            x=np.asarray(sol.x, dtype=float),
            y=y,
            y_bounds=y_bounds,
            code=status,
            message=status,
            iterations=int(sol.iterations),
        )

    def _reset(self) -> None:
        self._solver = None
