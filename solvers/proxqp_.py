"""Backend for `ProxQP <https://github.com/Simple-Robotics/proxsuite>`_ (proxsuite 0.8, dense).

ProxQP (dense backend) solves ``min 0.5 x'Hx + g'x  s.t.  Ax = b,
l <= Cx <= u,  l_box <= x <= u_box``. Equality rows and fixed variables
form ``A``; the other rows form ``C`` with their (possibly infinite) sides;
the remaining bounds are ProxQP's box constraints. Sparse inputs are
densified: this backend targets small QPs.

Update path: ``proxqp.dense.QP.update(H=, g=, A=, b=, C=, l=, u=, l_box=,
u_box=)``, keeping the preconditioner (ProxQP's default). A dense QP
without equality rows or fixed variables is in ProxQP's layout: its own
arrays are given (ProxQP copies them into its storage). Any other QP goes
through dense arrays that the backend allocates at setup and refreshes in
place (a sparse matrix is scattered into them).
:meth:`~solvers.timing.BareCalls.bare_call`: the same ``update`` and
``solve`` (the results are in the solver's ``results``). Each solve
starts from ProxQP's default initial guess
(``EQUALITY_CONSTRAINED_INITIAL_GUESS``): starting from the previous result
(``WARM_START_WITH_PREVIOUS_RESULT``) made ProxQP 0.8 report
``PROXQP_PRIMAL_INFEASIBLE`` for feasible QPs (about 1 in 100 on a
sequence of random QPs) and was not faster. A caller's ``warm_start`` is
used as the primal start (``WARM_START``) only for QPs without bounds:
with box constraints ProxQP 0.8's warm start ran to the iteration limit or
diverged in tests, so it is ignored there. ProxQP has no time limit.

Settings: the attributes of ProxQP's settings object, checked at
construction by assigning them to a solver for a one-variable QP and solving
it (ProxQP checks the types; it does not check ranges).
Extras: the fields of ``results.info`` (``pri_res``, ``dua_res``,
``duality_gap``, ``mu_eq``, ``rho``, ``run_time``, ...).

Known limitation: ProxQP 0.8 did not detect any of the infeasible test QPs
(see Simple-Robotics/proxsuite#291); it returns ``MAX_ITERATIONS`` after
``max_iter`` iterations instead of ``PRIMAL_INFEASIBLE``.
"""

from __future__ import annotations

import functools
import importlib
import time
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from ._buffers import DenseRows, SideGather
from ._compiled import all_finite
from ._quiet import captured_c_output
from .answers import RawResult
from .backend import BackendBase, LeanAnswer
from .extras import scalar_fields
from .options import TINY, assign, native_text, rejected
from .qp import QP, QPSolution, Status

__all__ = ["ProxQPBackend"]


class ProxQPBackend(BackendBase):
    """ProxQP, dense backend.

    ``eps_abs``/``eps_rel`` map to ``eps_abs``/``eps_rel`` (with the
    duality-gap check on and the same tolerances), ``max_iter`` to
    ``max_iter``.
    """

    name = "proxqp"
    fresh_results = True  # x is copied out of ProxQP's memory, the rest is computed here
    #: the solver takes dense matrices only: a sparse QP is scattered into dense arrays
    dense_only = True
    package = "proxsuite"
    extra = "proxqp"
    default_eps_abs = 1e-9
    default_eps_rel = 0.0
    # ProxQP needs ~10-50 iterations on small QPs; its infeasibility
    # detection rarely fires, so an infeasible QP runs to the limit.
    default_max_iter = 1000
    supports_time_limit = False
    _solver: Any = None  # ProxQP's solver, made by the first setup
    _direct = False  # whether the QP set up is in ProxQP's layout (see _setup)
    option_checks = MappingProxyType(
        {
            "eps_abs": "tolerance",
            "eps_rel": "tolerance",
            "eps_duality_gap_abs": "tolerance",
            "eps_duality_gap_rel": "tolerance",
            "max_iter": "iterations",
        }
    )
    # Keyed by the names of proxsuite.proxqp.QPSolverOutput.
    status_map = MappingProxyType(
        {
            "PROXQP_SOLVED": Status.OPTIMAL,
            "PROXQP_MAX_ITER_REACHED": Status.MAX_ITERATIONS,
            "PROXQP_PRIMAL_INFEASIBLE": Status.PRIMAL_INFEASIBLE,
            # Only with primal_infeasibility_solving=True: the QP is infeasible.
            "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": Status.PRIMAL_INFEASIBLE,
            "PROXQP_DUAL_INFEASIBLE": Status.DUAL_INFEASIBLE,
            "PROXQP_NOT_RUN": Status.SOLVER_ERROR,
        }
    )

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return _option_names()

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Solve a one-variable QP with ``values``; raise InvalidOptionError if ProxQP refuses them."""
        proxqp = importlib.import_module("proxsuite").proxqp
        solver = proxqp.dense.QP(1, 0, 0, True)
        assign(solver.settings, values, backend)
        with captured_c_output() as printed:
            try:
                solver.init(H=TINY.P, g=TINY.q, l_box=TINY.l, u_box=TINY.u)
                solver.solve()
                error: Exception | None = None
            except Exception as exc:
                error = exc
        if error is not None:
            detail = native_text(printed) or f"{type(error).__name__}: {error}"
            raise rejected(backend, f"ProxQP refused them ({detail})")

    def _check_native_settings(self) -> None:
        proxqp = self.module().proxqp
        self._probe(self._values(proxqp))

    def _values(self, proxqp: Any) -> dict[str, Any]:
        values: dict[str, Any] = {
            "verbose": self.verbose,
            "max_iter": self.max_iter,
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "check_duality_gap": True,
            "eps_duality_gap_abs": self.eps_abs,
            "eps_duality_gap_rel": self.eps_rel,
            "initial_guess": proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
        }
        values.update(self.settings)
        return values

    def _apply_settings(self, solver: Any, proxqp: Any) -> None:
        assign(solver.settings, self._values(proxqp), self.name)

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        proxqp = self.module().proxqp
        self._proxqp = proxqp
        n, m = qp.n, qp.m
        self._m, self._has_bounds = m, qp.has_bounds
        self._rows_eq = np.flatnonzero(qp.eq_rows)
        self._fixed = np.flatnonzero(qp.fixed_vars)
        self._rows_in = np.flatnonzero(~qp.eq_rows)
        n_eq = self._rows_eq.size + self._fixed.size
        # The numbers in ProxQP's layout (dense), in arrays of this object
        # refreshed in place; self._data holds them under ProxQP's names.
        self._H = DenseRows(qp.P, checked=True)
        self._q = np.array(qp.q, dtype=float)
        self._sides = SideGather(n, m)
        data: dict[str, Any] = {"H": self._H.out, "g": self._q}
        self._eq = self._in = None
        if n_eq:
            self._eq = DenseRows(qp.A, [("A", self._rows_eq), ("I", self._fixed)])
            data["A"] = self._eq.out
            data["b"] = self._sides.vector(("l", self._rows_eq, 1.0), ("lb", self._fixed, 1.0))
        if self._rows_in.size:
            self._in = DenseRows(qp.A, [("A", self._rows_in)])
            data["C"] = self._in.out
            data["l"] = self._sides.vector(("l", self._rows_in, 1.0))
            data["u"] = self._sides.vector(("u", self._rows_in, 1.0))
        if qp.has_bounds:
            every = np.arange(n)
            data["l_box"] = self._sides.vector(("lb", every, 1.0))
            data["u_box"] = self._sides.vector(("ub", every, 1.0))
        self._data = data
        # A dense QP without equality rows or fixed variables is in ProxQP's layout already:
        # its own arrays are given to update, which copies them into ProxQP's storage.
        self._direct = n_eq == 0 and isinstance(qp.P, np.ndarray) and isinstance(qp.A, np.ndarray)
        self._load_sides(qp)
        solver = proxqp.dense.QP(n, n_eq, self._rows_in.size, qp.has_bounds)
        self._apply_settings(solver, proxqp)
        solver.init(**data)
        self._solver = solver
        self._results = solver.results  # handles on ProxQP's memory, read after every solve
        self._info = self._results.info
        # A view of ProxQP's x, made once per setup (a view costs 4 us in a closed loop): ProxQP
        # sizes results.x when the solver is made and a solve from its default start writes it
        # in place, copying blocks of its workspace into it (an Eigen vector assigned a block of
        # its own size keeps its memory). A warm-started solve views it again (_run).
        # tests/solvers/test_proxqp_views.py holds the backend to this.
        self._x = self._results.x
        self._solved = proxqp.QPSolverOutput.PROXQP_SOLVED  # an enum member (a singleton)

    def _load_sides(self, qp: QP) -> None:
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        if self._has_bounds and self._fixed.size:  # fixed variables are equality rows, not box constraints
            self._data["l_box"][self._fixed] = -np.inf
            self._data["u_box"][self._fixed] = np.inf

    def _arguments(self, qp: QP) -> dict[str, np.ndarray]:
        """The keyword arguments of ``update`` for ``qp`` (a QP of the structure set up)."""
        if self._direct and (qp.lb is not None and qp.ub is not None) is self._has_bounds:
            data = {"H": qp.P, "g": qp.q}
            if self._m:
                data["C"], data["l"], data["u"] = qp.A, qp.l, qp.u
            if self._has_bounds:
                data["l_box"], data["u_box"] = qp.lb, qp.ub
            return data
        self._H.load(qp.P)
        self._q[...] = qp.q
        if self._eq is not None:
            self._eq.load(qp.A)
        if self._in is not None:
            self._in.load(qp.A)
        self._load_sides(qp)
        return self._data

    def _update(self, qp: QP) -> None:
        self._solver.update(**self._arguments(qp))

    def resolve(
        self, qp: QP, warm_start: np.ndarray | None = None, time_limit: float | None = None
    ) -> LeanAnswer | QPSolution:
        """:meth:`BackendBase.resolve <solvers.BackendBase.resolve>`, with its usual case in one method.

        A dense QP in ProxQP's layout (no equality rows or fixed variables: its own arrays go to
        ``update``, see the module's docstring) of the structure set up, solved
        from ProxQP's default start: the same ``update`` and ``solve`` as :meth:`solve`, and
        ``x`` read if ProxQP reports ``PROXQP_SOLVED`` and it is finite. Anything else is the
        base class's ``resolve``.
        """
        solver = self._solver
        structure = qp.structure
        if (
            solver is None
            or not self._direct
            or (structure is not self._structure and structure != self._structure)
            or (qp.lb is not None and qp.ub is not None) is not self._has_bounds
            or (warm_start is not None and not self._has_bounds)
            or self._loaded_time_limit is not None
            or time_limit is not None
        ):
            return super().resolve(qp, warm_start, time_limit)
        t0 = t1 = time.perf_counter()
        try:
            if self._m:  # keywords: ProxQP's overloads take them faster than positions
                solver.update(H=qp.P, g=qp.q, C=qp.A, l=qp.l, u=qp.u, l_box=qp.lb, u_box=qp.ub)
            else:
                solver.update(H=qp.P, g=qp.q, l_box=qp.lb, u_box=qp.ub)
            self.updates += 1
            self._call_time_limit = None
            t1 = time.perf_counter()
            solver.solve()
            info = self._info
            if info.status is self._solved:
                x = self._x.copy()  # a copy: the view is of ProxQP's memory
                if all_finite(x):
                    return LeanAnswer(x, Status.OPTIMAL, info.iter, "PROXQP_SOLVED")
            raw = self._complete(qp, None)  # anything unusual: the whole answer, checked
        except Exception as exc:  # a solver crash must not propagate (as in solve)
            return self._crashed(qp, exc, t0, t1)
        t2 = time.perf_counter()
        return self._finish(qp, raw, t1 - t0, t2 - t1, t0)

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        info = self._info
        status = info.status
        name = "PROXQP_SOLVED" if status is self._solved else status.name
        return self._x.copy(), name, name, info.iter  # a copy: the view is of ProxQP's memory

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        solver, proxqp = self._solver, self._proxqp
        if warm_start is None or self._has_bounds:
            solver.solve()
        else:
            initial_guess = solver.settings.initial_guess
            solver.settings.initial_guess = proxqp.InitialGuess.WARM_START
            try:
                solver.solve(warm_start, None, None)
            finally:
                solver.settings.initial_guess = initial_guess
                # ProxQP assigns the warm start to results.x (a copy of an Eigen::Ref's value):
                # an Eigen vector moved into it would bring its own memory, so view it again.
                self._x = self._results.x
        return None  # the answer is in the solver's results

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        res = self._results
        k = self._rows_eq.size
        y_eq = res.y
        z = res.z
        n_in = self._rows_in.size
        y = np.zeros(self._m)
        y[self._rows_eq] = y_eq[:k]
        y[self._rows_in] = z[:n_in]
        y_bounds = np.array(z[n_in:], dtype=float) if self._has_bounds else np.zeros(qp.n)
        y_bounds[self._fixed] += y_eq[k:]
        info = res.info
        status = info.status.name
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                np.array(res.x, dtype=float),  # a copy: res.x is a view of ProxQP's memory
                y,
                y_bounds,
                status,
                status,
                info.iter,
                None,
                None,
                scalar_fields(info),
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``QP.update(H=, g=, A=, b=, C=, l=, u=, l_box=, u_box=)`` and ``QP.solve()`` (returns ``None``).

        The results are in the solver's ``results``. With a ``warm_start`` and
        no bounds, the solve starts from it as in :meth:`solve`.
        """
        data = {key: value.copy() for key, value in self._arguments(qp).items()}
        solver, proxqp = self._solver, self._proxqp
        update, solve = solver.update, solver.solve
        if warm_start is None or self._has_bounds:

            def bare() -> Any:
                update(**data)
                return solve()

            return bare
        x0 = np.array(warm_start, dtype=float)
        warm = proxqp.InitialGuess.WARM_START

        def bare_warm() -> Any:
            update(**data)
            settings = solver.settings
            initial_guess = settings.initial_guess
            settings.initial_guess = warm
            try:
                return solve(x0, None, None)
            finally:
                settings.initial_guess = initial_guess

        return bare_warm

    def _reset(self) -> None:
        self._solver = self._results = self._info = self._x = None


@functools.cache
def _option_names() -> frozenset[str]:
    """Public data attributes of ProxQP's (dense) settings object."""
    settings = importlib.import_module("proxsuite").proxqp.dense.QP(1, 0, 0, False).settings
    return frozenset(k for k in dir(settings) if not k.startswith("_") and not callable(getattr(settings, k)))
