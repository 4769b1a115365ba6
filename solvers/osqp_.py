"""Backend for `OSQP <https://osqp.org>`_ 1.x (ADMM, sparse).

OSQP solves ``min 0.5 x'Px + q'x  s.t.  l <= Ax <= u``; the variable bounds
of the QP become identity rows appended below ``A`` (only for the variables
with a finite bound). ``P`` is passed as its upper triangle.

Update path: ``OSQP.update(Px=, Ax=, q=, l=, u=)`` on the existing solver
(OSQP refactors the KKT matrix only when ``Px``/``Ax`` change).
Warm start: OSQP starts each solve from its previous primal-dual iterate
(``warm_starting=True``); a caller's ``warm_start`` replaces the primal part.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from ._quiet import quiet_c_stdout
from ._stack import RowStack
from .base import BackendBase, RawResult
from .qp import QP, Status

__all__ = ["OSQPBackend"]


class OSQPBackend(BackendBase):
    """OSQP with polishing.

    ``eps_abs``/``eps_rel`` map to OSQP's ``eps_abs``/``eps_rel``,
    ``max_iter`` to ``max_iter`` and ``time_limit`` to ``time_limit``.
    Solution polishing (``polishing=True``) is on: after ADMM converges OSQP
    guesses the active set and solves the reduced KKT system, which usually
    gives an active-set-accurate solution.
    """

    name = "osqp"
    package = "osqp"
    extra = "osqp"
    default_eps_abs = 1e-7
    default_eps_rel = 1e-7
    default_max_iter = 20000
    # Keyed by the names of osqp.SolverStatus, so that no import is needed here.
    status_map = MappingProxyType(
        {
            "OSQP_SOLVED": Status.OPTIMAL,
            "OSQP_SOLVED_INACCURATE": Status.OPTIMAL_INACCURATE,
            "OSQP_PRIMAL_INFEASIBLE": Status.PRIMAL_INFEASIBLE,
            "OSQP_PRIMAL_INFEASIBLE_INACCURATE": Status.PRIMAL_INFEASIBLE,
            "OSQP_DUAL_INFEASIBLE": Status.DUAL_INFEASIBLE,
            "OSQP_DUAL_INFEASIBLE_INACCURATE": Status.DUAL_INFEASIBLE,
            "OSQP_MAX_ITER_REACHED": Status.MAX_ITERATIONS,
            "OSQP_TIME_LIMIT_REACHED": Status.TIME_LIMIT,
            "OSQP_NON_CVX": Status.NUMERICAL_ERROR,
            "OSQP_SIGINT": Status.SOLVER_ERROR,
            "OSQP_UNSOLVED": Status.SOLVER_ERROR,
        }
    )

    def _native_settings(self) -> dict[str, Any]:
        settings: dict[str, Any] = {
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "max_iter": self.max_iter,
            "polishing": True,
            "warm_starting": True,
            "verbose": self.verbose,
        }
        if self.time_limit is not None:
            settings["time_limit"] = self.time_limit
        settings.update(self.settings)
        return settings

    def _rows(self, qp: QP) -> tuple[np.ndarray, np.ndarray]:
        lb, ub = qp.bounds()
        l = np.concatenate((qp.l, lb[self._bounded]))
        u = np.concatenate((qp.u, ub[self._bounded]))
        return l, u

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        osqp = self.module()
        lb, ub = qp.bounds()
        self._bounded = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
        self._stack = RowStack(qp.A_csc(), [("A", np.arange(qp.m), 1.0), ("I", self._bounded, 1.0)])
        l, u = self._rows(qp)
        solver = osqp.OSQP()
        # OSQP keeps the matrix objects given to setup and later assigns their
        # .data on update: hand it a copy, never the QP's cached matrix.
        solver.setup(
            qp.P_csc_upper().copy(),
            qp.q,
            self._stack.matrix(qp.A_data()),
            l,
            u,
            **self._native_settings(),
        )
        self._solver = solver
        self._status_names = {int(s): s.name for s in osqp.SolverStatus}

    def _update(self, qp: QP) -> None:
        l, u = self._rows(qp)
        self._solver.update(
            q=qp.q,
            l=l,
            u=u,
            Px=qp.P_upper_data(),
            Ax=self._stack.values(qp.A_data()),
        )

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        if warm_start is not None:
            self._solver.warm_start(x=warm_start)
        if self.verbose:
            res = self._solver.solve(raise_error=False)
        else:
            with quiet_c_stdout():
                res = self._solver.solve(raise_error=False)
        info = res.info
        y = np.asarray(res.y, dtype=float)
        y_bounds = np.zeros(qp.n)
        y_bounds[self._bounded] = y[qp.m :]
        return RawResult(
            x=res.x,
            y=y[: qp.m],
            y_bounds=y_bounds,
            code=self._status_names.get(int(info.status_val)),
            message=str(info.status),
            iterations=int(info.iter),
        )

    def _reset(self) -> None:
        self._solver = None
