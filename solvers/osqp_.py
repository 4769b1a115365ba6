"""Backend for `OSQP <https://osqp.org>`_ 1.x (ADMM, sparse).

OSQP solves ``min 0.5 x'Px + q'x  s.t.  l <= Ax <= u``; the variable bounds
of the QP become identity rows appended below ``A`` (only for the variables
with a finite bound). ``P`` is passed as its upper triangle.

Update path: the native solver object that ``osqp.OSQP`` wraps is called
directly, ``update_data_vec(q, l, u)`` and ``update_data_mat(Px, None, Ax,
None)`` (the values only; OSQP refactors the KKT matrix when they change),
with arrays that the backend allocates at setup and refreshes in place (``l``
and ``u`` clipped to ``OSQP_INFTY`` as the wrapper does); this skips the
wrapper's per-call work, which costs about as much as a small solve. OSQP's
polishing note is silenced around the solve at the Python level when the
extension prints through ``sys.stdout`` (osqp 1.1), at the file-descriptor
level otherwise.
Warm start: OSQP starts each solve from its previous primal-dual iterate
(``warm_starting=True``); a caller's ``warm_start`` replaces the primal part.
:meth:`~solvers.timing.BareCalls.bare_call`: the same native calls
(``update_data_vec``, ``update_data_mat``, ``warm_start``, ``solve``); it
returns the exit code of ``solve`` (the results are in the native solver's
``info`` and ``solution``) and does not silence the polishing note.

Settings: the attributes of OSQP's native settings object
(``OSQPSettings``) plus the two keywords that ``osqp.OSQP`` translates
itself, ``solver_type`` (``"direct"`` or ``"indirect"``) and
``cg_preconditioner`` (``None`` or ``"diagonal"``). The deprecated aliases
``polish`` and ``warm_start`` are not accepted (use ``polishing`` and
``warm_starting``). They are checked at construction by setting up OSQP on a
one-variable QP, which runs OSQP's own validation.
Time limit: ``time_limit`` of a single solve is loaded with
``OSQP.update_settings(time_limit=...)``.
Extras: the fields of OSQP's ``info`` (``prim_res``, ``dual_res``,
``duality_gap``, ``rho_updates``, ``rho_estimate``, ``setup_time``,
``solve_time``, ``update_time``, ``polish_time``, ``run_time``, ...).
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import io
import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._buffers import EntryGather, SideGather
from ._quiet import captured_c_output, quiet_c_stdout, quiet_python_stdout
from ._stack import RowStack
from .accuracy import SLACK
from .answers import RawResult
from .backend import BackendBase
from .errors import NativeSolverError
from .extras import scalar_fields
from .options import TINY, assign, native_text, rejected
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
    fresh_results = True  # OSQP hands out copies of its iterates
    verifies_optimal = True  # see solvers.accuracy
    package = "osqp"
    extra = "osqp"
    default_eps_abs = 1e-7
    default_eps_rel = 1e-7
    default_max_iter = 20000
    # Keyed by the names of osqp.SolverStatus, so that no import is needed here.
    option_checks = MappingProxyType(
        {"eps_abs": "tolerance", "eps_rel": "tolerance", "max_iter": "iterations", "time_limit": "seconds"}
    )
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

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return _option_names()

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Set OSQP up on a one-variable QP with ``values``; raise InvalidOptionError if it refuses."""
        for key, choices in _CHOICES.items():
            if key in values and not any(_is_choice(values[key], c) for c in choices):
                listed = " or ".join(repr(c) for c in choices)
                raise rejected(backend, f"must be {listed}, got {values[key]!r}", key)
        osqp = importlib.import_module("osqp")
        solver = osqp.OSQP()
        assign(solver.ext.OSQPSettings(), values, backend, skip=_CHOICES)
        with captured_c_output() as printed:
            try:
                solver.setup(TINY.P_csc, TINY.q, TINY.A_csc, TINY.l, TINY.u, **values)
                error: Exception | None = None
            except Exception as exc:
                error = exc
        if error is not None:
            detail = native_text(printed) or f"{type(error).__name__}: {error}"
            raise rejected(backend, f"OSQP refused them ({detail})")

    @classmethod
    def _no_time_limit(cls) -> float:
        """OSQP's default ``time_limit`` (its "no limit" value)."""
        return _defaults()["time_limit"]

    def _check_native_settings(self) -> None:
        self._probe(self._native_settings())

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

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        osqp = self.module()
        lb, ub = qp.bounds()
        n, m = qp.n, qp.m
        self._m = m
        self._bounded = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
        self._stack = RowStack(qp.A_csc(), [("A", np.arange(m), 1.0), ("I", self._bounded, 1.0)])
        # The numbers in OSQP's layout, in arrays of this object refreshed in place.
        self._sides = SideGather(n, m)
        rows = np.arange(m)
        self._l = self._sides.vector(("l", rows, 1.0), ("lb", self._bounded, 1.0))
        self._u = self._sides.vector(("u", rows, 1.0), ("ub", self._bounded, 1.0))
        self._q = np.array(qp.q, dtype=float)
        upper = qp.P_csc_upper()
        self._P = EntryGather.upper(qp.P, upper)
        self._stack.load(qp.A)
        self._Ax = self._stack.values_into(np.empty(self._stack.indices.size))
        self._load_sides(qp)
        solver = osqp.OSQP()
        # OSQP keeps the matrix objects given to setup (and the wrapper's
        # update assigns their .data): hand it new ones, never the QP's.
        A = sp.csc_matrix((self._Ax.copy(), self._stack.indices.copy(), self._stack.indptr.copy()), self._stack.shape)
        P = sp.csc_matrix((self._P.out.copy(), upper.indices.copy(), upper.indptr.copy()), upper.shape)
        solver.setup(P, self._q.copy(), A, self._l.copy(), self._u.copy(), **self._native_settings())
        self._solver = solver
        self._native = self._extension(solver)
        self._status_names = {int(s): s.name for s in osqp.SolverStatus}
        self._non_convex = int(osqp.SolverStatus.OSQP_NON_CVX)
        self._quiet = (lambda: quiet_python_stdout) if _prints_through_python() else quiet_c_stdout
        self._configured_time_limit = float(solver.settings.time_limit)

    @staticmethod
    def _extension(solver: Any) -> Any:
        """The native solver object behind ``osqp.OSQP`` (its wrapper when there is none)."""
        native = getattr(solver, "_solver", None)
        if all(hasattr(native, k) for k in ("update_data_vec", "update_data_mat", "warm_start", "solve", "info")):
            return native
        return _PublicAPI(solver)

    def _load_sides(self, qp: QP) -> None:
        """``l``, ``u`` of ``qp`` with the bounds appended, clipped to OSQP's infinity (as its wrapper does)."""
        self._sides.load(qp.l, qp.u, qp.lb, qp.ub)
        np.maximum(self._l, -_INFINITY, out=self._l)
        np.minimum(self._u, _INFINITY, out=self._u)

    def _apply_time_limit(self, seconds: float | None) -> None:
        if seconds is None:
            seconds = self._configured_time_limit
        elif math.isinf(seconds):
            seconds = self._no_time_limit()
        self._solver.update_settings(time_limit=seconds)

    def _update(self, qp: QP) -> None:
        self._q[...] = qp.q
        self._load_sides(qp)
        self._P.load(qp.P)
        self._stack.load(qp.A)
        self._stack.values_into(self._Ax)
        native = self._native
        if native.update_data_vec(self._q, self._l, self._u) or native.update_data_mat(
            self._P.out, None, self._Ax, None
        ):
            raise NativeSolverError("OSQP rejected the updated data")

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        native = self._native
        if warm_start is not None:
            native.warm_start(warm_start, None)
        if self.verbose:
            native.solve()
        else:
            with self._quiet():
                native.solve()
        return native

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        info = handle.info
        status_val = info.status_val
        if type(status_val) is not int or status_val == self._non_convex:
            return None, None, None, None  # the whole answer decides
        return handle.solution.x, self._status_names.get(status_val), info.status, info.iter

    def _meets_tolerance(self, handle: Any) -> bool:
        """OSQP's residuals and gap of the returned point (polished or not), within ``SLACK eps_abs``."""
        info = handle.info
        bound = SLACK * self.eps_abs
        return bool(info.prim_res <= bound and info.dual_res <= bound and abs(info.duality_gap) <= bound)

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        native = handle
        info = native.info
        extras = scalar_fields(info)  # each field of info is read once (they are not cheap)
        status_val = extras.get("status_val")
        if type(status_val) is not int:
            status_val = int(info.status_val)
        if status_val == self._non_convex:  # as osqp.OSQP.solve reports it
            extras["obj_val"] = math.nan
        solution = native.solution
        y = solution.y
        y_bounds = np.zeros(qp.n)
        y_bounds[self._bounded] = y[self._m :]
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                solution.x,
                y[: self._m],
                y_bounds,
                self._status_names.get(status_val) or f"status_val {status_val}",
                extras["status"] if type(extras.get("status")) is str else str(info.status),
                extras["iter"] if "iter" in extras else info.iter,
                None,
                None,
                extras,
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``update_data_vec``, ``update_data_mat``, ``warm_start`` (if given) and ``solve`` of OSQP's solver.

        The calls of the native solver object that ``osqp.OSQP`` wraps; the
        function returns its exit code (the results are in its ``info`` and
        ``solution``). Unlike :meth:`solve` it does not silence OSQP's
        unconditional polishing note.
        """
        native = self._native
        q, l, u, Px, Ax = (a.copy() for a in (self._q, self._l, self._u, self._P.out, self._Ax))
        x0 = None if warm_start is None else np.array(warm_start)
        update_vec, update_mat, warm, solve = (
            native.update_data_vec,
            native.update_data_mat,
            native.warm_start,
            native.solve,
        )

        def bare() -> Any:
            update_vec(q, l, u)
            update_mat(Px, None, Ax, None)
            if x0 is not None:
                warm(x0, None)
            return solve()

        return bare

    def _reset(self) -> None:
        self._solver = None
        self._native = None


#: OSQP's infinity (``OSQP_INFTY``); its wrapper clips ``l`` and ``u`` to it.
_INFINITY = 1e30


class _PublicAPI:
    """The native calls used by :class:`OSQPBackend`, through ``osqp.OSQP``'s public methods.

    For an osqp whose wrapper does not expose its native solver object.
    """

    def __init__(self, solver: Any) -> None:
        self._solver = solver
        self.info: Any = None
        self.solution: Any = None

    def update_data_vec(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> int:
        self._solver.update(q=q, l=l, u=u)
        return 0

    def update_data_mat(self, P_x: np.ndarray, P_i: None, A_x: np.ndarray, A_i: None) -> int:
        self._solver.update(Px=P_x, Ax=A_x)
        return 0

    def warm_start(self, x: np.ndarray, y: None) -> int:
        self._solver.warm_start(x=x, y=y)
        return 0

    def solve(self) -> int:
        results = self._solver.solve(raise_error=False)
        self.info, self.solution = results.info, results
        return 0


#: Keywords that osqp.OSQP.update_settings translates itself (osqp 1.x), with
#: their allowed values (osqp checks them with ``assert`` only).
_CHOICES: Mapping[str, tuple[Any, ...]] = MappingProxyType(
    {"solver_type": ("direct", "indirect"), "cg_preconditioner": (None, "diagonal")}
)


def _is_choice(value: Any, choice: Any) -> bool:
    return value is choice or (isinstance(value, str) and isinstance(choice, str) and value == choice)


@functools.cache
def _prints_through_python() -> bool:
    """Whether OSQP's polishing note goes to Python's ``sys.stdout`` (osqp 1.1), not to C's stdout.

    Solves the probe QP, which has no active constraint, so that OSQP prints
    the note, and looks where it went.
    """
    solver = importlib.import_module("osqp").OSQP()
    python_out = io.StringIO()
    with captured_c_output() as printed:
        solver.setup(TINY.P_csc, TINY.q, TINY.A_csc, TINY.l, TINY.u, verbose=False, polishing=True)
        with contextlib.redirect_stdout(python_out):
            solver.solve(raise_error=False)
    return not native_text(printed)


@functools.cache
def _defaults() -> dict[str, Any]:
    """OSQP's default settings (``osqp_set_default_settings``), by name."""
    ext = importlib.import_module("osqp").OSQP().ext
    settings = ext.OSQPSettings()
    ext.osqp_set_default_settings(settings)
    return {key: getattr(settings, key) for key in _native_attributes(ext)}


def _native_attributes(ext: Any) -> list[str]:
    return [key for key in vars(ext.OSQPSettings) if not key.startswith("_")]


@functools.cache
def _option_names() -> frozenset[str]:
    return frozenset(_defaults()) | frozenset(_CHOICES)
