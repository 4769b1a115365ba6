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
only remove rows with infinite bounds, which are never built), in arrays
that the backend allocates at setup and refreshes in place. Interior-point
methods gain nothing from a primal warm start: it is ignored.
:meth:`~solvers.timing.BareCalls.bare_call`: ``update`` with the same
arrays and ``solve()``, whose ``DefaultSolution`` it returns.

Settings: the attributes of ``clarabel.DefaultSettings``, checked at
construction by assigning them and creating a solver for a one-variable QP
(Clarabel validates its settings there).
Time limit: ``time_limit`` of a single solve is loaded with
``DefaultSolver.update(settings=...)``.
Extras: the fields of ``DefaultSolver.get_info()`` (``gap_abs``,
``gap_rel``, ``res_primal``, ``res_dual``, ``mu``, ``solve_time``, ...) and
of the solution (``obj_val``, ``obj_val_dual``, ``r_prim``, ``r_dual``).
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._buffers import EntryGather, SideGather
from ._quiet import captured_c_output
from ._stack import RowStack
from .answers import RawResult
from .backend import BackendBase
from .errors import UnsupportedError
from .extras import scalar_fields
from .options import TINY, assign, native_text, rejected
from .qp import QP, Status

__all__ = ["ClarabelBackend"]


class ClarabelBackend(BackendBase):
    """Clarabel.

    ``eps_abs`` maps to ``tol_gap_abs`` and ``tol_feas``, ``eps_rel`` to
    ``tol_gap_rel``, ``max_iter`` to ``max_iter``, ``time_limit`` to
    ``time_limit``.
    """

    name = "clarabel"
    fresh_results = True  # every array is built here from Clarabel's lists
    uses_warm_start = False  # an interior point from its own starting point
    package = "clarabel"
    extra = "clarabel"
    # 1e-10, not Clarabel's 1e-8: near-degenerate constraints make x converge
    # like the square root of the gap, and at 1e-8 x was off by up to 1e-4
    # on random test QPs (1.6e-7 at 1e-10) for about one more iteration.
    default_eps_abs = 1e-10
    default_eps_rel = 1e-10
    default_max_iter = 200
    option_checks = MappingProxyType(
        {
            "tol_gap_abs": "tolerance",
            "tol_feas": "tolerance",
            "tol_gap_rel": "tolerance",
            "max_iter": "iterations",
            "time_limit": "seconds",
        }
    )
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

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return _option_names()

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Create a Clarabel solver for a one-variable QP with ``values``; raise InvalidOptionError if refused."""
        clarabel = importlib.import_module("clarabel")
        settings = clarabel.DefaultSettings()
        assign(settings, values, backend)
        with captured_c_output() as printed:
            try:
                clarabel.DefaultSolver(TINY.P_csc, TINY.q, TINY.A_csc, TINY.u, [clarabel.NonnegativeConeT(1)], settings)
                error: Exception | None = None
            except Exception as exc:
                error = exc
        if error is not None:
            detail = native_text(printed) or f"{type(error).__name__}: {error}"
            raise rejected(backend, f"Clarabel refused them ({detail})")

    @classmethod
    def _no_time_limit(cls) -> float:
        """Clarabel's default ``time_limit`` (its "no limit" value)."""
        return float(importlib.import_module("clarabel").DefaultSettings().time_limit)

    def _check_native_settings(self) -> None:
        self._probe(self._values())

    def _values(self) -> dict[str, Any]:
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
        return values

    def _native_settings(self) -> Any:
        settings = self.module().DefaultSettings()
        assign(settings, self._values(), self.name)
        return settings

    def _apply_time_limit(self, seconds: float | None) -> None:
        settings = self._solver.get_settings()
        if seconds is None:
            seconds = float(self._values().get("time_limit", self._no_time_limit()))
        elif math.isinf(seconds):
            seconds = self._no_time_limit()
        settings.time_limit = seconds
        self._solver.update(settings=settings)

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        clarabel = self.module()
        lb, ub = qp.bounds()
        n, m = qp.n, qp.m
        eq, fixed = qp.eq_rows, qp.fixed_vars
        # The blocks of rows in stacking order: (rows of A or variables, side of the
        # right-hand side, sign); zero cone first, then the nonnegative cone.
        blocks = (
            ("A", np.flatnonzero(eq), "l", 1.0),
            ("I", np.flatnonzero(fixed), "lb", 1.0),
            ("A", np.flatnonzero(np.isfinite(qp.u) & ~eq), "u", 1.0),
            ("A", np.flatnonzero(np.isfinite(qp.l) & ~eq), "l", -1.0),
            ("I", np.flatnonzero(np.isfinite(ub) & ~fixed), "ub", 1.0),
            ("I", np.flatnonzero(np.isfinite(lb) & ~fixed), "lb", -1.0),
        )
        self._stack = RowStack(qp.A_csc(), [(kind, idx, sign) for kind, idx, _, sign in blocks])
        # The numbers in Clarabel's layout, in arrays of this object refreshed in place.
        self._sides = SideGather(n, m)
        self._b = self._sides.vector(*[(side, idx, sign) for _, idx, side, sign in blocks])
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        self._q = np.array(qp.q, dtype=float)
        upper = qp.P_csc_upper()
        self._P = EntryGather.upper(qp.P, upper)
        self._stack.load(qp.A)
        self._A = self._stack.values_into(np.empty(self._stack.indices.size))
        # Each entry of z is the multiplier of one row or bound, with the sign of its block:
        # [y; y_bounds] = bincount(target, sign * z).
        self._target = np.concatenate([idx if kind == "A" else m + idx for kind, idx, _, _ in blocks])
        self._z_sign = np.concatenate([np.full(idx.size, sign) for _, idx, _, sign in blocks])
        self._m = m
        n_zero = blocks[0][1].size + blocks[1][1].size
        n_nonneg = self._stack.shape[0] - n_zero
        cones = []
        if n_zero:
            cones.append(clarabel.ZeroConeT(n_zero))
        if n_nonneg:
            cones.append(clarabel.NonnegativeConeT(n_nonneg))
        self._solver = clarabel.DefaultSolver(
            sp.csc_matrix((self._P.out.copy(), upper.indices.copy(), upper.indptr.copy()), upper.shape),
            self._q.copy(),
            sp.csc_matrix((self._A.copy(), self._stack.indices.copy(), self._stack.indptr.copy()), self._stack.shape),
            self._b.copy(),
            cones,
            self._native_settings(),
        )
        self._updatable = bool(self._solver.is_data_update_allowed())

    def _update(self, qp: QP) -> None:
        if not self._updatable:
            self._setup(qp, None)
            return
        self._P.load(qp.P)
        self._q[...] = qp.q
        self._stack.load(qp.A)
        self._stack.values_into(self._A)
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        self._solver.update(P=self._P.out, q=self._q, A=self._A, b=self._b)

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        return self._solver.solve()  # the DefaultSolution

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        status = str(handle.status)
        return np.array(handle.x, dtype=float), status, status, handle.iterations

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        sol = handle
        z = np.array(sol.z, dtype=float)
        both = np.bincount(self._target, weights=z * self._z_sign, minlength=self._m + qp.n)
        status = str(sol.status)
        extras = scalar_fields(self._solver.get_info())
        extras.update(scalar_fields(sol, _SOLUTION_FIELDS))
        extras["status"] = status
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                np.array(sol.x, dtype=float),
                both[: self._m],
                both[self._m :],
                status,
                status,
                extras["iterations"] if type(extras.get("iterations")) is int else sol.iterations,
                None,
                None,
                extras,
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``DefaultSolver.update(P=, q=, A=, b=)`` and ``DefaultSolver.solve()``; returns the ``DefaultSolution``."""
        if not self._updatable:
            raise UnsupportedError("this Clarabel solver does not allow data updates")
        data = {"P": self._P.out.copy(), "q": self._q.copy(), "A": self._A.copy(), "b": self._b.copy()}
        update, solve = self._solver.update, self._solver.solve

        def bare() -> Any:
            update(**data)
            return solve()

        return bare

    def _reset(self) -> None:
        self._solver = None


#: Scalar fields of Clarabel's solution object reported in the extras.
_SOLUTION_FIELDS = ("obj_val", "obj_val_dual", "r_prim", "r_dual", "solve_time", "iterations")


@functools.cache
def _option_names() -> frozenset[str]:
    """Public data attributes of ``clarabel.DefaultSettings``."""
    settings = importlib.import_module("clarabel").DefaultSettings()
    return frozenset(k for k in dir(settings) if not k.startswith("_") and not callable(getattr(settings, k)))
