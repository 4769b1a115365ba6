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

Settings: keyword arguments of the solver, passed through
``problem.solve``. They are checked at construction against the same native
solver as the corresponding native backend (names from
:meth:`~solvers.options.Options.option_names` of that backend, values by
the same one-variable probe), restricted for DAQP to the options that
CVXPY 1.9 forwards (``ALLOWED_SOLVER_OPTS`` of its DAQP interface; it drops
the others silently). A ``verbose`` setting replaces the ``verbose`` option.
Time limit: the ``time_limit`` of a single solve is passed as a solver
option of that call; calls without one pass the configured limit or the
solver's "no limit" value, since CVXPY keeps the solver object (and its
settings) between calls. CVXPY reports both the iteration and the time
limit as ``user_limit``: it is read as ``TIME_LIMIT`` when a time limit
was set and fewer iterations than the iteration limit were run. Only
``cvxpy-osqp`` and ``cvxpy-clarabel`` have a time limit: CVXPY 1.9 drops
DAQP's ``time_limit``, and PIQP has none.
Extras: CVXPY's ``solver_stats`` (``solver_name``, ``solve_time``,
``setup_time``, ``num_iters``, ``extra_stats``, the native solver's result
object when CVXPY keeps it) and ``compilation_time``.

Per-step floor: :func:`floor_call` (also :meth:`CvxpyBackend.floor_call`)
builds the smallest DPP problem of a QP's size and returns a function that
loads its parameters and calls ``problem.solve`` as the backend does: what
CVXPY itself costs per step, against which the backend's overhead (the
factor of ``P``, the parameters of this formulation, the conversion of the
answer) can be measured. The cvxpy backends have no
:meth:`~solvers.timing.BareCalls.bare_call` (it raises
:class:`~solvers.errors.UnsupportedError`): CVXPY owns the native solver and
rebuilds its data from the parameters on every solve, so there is no native
in-place update to isolate; the native backend of the same solver measures
that floor.

Not offered: ``cvxpy-highs`` (on the reformulated problem HiGHS 1.16's QP
solver ended about 1 solve in 200 with "QP solver claims optimality, but
with ... primal infeasibilities" on QPs that the native ``highs`` backend
solved) and ``cvxpy-proxqp`` (CVXPY 1.9.3's warm-start path for PROXQP
calls ``update`` with an invalid keyword, and without warm start ProxQP
reported a feasible random QP as primal infeasible).
"""

from __future__ import annotations

import functools
import importlib
import math
import time
from abc import abstractmethod
from collections.abc import Callable, Sequence
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from ._convert import warm_start_arg
from .answers import RawResult
from .backend import BackendBase
from .clarabel_ import ClarabelBackend
from .cvxpy_problem import ParametrizedQP, floor_problem, floor_structure
from .daqp_ import DAQPBackend
from .errors import InvalidArgumentError
from .osqp_ import OSQPBackend
from .piqp_ import PIQPBackend
from .qp import QP, Status

__all__ = [
    "CvxpyBackend",
    "CvxpyClarabelBackend",
    "CvxpyDAQPBackend",
    "CvxpyOSQPBackend",
    "CvxpyPIQPBackend",
    "floor_call",
]

_STATUS = MappingProxyType(
    {
        "optimal": Status.OPTIMAL,
        "optimal_inaccurate": Status.OPTIMAL_INACCURATE,
        "infeasible": Status.PRIMAL_INFEASIBLE,
        "infeasible_inaccurate": Status.PRIMAL_INFEASIBLE,
        "unbounded": Status.DUAL_INFEASIBLE,
        "unbounded_inaccurate": Status.DUAL_INFEASIBLE,
        # CVXPY does not say which limit (iterations or time) was hit; see _TIME_LIMIT_CODES.
        "user_limit": Status.MAX_ITERATIONS,
        "solver_error": Status.SOLVER_ERROR,
        # Not a CVXPY status: "user_limit" read as the time limit (see CvxpyBackend._solve).
        "user_limit (time limit)": Status.TIME_LIMIT,
    }
)
#: CVXPY status that hides which limit stopped the solver -> the code used when it was the time limit.
_TIME_LIMIT_CODES = MappingProxyType({"user_limit": "user_limit (time limit)"})


def floor_call(backend: CvxpyBackend, qp: QP, warm_start: np.ndarray | None = None) -> Callable[[], Any]:
    """CVXPY's own per-step cost for a QP of the size of ``qp``, as a function without arguments.

    ``floor_calls(backend, [qp], [warm_start])[0]`` (see :func:`floor_calls`).

    Parameters
    ----------
    backend : CvxpyBackend
        A ``cvxpy-<solver>`` backend: its solver and options are used.
    qp : QP
        The problem whose numbers every call loads.
    warm_start : ndarray, shape (n,), optional
        Primal guess, set as the variable's value before every solve.

    Returns
    -------
    callable
        Takes no argument and returns what ``problem.solve`` returns (the
        optimal value).

    Raises
    ------
    InvalidArgumentError
        If ``backend`` is not a cvxpy backend, ``qp`` not a
        :class:`~solvers.qp.QP`, or ``warm_start`` not a finite real vector
        of shape ``(n,)``.
    """
    if not isinstance(qp, QP):
        raise InvalidArgumentError(f"qp must be a solvers.QP, got {type(qp).__name__}")
    return floor_calls(backend, [qp], [warm_start])[0]


def floor_calls(
    backend: CvxpyBackend, qps: Sequence[QP], warm_starts: Sequence[np.ndarray | None] | None = None
) -> list[Callable[[], Any]]:
    """CVXPY's own per-step cost for a sequence of QPs of one structure: a function per QP, on one problem.

    Builds the smallest DPP problem of that size that CVXPY solves like the
    backend does: ``n`` variables, the cost ``0.5 |F x|^2 + q'x`` with
    parameters ``F`` (``P = F'F``) and ``q``, one parameter matrix for the
    ``m`` rows of ``A`` constrained on their finite sides, and the finite
    variable bounds as parameters (one constraint per kind of side). It is
    canonicalized and solved once here (with the first QP); the function of
    QP ``i`` assigns every parameter QP ``i``'s value (converted here, once)
    and calls ``problem.solve`` with the backend's solver, options and
    ``warm_start=True`` (after setting the variable's value to
    ``warm_starts[i]``, as the backend does). Timing it against
    ``backend.solve(qp)`` shows how much the backend adds to what CVXPY
    itself costs per step (parameter handling, solver interface). As the
    functions share one problem, calling QP ``i - 1``'s before QP ``i``'s
    starts the solver where a closed loop starts it (CVXPY warm-starts a
    solver from its previous solution).

    Parameters
    ----------
    backend : CvxpyBackend
        A ``cvxpy-<solver>`` backend: its solver and options are used.
    qps : sequence of QP
        The problems, with the same ``n``, ``m`` and the same finite sides.
    warm_starts : sequence of (ndarray of shape (n,) or None), optional
        A primal guess per QP, set as the variable's value before its solve.

    Returns
    -------
    list of callable
        One per QP: takes no argument and returns what ``problem.solve``
        returns (the optimal value).

    Raises
    ------
    InvalidArgumentError
        If ``backend`` is not a cvxpy backend, ``qps`` is empty or holds
        something else than a :class:`~solvers.qp.QP` or QPs of different
        structures, or a warm start is not a finite real vector of shape ``(n,)``.
    """
    if not isinstance(backend, CvxpyBackend):
        raise InvalidArgumentError(f"backend must be a cvxpy backend, got {type(backend).__name__}")
    qps = list(qps)
    if not qps:
        raise InvalidArgumentError("qps must hold at least one QP, got none")
    guesses = [None] * len(qps) if warm_starts is None else list(warm_starts)
    if len(guesses) != len(qps):
        raise InvalidArgumentError(f"warm_starts must have one entry per QP ({len(qps)}), got {len(guesses)}")
    for i, qp in enumerate(qps):
        if not isinstance(qp, QP):
            raise InvalidArgumentError(f"qps[{i}] must be a solvers.QP, got {type(qp).__name__}")
    structure = floor_structure(qps[0])
    for i, qp in enumerate(qps[1:], start=1):
        other = floor_structure(qp)
        if other[:2] != structure[:2] or any(not np.array_equal(a, b) for a, b in zip(other[2:], structure[2:])):
            raise InvalidArgumentError(f"qps[{i}] has another structure (sizes or finite sides) than qps[0]")
    x, problem, params = floor_problem(backend.module(), structure)
    opts = backend._call_options()
    verbose = opts.pop("verbose", backend.verbose)
    solver = backend.solver

    def call(qp: QP, warm_start: Any) -> Callable[[], Any]:
        x0 = warm_start_arg(qp, warm_start)
        x0 = None if x0 is None else np.array(x0, dtype=float)
        values = [(par, np.array(value(qp), dtype=float)) for par, value in params]

        def floor() -> Any:
            for par, v in values:
                par.value = v
            if x0 is not None:
                x.value = x0
            return problem.solve(solver=solver, warm_start=True, verbose=verbose, **opts)

        return floor

    calls = [call(qp, ws) for qp, ws in zip(qps, guesses)]
    calls[0]()  # canonicalize once, as the backend's first solve does
    return calls


class CvxpyBackend(BackendBase):
    """Base of the ``cvxpy-<solver>`` backends (see the module docstring)."""

    package = "cvxpy"
    extra = "cvxpy"
    status_map = _STATUS
    #: CVXPY's name of the solver.
    solver: ClassVar[str]
    #: The native backend of the same solver (its option names and settings probe).
    native: ClassVar[type[BackendBase]]
    #: Name of the solver's iteration-limit option.
    iteration_option: ClassVar[str] = "max_iter"

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return cls.native._native_option_names()

    def _check_native_settings(self) -> None:
        self._probe(self._solver_options(), self.native)

    @abstractmethod
    def _solver_options(self) -> dict[str, Any]:
        """Keyword arguments for ``problem.solve`` (tolerances, limits, then ``settings``)."""

    def _call_options(self) -> dict[str, Any]:
        """:meth:`_solver_options` with the time limit of the current call."""
        opts = self._solver_options()
        if self.supports_time_limit:
            limit = self._call_time_limit
            no_limit = self.native._no_time_limit()
            if limit is not None:
                opts["time_limit"] = no_limit if math.isinf(limit) else limit
            else:
                opts.setdefault("time_limit", no_limit)
        return opts

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        model = self._model = ParametrizedQP(self.module(), qp)
        self._x, self._problem = model.x, model.problem
        self._update(qp)

    def _update(self, qp: QP) -> None:
        self._model.load(qp)

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        problem = self._problem
        if warm_start is not None:
            self._x.value = warm_start
        opts = self._call_options()
        verbose = opts.pop("verbose", self.verbose)
        start = time.perf_counter()
        problem.solve(solver=self.solver, warm_start=True, verbose=verbose, **opts)
        wall = time.perf_counter() - start
        stats = problem.solver_stats
        setup = float(problem.compilation_time or 0.0)
        solve = stats.solve_time if stats is not None and stats.solve_time is not None else wall - setup
        iterations = None if stats is None else stats.num_iters
        code = problem.status
        refined = _TIME_LIMIT_CODES.get(code) if isinstance(code, str) else None
        if (
            refined is not None
            and opts.get("time_limit", math.inf) < self.native._no_time_limit()
            and iterations is not None
            and iterations < opts.get(self.iteration_option, math.inf)
        ):
            code = refined
        extras: dict[str, Any] = {"compilation_time": setup}
        if stats is not None:
            for key in ("solver_name", "solve_time", "setup_time", "num_iters", "extra_stats"):
                extras[key] = getattr(stats, key, None)
        y, y_bounds = self._model.duals(qp)
        return RawResult(
            x=self._x.value,
            y=y,
            y_bounds=y_bounds,
            code=code,
            message=f"{problem.status} ({self.solver})",
            iterations=iterations,
            setup_time=setup,
            solve_time=float(solve),
            extras=extras,
        )

    def solve_problem(self, problem: Any, time_limit: float | None = None) -> tuple[Status, str, int | None, float]:
        """Solve any cvxpy problem with this backend's solver and options (a formulation of your own).

        The problem's variables hold the solution afterwards; its status is mapped by
        :attr:`status_map`, as this backend's QPs are. A solver exception is a ``SOLVER_ERROR``.

        Parameters
        ----------
        problem : cvxpy.Problem
            The problem (DPP ones are compiled once and then only take new parameter values).
        time_limit : float, optional
            Seconds, for a solver with a time limit.

        Returns
        -------
        status : Status
            The neutral status.
        message : str
            cvxpy's status and the solver (or the exception).
        iterations : int or None
            The solver's iterations.
        solve_time : float
            Seconds in ``problem.solve``.
        """
        import cvxpy as cp

        self._call_time_limit = time_limit
        opts = self._call_options()
        verbose = opts.pop("verbose", self.verbose)
        start = time.perf_counter()
        try:
            problem.solve(solver=self.solver, warm_start=True, verbose=verbose, **opts)
        except cp.error.SolverError as exc:
            return Status.SOLVER_ERROR, f"SolverError: {exc}", None, time.perf_counter() - start
        wall = time.perf_counter() - start
        stats = problem.solver_stats
        iterations = None if stats is None or stats.num_iters is None else int(stats.num_iters)
        code = problem.status
        refined = _TIME_LIMIT_CODES.get(code) if isinstance(code, str) else None
        if (
            refined is not None
            and opts.get("time_limit", math.inf) < self.native._no_time_limit()
            and (iterations is None or iterations < opts.get(self.iteration_option, math.inf))
        ):
            code = refined
        return self.status_map.get(code, Status.UNKNOWN), f"{problem.status} ({self.solver})", iterations, wall

    def floor_call(self, qp: QP, warm_start: np.ndarray | None = None) -> Callable[[], Any]:
        """:func:`floor_call` for this backend: CVXPY's own per-step cost for a QP of this size.

        Parameters
        ----------
        qp : QP
            The problem whose numbers every call loads.
        warm_start : ndarray, shape (n,), optional
            Primal guess, set as the variable's value before every solve.

        Returns
        -------
        callable
            Takes no argument and returns what ``problem.solve`` returns.
        """
        return floor_call(self, qp, warm_start)

    def _reset(self) -> None:
        self._problem = None


class CvxpyClarabelBackend(CvxpyBackend):
    """Clarabel through CVXPY (tolerances as in :mod:`solvers.clarabel_`)."""

    name = "cvxpy-clarabel"
    solver = "CLARABEL"
    native = ClarabelBackend
    option_checks = ClarabelBackend.option_checks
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
    verifies_optimal = True  # polishing, as in solvers.osqp_ (see solvers.accuracy)
    native = OSQPBackend
    option_checks = OSQPBackend.option_checks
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
    native = PIQPBackend
    option_checks = PIQPBackend.option_checks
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
    """DAQP through CVXPY (``eps_abs`` is ``primal_tol``, as in :mod:`solvers.daqp_`).

    No time limit: CVXPY 1.9 forwards only the DAQP options in its
    ``ALLOWED_SOLVER_OPTS``, which do not include ``time_limit``.
    """

    name = "cvxpy-daqp"
    solver = "DAQP"
    native = DAQPBackend
    option_checks = MappingProxyType({k: v for k, v in DAQPBackend.option_checks.items() if k != "time_limit"})
    iteration_option = "iter_limit"
    extra_requirements = (("daqp", "daqp"),)
    default_eps_abs = 1e-9
    default_eps_rel = 0.0
    default_max_iter = 10000
    supports_time_limit = False

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return DAQPBackend._native_option_names() & _daqp_forwarded()

    def _solver_options(self) -> dict[str, Any]:
        return {"primal_tol": self.eps_abs, "iter_limit": self.max_iter} | self.settings


@functools.cache
def _daqp_forwarded() -> frozenset[str]:
    """The DAQP options that CVXPY passes on (it drops the others without a word)."""
    module = importlib.import_module("cvxpy.reductions.solvers.qp_solvers.daqp_qpif")
    return frozenset(module.DAQP.ALLOWED_SOLVER_OPTS)
