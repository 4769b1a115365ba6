"""Backend for `HiGHS <https://highs.dev>`_ 1.16 through highspy (active-set QP solver).

HiGHS solves ``min 0.5 x'Qx + c'x  s.t.  L <= Ax <= U,  l <= x <= u``,
the same form as the QP, so rows and bounds pass through unchanged. The
Hessian is passed as its lower triangle, column-wise
(``HessianFormat.kTriangular``).

Update path: the model stays in the ``highspy.Highs`` object;
``changeColsCost``, ``changeColsBounds`` and ``changeRowsBounds`` load the
new vectors (arrays of the backend refreshed in place), ``changeCoeff`` the
entries of ``A`` that changed and ``passHessian`` a changed ``P``. HiGHS
then re-solves starting from its previous solution. A caller's
``warm_start`` is ignored. :meth:`~solvers.timing.BareCalls.bare_call`: the
three vector calls and ``run()``, whose status it returns, with the same
comparison of the matrices (nothing to change while one QP is solved over
and over).

Settings: HiGHS options. HiGHS has no call that lists all of them:
:meth:`HiGHSBackend.option_names` gives those that ``Highs.writeOptions``
documents plus the attributes of ``Highs.getOptions()``; any other name is
accepted if ``Highs.getOptionType`` knows it (HiGHS's advanced options). At
construction every option is set on a fresh ``Highs`` object with
``setOptionValue``, which checks types and ranges; a rejection quotes the
documented type and range.
Time limit: ``time_limit`` of a single solve is loaded with
``setOptionValue("time_limit", ...)``.
Extras: the fields of ``Highs.getInfo()`` (``qp_iteration_count``,
``max_primal_infeasibility``, ``max_dual_infeasibility``,
``objective_function_value``, ...) and ``run_time`` (``Highs.getRunTime()``).

Known limitations: HiGHS 1.16's active-set QP solver occasionally (2 of
105 random small QPs in this package's tests) stops with "QP solver claims
optimality, but with ... primal infeasibilities" and the model status
``kSolveError``, reported here as ``NUMERICAL_ERROR`` (a long-standing
upstream problem, see ERGO-Code/HiGHS#768). HiGHS prints a banner to stdout
the first time a ``Highs`` object is created in a process, whatever
``verbose`` is.
"""

from __future__ import annotations

import functools
import importlib
import math
import os
import re
import tempfile
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._buffers import EntryGather, SideGather, csc_values_into
from ._quiet import captured_c_output, quiet_c_stdout
from .answers import RawResult
from .backend import BackendBase
from .errors import NativeSolverError
from .extras import scalar_fields
from .options import rejected
from .qp import QP, Status

__all__ = ["HiGHSBackend"]


class HiGHSBackend(BackendBase):
    """HiGHS.

    ``eps_abs`` maps to ``primal_feasibility_tolerance`` and
    ``dual_feasibility_tolerance`` (HiGHS accepts values down to 1e-10)
    and, up to HiGHS's default 1e-7, to ``qp_regularization_value``;
    ``eps_rel`` is not used; ``max_iter`` maps to ``qp_iteration_limit`` and
    ``time_limit`` to ``time_limit``. An answer HiGHS calls optimal is checked
    against ``eps_abs`` both as the absolute and as the relative tolerance
    (HiGHS measures its tolerances on its scaled problem; see
    :mod:`solvers.accuracy`).
    """

    name = "highs"
    fresh_results = True  # every array is built here from HiGHS's lists
    verifies_optimal = True  # see solvers.accuracy
    package = "highspy"
    extra = "highs"
    default_eps_abs = 1e-9
    default_eps_rel = 0.0
    default_max_iter = 100000
    option_checks = MappingProxyType(
        {
            "primal_feasibility_tolerance": "tolerance",
            "dual_feasibility_tolerance": "tolerance",
            "qp_iteration_limit": "iterations",
            "time_limit": "seconds",
        }
    )
    # Keyed by the names of highspy.HighsModelStatus.
    status_map = MappingProxyType(
        {
            "kOptimal": Status.OPTIMAL,
            "kInfeasible": Status.PRIMAL_INFEASIBLE,
            "kUnbounded": Status.DUAL_INFEASIBLE,
            # For a convex QP with a PSD Hessian HiGHS says this when
            # presolve finds no feasible point but cannot rule out unboundedness.
            "kUnboundedOrInfeasible": Status.PRIMAL_INFEASIBLE,
            "kIterationLimit": Status.MAX_ITERATIONS,
            "kTimeLimit": Status.TIME_LIMIT,
            # "QP solver claims optimality, but with ... primal infeasibilities".
            "kSolveError": Status.NUMERICAL_ERROR,
            "kLoadError": Status.SOLVER_ERROR,
            "kModelError": Status.SOLVER_ERROR,
            "kPresolveError": Status.SOLVER_ERROR,
            "kPostsolveError": Status.SOLVER_ERROR,
            "kMemoryLimit": Status.SOLVER_ERROR,
            "kInterrupt": Status.SOLVER_ERROR,
            "kHighsInterrupt": Status.SOLVER_ERROR,
            "kNotset": Status.UNKNOWN,
            "kUnknown": Status.UNKNOWN,
        }
    )

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return frozenset(_documented_options())

    @classmethod
    def _is_native_option(cls, name: str) -> bool:
        if name in _documented_options():
            return True
        highspy = importlib.import_module("highspy")
        status, _ = _new_highs(highspy).getOptionType(name)
        return bool(status == highspy.HighsStatus.kOk)

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Set every option on a fresh ``Highs`` object; raise InvalidOptionError for a rejected one."""
        highspy = importlib.import_module("highspy")
        solver = _new_highs(highspy)
        for key, value in values.items():
            with captured_c_output():
                try:
                    accepted = solver.setOptionValue(key, value) == highspy.HighsStatus.kOk
                except Exception:
                    accepted = False
            if not accepted:
                documented = _documented_options().get(key)
                detail = f" (HiGHS documents: {documented})" if documented else ""
                raise rejected(backend, f"HiGHS rejects the value {value!r}{detail}", key)

    def _check_native_settings(self) -> None:
        self._probe(self._options())

    def _accuracy(self) -> tuple[float, float]:
        eps = max(self.eps_abs, 1e-10)
        return eps, eps

    def _options(self) -> dict[str, Any]:
        eps = max(self.eps_abs, 1e-10)
        values: dict[str, Any] = {
            "output_flag": self.verbose,
            "primal_feasibility_tolerance": eps,
            "dual_feasibility_tolerance": eps,
            # HiGHS regularizes the Hessian by 1e-7 by default, which leaves stationarity
            # errors of that size (x off by up to 2e-7 relative at a tolerance of 1e-9)
            "qp_regularization_value": min(eps, 1e-7),
            "qp_iteration_limit": self.max_iter,
        }
        if self.time_limit is not None:
            values["time_limit"] = self.time_limit
        values.update(self.settings)
        return values

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        highspy = self.module()
        self._highspy = highspy
        if self.verbose:
            solver = highspy.Highs()
        else:  # its constructor prints a banner once per process, whatever output_flag says
            with quiet_c_stdout():
                solver = highspy.Highs()
        for key, value in self._options().items():
            if solver.setOptionValue(key, value) != highspy.HighsStatus.kOk:
                raise NativeSolverError(f"HiGHS rejected the option {key}={value!r}")
        model = highspy.HighsModel()
        lp = model.lp_
        n, m = qp.n, qp.m
        lb, ub = qp.bounds()
        A = qp.A_csc()
        lp.num_col_, lp.num_row_ = n, m
        lp.col_cost_, lp.col_lower_, lp.col_upper_ = qp.q, lb, ub
        lp.row_lower_, lp.row_upper_ = qp.l, qp.u
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = m, n
        lp.a_matrix_.start_, lp.a_matrix_.index_ = A.indptr, A.indices
        lp.a_matrix_.value_ = A.data
        lower = _lower(qp)
        hessian = model.hessian_
        hessian.dim_ = n
        hessian.format_ = highspy.HessianFormat.kTriangular
        hessian.start_, hessian.index_, hessian.value_ = lower.indptr, lower.indices, lower.data
        status = solver.passModel(model)
        if status == highspy.HighsStatus.kError:
            raise NativeSolverError("HiGHS rejected the model (passModel returned kError)")
        self._solver = solver
        self._configured_time_limit = float(self._options().get("time_limit", math.inf))
        # The numbers in HiGHS's layout, in arrays of this object refreshed in place.
        self._q = np.array(qp.q, dtype=float)
        self._sides = SideGather(n, m)
        every_col, every_row = np.arange(n), np.arange(m)
        self._lb = self._sides.vector(("lb", every_col, 1.0))
        self._ub = self._sides.vector(("ub", every_col, 1.0))
        self._l = self._sides.vector(("l", every_row, 1.0))
        self._u = self._sides.vector(("u", every_row, 1.0))
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        self._A_next = np.empty(A.nnz)
        self._P = EntryGather.lower(qp.P, lower)
        self._loaded: Any = _Loaded(highspy, solver, A, lower)

    def _apply_time_limit(self, seconds: float | None) -> None:
        value = self._configured_time_limit if seconds is None else seconds
        self._check(self._solver.setOptionValue("time_limit", value), "setOptionValue('time_limit')")

    def _check(self, status: Any, what: str) -> None:
        _check(self._highspy, status, what)

    def _update(self, qp: QP) -> None:
        self._q[...] = qp.q
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        loaded = self._loaded
        loaded.vectors(self._q, self._lb, self._ub, self._l, self._u)
        loaded.matrices(csc_values_into(qp.A, self._A_next), self._P.load(qp.P))

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        self._solver.run()
        return None  # the answer is in the solver

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        solver = self._solver
        status = solver.getModelStatus()
        sol = solver.getSolution()
        x = np.array(sol.col_value, dtype=float) if sol.value_valid else None
        return x, status.name, solver.modelStatusToString(status), solver.getInfo().qp_iteration_count

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        solver = self._solver
        status = solver.getModelStatus()
        sol = solver.getSolution()
        x: np.ndarray | None = np.array(sol.col_value, dtype=float) if sol.value_valid else None
        y: np.ndarray | None = None
        y_bounds: np.ndarray | None = None
        if sol.dual_valid:
            # HiGHS: Qx + c - A'row_dual - col_dual = 0; the convention here is +.
            y = -np.array(sol.row_dual, dtype=float)
            y_bounds = -np.array(sol.col_dual, dtype=float)
        info = solver.getInfo()
        extras = scalar_fields(info)
        extras["run_time"] = float(solver.getRunTime())
        iterations = extras.get("qp_iteration_count")
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                x,
                y,
                y_bounds,
                status.name,
                solver.modelStatusToString(status),
                iterations if type(iterations) is int else info.qp_iteration_count,
                None,
                None,
                extras,
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``changeColsCost``, ``changeColsBounds``, ``changeRowsBounds`` and ``run()``; returns ``run()``'s status.

        ``A`` and the Hessian are brought to the values of ``qp`` as
        :meth:`solve` does (``changeCoeff`` for the entries that differ from
        those loaded, ``passHessian`` if ``P`` differs): nothing to do while
        only this QP is solved.
        """
        q, lb, ub, l, u = (a.copy() for a in (self._q, self._lb, self._ub, self._l, self._u))
        loaded = self._loaded
        A_values, P_values = loaded.A.copy(), loaded.P.copy()
        vectors, matrices, run = loaded.vectors, loaded.matrices, loaded.solver.run

        def bare() -> Any:
            vectors(q, lb, ub, l, u)
            matrices(A_values, P_values)
            return run()

        return bare

    def _reset(self) -> None:
        self._solver = None
        self._loaded = None


class _Loaded:
    """A ``highspy.Highs`` set up for one structure, and the matrix values loaded in it.

    HiGHS has no call that replaces the values of ``A``: :meth:`matrices`
    changes the entries that differ from those loaded (``changeCoeff``) and
    passes the Hessian again if it differs.
    """

    def __init__(self, highspy: Any, solver: Any, A: sp.csc_matrix, lower: sp.csc_matrix) -> None:
        self.highspy, self.solver = highspy, solver
        self.n, self.m = A.shape[1], A.shape[0]
        self.cols = np.arange(self.n, dtype=np.int32)
        self.rows = np.arange(self.m, dtype=np.int32)
        #: The values of A (in CSC order) and of the Hessian's lower triangle that HiGHS holds.
        self.A = np.array(A.data, dtype=float)
        self.P = np.array(lower.data, dtype=float)
        # Row and column of each entry of A.data; the pattern of the Hessian.
        self.A_rows = A.indices.astype(np.int32)
        self.A_cols = np.repeat(np.arange(self.n, dtype=np.int32), np.diff(A.indptr))
        self.P_indptr, self.P_indices = lower.indptr.copy(), lower.indices.copy()

    def vectors(self, q: np.ndarray, lb: np.ndarray, ub: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """Load the costs and the bounds of the columns and rows."""
        solver, highspy = self.solver, self.highspy
        _check(highspy, solver.changeColsCost(self.n, self.cols, q), "changeColsCost")
        _check(highspy, solver.changeColsBounds(self.n, self.cols, lb, ub), "changeColsBounds")
        if self.m:
            _check(highspy, solver.changeRowsBounds(self.m, self.rows, l, u), "changeRowsBounds")

    def matrices(self, A_values: np.ndarray, P_values: np.ndarray) -> None:
        """Bring HiGHS's ``A`` and Hessian to these values (CSC order, lower triangle)."""
        solver, highspy = self.solver, self.highspy
        changed = np.flatnonzero(A_values != self.A)
        if changed.size:
            rows, cols = self.A_rows, self.A_cols
            for k in changed.tolist():
                _check(highspy, solver.changeCoeff(int(rows[k]), int(cols[k]), float(A_values[k])), "changeCoeff")
            self.A[changed] = A_values[changed]
        if (P_values != self.P).any():
            kind = highspy.HessianFormat.kTriangular
            status = solver.passHessian(self.n, P_values.size, kind, self.P_indptr, self.P_indices, P_values)
            _check(highspy, status, "passHessian")
            self.P[...] = P_values


def _check(highspy: Any, status: Any, what: str) -> None:
    if status == highspy.HighsStatus.kError:
        raise NativeSolverError(f"HiGHS {what} returned kError")


def _lower(qp: QP) -> sp.csc_matrix:
    """Lower triangle of ``P`` in CSC (the transpose of the upper triangle)."""
    lower = qp.P_csc_upper().T.tocsc()
    lower.sort_indices()
    return lower


def _new_highs(highspy: Any) -> Any:
    """A silent ``Highs`` object (its constructor prints a banner once per process)."""
    with quiet_c_stdout():
        solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    return solver


#: One documented option: ``name = value`` preceded by ``# [type: ..., range: ..., default: ...]``.
_OPTION_RE = re.compile(r"^# \[(?P<doc>type: [^\n]*)\]\n(?P<name>\w+) = ", re.MULTILINE)


@functools.cache
def _documented_options() -> dict[str, str]:
    """HiGHS option name -> its documented type, range and default.

    From ``Highs.writeOptions`` (the options HiGHS documents) and the
    attributes of ``Highs.getOptions()`` (documentation empty when only
    there).
    """
    highspy = importlib.import_module("highspy")
    solver = _new_highs(highspy)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "options.txt")
        with captured_c_output():
            solver.writeOptions(path)
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    options = {m["name"]: m["doc"].replace("advanced: false, ", "") for m in _OPTION_RE.finditer(text)}
    attributes = solver.getOptions()
    for key in dir(attributes):
        if not key.startswith("_") and not callable(getattr(attributes, key)):
            options.setdefault(key, "")
    return options
