"""Backend for `PIQP <https://predict-epfl.github.io/piqp/>`_ 0.7 (proximal interior point).

PIQP solves ``min 0.5 x'Px + c'x  s.t.  Ax = b,  h_l <= Gx <= h_u,
x_l <= x <= x_u``. The QP's equality rows (and fixed variables) form
``A``; the other rows form ``G`` with their (possibly infinite) sides; the
remaining bounds go to ``x_l``/``x_u``.

The dense solver (``piqp.DenseSolver``) is used when ``P`` and ``A`` are both
dense, the sparse one otherwise (``P`` then passed as its upper triangle).
Update path: ``solver.update(P=, c=, A=, b=, G=, h_l=, h_u=, x_l=, x_u=)``
with arrays (Fortran-ordered for the dense solver) and CSC matrices of fixed
pattern (for the sparse one) that the backend allocates at setup and
refreshes in place. Interior-point methods gain nothing from a primal warm
start: it is ignored. PIQP has no time limit (its settings have none).
:meth:`~solvers.timing.BareCalls.bare_call`: ``update`` with the same
arguments and ``solve()``, whose status it returns (the results are in the
solver's ``result``).

Settings: the attributes of PIQP's settings object (the same for the dense
and the sparse solver), checked at construction by assigning them and
solving a one-variable QP with each solver (PIQP validates its settings when
it solves and then returns ``PIQP_INVALID_SETTINGS``).
Extras: the fields of ``solver.result.info`` (``primal_res``,
``dual_res``, ``duality_gap``, ``mu``, ``run_time``, ...).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._buffers import DenseRows, EntryGather, SideGather
from ._quiet import captured_c_output
from ._stack import RowStack
from .answers import RawResult
from .backend import BackendBase
from .extras import scalar_fields
from .options import TINY, assign, native_text, rejected
from .qp import QP, Status

__all__ = ["PIQPBackend"]


class PIQPBackend(BackendBase):
    """PIQP.

    ``eps_abs``/``eps_rel`` map to ``eps_abs``/``eps_rel`` and to the
    duality-gap tolerances ``eps_duality_gap_abs``/``eps_duality_gap_rel``;
    ``max_iter`` to ``max_iter``.
    """

    name = "piqp"
    fresh_results = True  # x is copied out of PIQP's memory, the rest is computed here
    package = "piqp"
    extra = "piqp"
    # 1e-10 rather than PIQP's 1e-8/1e-9, for the same reason as Clarabel:
    # at the defaults x was off by up to 2.5e-4 on random test QPs (3e-7 at 1e-10).
    default_eps_abs = 1e-10
    default_eps_rel = 1e-10
    default_max_iter = 250
    supports_time_limit = False
    option_checks = MappingProxyType(
        {
            "eps_abs": "tolerance",
            "eps_rel": "tolerance",
            "eps_duality_gap_abs": "tolerance",
            "eps_duality_gap_rel": "tolerance",
            "max_iter": "iterations",
        }
    )
    # Keyed by the names of piqp.Status.
    status_map = MappingProxyType(
        {
            "PIQP_SOLVED": Status.OPTIMAL,
            "PIQP_PRIMAL_INFEASIBLE": Status.PRIMAL_INFEASIBLE,
            "PIQP_DUAL_INFEASIBLE": Status.DUAL_INFEASIBLE,
            "PIQP_MAX_ITER_REACHED": Status.MAX_ITERATIONS,
            "PIQP_NUMERICS": Status.NUMERICAL_ERROR,
            "PIQP_UNSOLVED": Status.SOLVER_ERROR,
            "PIQP_INVALID_SETTINGS": Status.SOLVER_ERROR,
        }
    )

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return _option_names()

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Solve a one-variable QP with ``values`` (dense and sparse); raise InvalidOptionError if refused."""
        piqp = importlib.import_module("piqp")
        for make, P in ((piqp.DenseSolver, TINY.P), (piqp.SparseSolver, TINY.P_csc)):
            solver = make()
            assign(solver.settings, values, backend)
            with captured_c_output() as printed:
                try:
                    solver.setup(P=P, c=TINY.q, x_l=TINY.l, x_u=TINY.u)
                    status = solver.solve()
                    error: str | None = None
                    if status == piqp.PIQP_INVALID_SETTINGS:
                        error = status.name
                except Exception as exc:
                    error = f"{type(exc).__name__}: {exc}"
            if error is not None:
                detail = native_text(printed) or error
                raise rejected(backend, f"PIQP ({make.__name__}) refused them ({detail})")

    def _check_native_settings(self) -> None:
        self._probe(self._values())

    def _values(self) -> dict[str, Any]:
        values: dict[str, Any] = {
            "verbose": self.verbose,
            "max_iter": self.max_iter,
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "eps_duality_gap_abs": self.eps_abs,
            "eps_duality_gap_rel": self.eps_rel,
        }
        values.update(self.settings)
        return values

    def _apply_settings(self, solver: Any) -> None:
        assign(solver.settings, self._values(), self.name)

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        piqp = self.module()
        n, m = qp.n, qp.m
        self._m = m
        self._dense = not (sp.issparse(qp.P) or sp.issparse(qp.A))
        self._rows_eq = np.flatnonzero(qp.eq_rows)
        self._fixed = np.flatnonzero(qp.fixed_vars)
        self._rows_in = np.flatnonzero(~qp.eq_rows)
        self._has_eq = self._rows_eq.size + self._fixed.size > 0
        self._has_in = self._rows_in.size > 0
        # The numbers in PIQP's layout, in arrays (and CSC matrices) of this
        # object refreshed in place; self._data holds them under PIQP's names.
        self._q = np.array(qp.q, dtype=float)
        self._sides = SideGather(n, m)
        every = np.arange(n)
        self._x_l = self._sides.vector(("lb", every, 1.0))
        self._x_u = self._sides.vector(("ub", every, 1.0))
        data: dict[str, Any] = {"c": self._q, "x_l": self._x_l, "x_u": self._x_u}
        if self._has_eq:
            data["b"] = self._sides.vector(("l", self._rows_eq, 1.0), ("lb", self._fixed, 1.0))
        if self._has_in:
            data["h_l"] = self._sides.vector(("l", self._rows_in, 1.0))
            data["h_u"] = self._sides.vector(("u", self._rows_in, 1.0))
        if self._dense:
            self._P: Any = DenseRows(qp.P, order="F")
            data["P"] = self._P.out
            if self._has_eq:
                self._eq: Any = DenseRows(qp.A, [("A", self._rows_eq), ("I", self._fixed)], order="F")
                data["A"] = self._eq.out
            if self._has_in:
                self._in: Any = DenseRows(qp.A, [("A", self._rows_in)], order="F")
                data["G"] = self._in.out
        else:
            upper = qp.P_csc_upper()
            data["P"] = sp.csc_matrix((np.array(upper.data), upper.indices.copy(), upper.indptr.copy()), upper.shape)
            self._P = EntryGather.upper(qp.P, upper, out=data["P"].data)
            if self._has_eq:
                self._eq = RowStack(qp.A_csc(), [("A", self._rows_eq, 1.0), ("I", self._fixed, 1.0)])
                data["A"] = self._eq.matrix(qp.A_data())
            if self._has_in:
                self._in = RowStack(qp.A_csc(), [("A", self._rows_in, 1.0)])
                data["G"] = self._in.matrix(qp.A_data())
        self._data = data
        self._load_sides(qp)
        solver = piqp.DenseSolver() if self._dense else piqp.SparseSolver()
        self._apply_settings(solver)
        solver.setup(**data)
        self._solver = solver
        self._solved = piqp.PIQP_SOLVED

    def _load_sides(self, qp: QP) -> None:
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        if self._fixed.size:  # fixed variables are equality rows, not bounds
            self._x_l[self._fixed] = -np.inf
            self._x_u[self._fixed] = np.inf

    def _update(self, qp: QP) -> None:
        self._q[...] = qp.q
        self._load_sides(qp)
        self._P.load(qp.P)
        data = self._data
        if self._dense:
            if self._has_eq:
                self._eq.load(qp.A)
            if self._has_in:
                self._in.load(qp.A)
        else:
            if self._has_eq:
                self._eq.load(qp.A)
                self._eq.values_into(data["A"].data)
            if self._has_in:
                self._in.load(qp.A)
                self._in.values_into(data["G"].data)
        self._solver.update(**data)

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        return self._solver.solve()  # the status

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        res = self._solver.result
        # The usual status without its name property (2-3 us of a closed-loop step).
        name = "PIQP_SOLVED" if handle == self._solved else handle.name
        return res.x.copy(), name, name, res.info.iter  # a copy: res.x is a view of PIQP's memory

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        status = handle
        res = self._solver.result
        y = np.zeros(self._m)
        y_bounds = res.z_bu - res.z_bl
        if self._has_eq:
            y_eq = res.y
            y[self._rows_eq] = y_eq[: self._rows_eq.size]
            y_bounds[self._fixed] = y_eq[self._rows_eq.size :]
        if self._has_in:
            y[self._rows_in] = res.z_u - res.z_l
        name = status.name
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                np.array(res.x, dtype=float),  # a copy: res.x is a view of PIQP's memory
                y,
                np.asarray(y_bounds, dtype=float),
                name,
                name,
                res.info.iter,
                None,
                None,
                scalar_fields(res.info),
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``solver.update(P=, c=, A=, b=, G=, h_l=, h_u=, x_l=, x_u=)`` and ``solver.solve()``; returns the status.

        The results are in the solver's ``result``.
        """
        data = {key: value.copy() for key, value in self._data.items()}
        update, solve = self._solver.update, self._solver.solve

        def bare() -> Any:
            update(**data)
            return solve()

        return bare

    def _reset(self) -> None:
        self._solver = None


@functools.cache
def _option_names() -> frozenset[str]:
    """Public data attributes of PIQP's settings objects (dense and sparse)."""
    piqp = importlib.import_module("piqp")
    names: set[str] = set()
    for make in (piqp.DenseSolver, piqp.SparseSolver):
        settings = make().settings
        names.update(k for k in dir(settings) if not k.startswith("_") and not callable(getattr(settings, k)))
    return frozenset(names)
