"""The :class:`Backend` protocol and :class:`BackendBase`, the base of the built-ins.

A backend turns a :class:`~solvers.qp.QP` into a :class:`~solvers.qp.QPSolution`.
Built-in backends keep their solver object between calls: when the next QP
has the same :attr:`~solvers.qp.QP.structure` they update its numbers in
place, otherwise they set the solver up anew. Solver failures never raise:
they come back as a :class:`~solvers.qp.Status`.

Writing a backend
-----------------
Subclass :class:`BackendBase`, set the class attributes (``name``,
``package``, ``extra``, ``status_map``, the defaults) and implement
``_setup``, ``_update`` and ``_solve``. Import the solver package inside
those methods (or via :meth:`~solvers.install.Installation.module`), not
at module level, so that listing backends never imports a solver.

Optional hooks: ``_native_option_names`` (the names accepted in
``settings``; none by default), ``option_checks`` (ranges of the native
names the generic options map to), ``_probe_settings`` and
``_check_native_settings`` (apply the settings to a one-variable QP at
construction), ``_apply_time_limit`` (load the ``time_limit`` of one
:meth:`BackendBase.solve` call; set ``supports_time_limit = False`` when the
solver has none), ``_bare`` (the native per-step calls behind
:meth:`~solvers.timing.BareCalls.bare_call`) and ``_reset``. ``_solve`` may
return the native details in ``RawResult.extras``; a backend whose
``RawResult`` holds only new arrays and a new extras dict sets
``fresh_results = True`` so that they are not copied again.

Per-step cost
-------------
:meth:`BackendBase.solve` runs once per control step on QPs of one
structure, so its own work is kept small. The built-in backends allocate the
arrays in their solver's layout at setup and refresh them in place from
each QP (:mod:`solvers._buffers`), then call the solver's update with these
values only; they keep no reference to a QP's arrays, which a producer may
reuse and mutate between calls. A well-formed answer (exact float64 arrays
of the right shapes, a known status code, plain scalars) is converted
without the checks of the general path, which still handles, and explains,
anything unusual.

:class:`BackendBase` holds this template (:meth:`~BackendBase.solve`,
:meth:`~BackendBase.resolve`, the hooks); its other jobs are its base
classes: :class:`~solvers.options.Options` (options and native settings),
:class:`~solvers.install.Installation` (packages and versions),
:class:`~solvers.answers.Answers` (the checked conversion of a
:class:`~solvers.RawResult`) and :class:`~solvers.timing.BareCalls`
(the bare native calls of the benchmarks).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from ._convert import warm_start_arg
from .accuracy import verified
from .answers import Answers, RawResult, _key_types, _usable_codes
from .errors import InvalidArgumentError
from .install import Installation
from .options import Options, _valid_seconds
from .qp import QP, QPSolution, QPStructure, Status
from .timing import BareCalls

__all__ = ["Backend", "BackendBase", "LeanAnswer", "RawResult", "all_finite"]


@runtime_checkable
class Backend(Protocol):
    """What :func:`solvers.registry.get_backend` returns.

    Attributes
    ----------
    name : str
        Registry key of the backend.
    """

    name: str

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve ``qp``, optionally starting from the primal point ``warm_start``.

        The built-in backends (:class:`BackendBase`) also take a keyword
        ``time_limit`` for one call; user backends need not.
        """
        ...  # pragma: no cover


class LeanAnswer(NamedTuple):
    """The usual answer of :meth:`BackendBase.resolve`: a usable, finite primal solution.

    ``x`` is a float64 vector of the QP's size with finite entries, owned by the
    caller; ``status`` is :attr:`Status.OPTIMAL` or :attr:`Status.OPTIMAL_INACCURATE`;
    ``iterations`` is the solver's count (``None`` when it reports none).
    """

    x: np.ndarray
    status: Status
    iterations: int | None
    message: str


class BackendBase(Options, Installation, Answers, BareCalls, ABC):
    """Common machinery of the built-in backends.

    Parameters
    ----------
    eps_abs, eps_rel : float, optional
        Absolute and relative tolerances, mapped to the solver's own settings
        (see each backend's docstring). ``None`` takes the backend's default
        (:attr:`default_eps_abs`, :attr:`default_eps_rel`), chosen so that a
        well-conditioned QP is solved to about 1e-6 relative accuracy or
        better.
    max_iter : int, optional
        Iteration limit; ``None`` takes :attr:`default_max_iter`.
    time_limit : float, optional
        Wall-clock limit in seconds for every solve; ``None`` (or ``inf``)
        means none. A backend whose solver has no time limit
        (:attr:`supports_time_limit` false) warns and ignores it. A single
        call can override it: see :meth:`solve`.
    verbose : bool
        Let the solver print its log.
    settings : mapping, optional
        Native settings applied last, overriding the ones derived above
        (names as in the solver's own documentation;
        :meth:`~solvers.options.Options.option_names` lists them). They are
        checked here, at construction: an unknown name, a value of the wrong
        type, and a value that the native solver rejects when the settings
        are applied to a one-variable QP all raise
        :class:`~solvers.errors.InvalidOptionError`. The native names that the
        options above map to (:attr:`option_checks`) must also satisfy the
        same ranges as those options, and no floating-point value may be NaN.

    Attributes
    ----------
    setups, updates : int
        How many solves set the solver up (first call, structure changes,
        recovery after an exception) and how many updated it in place.

    Raises
    ------
    BackendNotInstalledError
        If a package the backend needs is not installed.
    InvalidOptionError
        If an option is out of range or of the wrong type, or a native
        setting is unknown or invalid (a :class:`ValueError`).
    """

    #: Registry key (a class attribute of each backend).
    name: str
    #: Import name of the package the backend needs.
    package: ClassVar[str]
    #: Pip extra of lmpc-cvx that installs :attr:`package`.
    extra: ClassVar[str]
    #: Further ``(import name, extra)`` pairs needed (the cvxpy backends).
    extra_requirements: ClassVar[tuple[tuple[str, str], ...]] = ()
    #: Native status code -> Status; codes not in the table map to UNKNOWN.
    status_map: ClassVar[Mapping[Any, Status]] = MappingProxyType({})
    #: Whether an ``OPTIMAL`` answer that misses the tolerance is ``OPTIMAL_INACCURATE`` (:mod:`solvers.accuracy`)
    verifies_optimal: ClassVar[bool] = False
    default_eps_abs: ClassVar[float] = 1e-8
    default_eps_rel: ClassVar[float] = 1e-8
    default_max_iter: ClassVar[int] = 1000
    #: Whether the solver honours :attr:`time_limit` and the ``time_limit`` of :meth:`solve`.
    supports_time_limit: ClassVar[bool] = True
    #: Native setting name -> range check applied to a value given in ``settings``:
    #: ``"tolerance"`` (finite, >= 0), ``"iterations"`` (integer >= 1),
    #: ``"seconds"`` (> 0, ``inf`` allowed) or ``"seconds_or_zero"`` (>= 0).
    #: Lists the native names that ``eps_abs``, ``eps_rel``, ``max_iter`` and
    #: ``time_limit`` map to, so that ``settings`` cannot bypass their checks.
    option_checks: ClassVar[Mapping[str, str]] = MappingProxyType({})
    #: Whether the arrays and the extras of the ``RawResult`` that ``_solve``
    #: returns are new objects that nothing else refers to (not views of
    #: native memory that the next solve overwrites), so that the solution
    #: can take them without copying.
    fresh_results: ClassVar[bool] = False
    #: Whether ``_solve`` reads a primal ``warm_start`` (``False``: a hot loop may pass ``None``, making none).
    uses_warm_start: ClassVar[bool] = True

    def __init__(
        self,
        *,
        eps_abs: float | None = None,
        eps_rel: float | None = None,
        max_iter: int | None = None,
        time_limit: float | None = None,
        verbose: bool = False,
        settings: Mapping[str, Any] | None = None,
    ) -> None:
        self.check_installed()
        self._set_options(eps_abs, eps_rel, max_iter, time_limit, verbose, settings)
        #: Number of solver setups (first call and structure changes).
        self.setups = 0
        #: Number of in-place data updates (calls with an unchanged structure).
        self.updates = 0
        self._structure: QPStructure | None = None
        self._has_bounds: bool | None = None
        # The status table and the types of its keys (see _key_types).
        self._status_keys: tuple[Mapping[Any, Status], frozenset[type]] = (self.status_map, _key_types(self.status_map))
        # The same table, its key types and its codes of a usable answer (resolve's lean end).
        self._usable = _usable_codes(self.status_map)
        # Time limit of the current solve (None: as configured) and the one loaded in the solver.
        self._call_time_limit: float | None = None
        self._loaded_time_limit: float | None = None

    # --------------------------------------------------------------- solve
    def reset(self) -> None:
        """Forget the cached solver; the next :meth:`solve` sets up anew."""
        self._structure = None
        self._has_bounds = None
        self._loaded_time_limit = None
        self._reset()

    def solve(
        self,
        qp: QP,
        warm_start: np.ndarray | None = None,
        time_limit: float | None = None,
    ) -> QPSolution:
        """Solve ``qp``.

        Parameters
        ----------
        qp : QP
            The problem.
        warm_start : ndarray, shape (n,), optional
            Primal guess. Used by the solvers that can exploit one (see each
            backend's docstring); the others ignore it.
        time_limit : float, optional
            Wall-clock limit in seconds for this call only, overriding the
            constructor's ``time_limit`` (and a time limit in ``settings``);
            ``None`` keeps the configured one, ``inf`` means none for this
            call. It is loaded into the existing solver (no new setup). A
            backend without a native time limit (:attr:`supports_time_limit`
            false) ignores it, without a warning. A solve stopped by the limit
            returns :attr:`Status.TIME_LIMIT`.

        Returns
        -------
        QPSolution
            Never raises for a solver failure or a malformed native answer:
            see ``status`` and ``message``.

        Raises
        ------
        InvalidArgumentError
            If ``qp`` is not a :class:`~solvers.qp.QP`, if ``warm_start`` is
            not a finite real vector of shape ``(n,)``, or if ``time_limit``
            is not a positive number (a :class:`TypeError` and a
            :class:`ValueError`).
        """
        if type(qp) is not QP and not isinstance(qp, QP):
            raise InvalidArgumentError(f"qp must be a solvers.QP, got {type(qp).__name__}")
        if warm_start is None:
            x0 = None
        elif (
            type(warm_start) is np.ndarray
            and warm_start.shape == (qp.q.shape[0],)
            and (warm_start.dtype is _FLOAT or warm_start.dtype == _FLOAT)
            and math.isfinite(warm_start.dot(warm_start))
        ):
            x0 = warm_start  # the usual case of warm_start_arg, inline (see there)
        else:
            x0 = warm_start_arg(qp, warm_start)
        if time_limit is None:
            limit = None
        elif _valid_seconds(time_limit):
            limit = float(time_limit)
        else:
            raise InvalidArgumentError(f"time_limit must be a positive number of seconds or None, got {time_limit!r}")
        t0 = time.perf_counter()
        t1 = t0
        try:
            structure = qp.structure
            if (structure is self._structure or structure == self._structure) and (
                qp.lb is not None or qp.ub is not None
            ) is self._has_bounds:
                self._update(qp)
                self.updates += 1
            else:
                self._new_setup(qp, structure, x0)
            self._call_time_limit = limit
            if (limit is not None or self._loaded_time_limit is not None) and self.supports_time_limit:
                self._apply_time_limit(limit)
                self._loaded_time_limit = limit
            t1 = time.perf_counter()
            raw = self._solve(qp, x0)
        except Exception as exc:  # a solver crash must not propagate
            return self._crashed(qp, exc, t0, t1)
        t2 = time.perf_counter()
        sol = None
        if type(raw) is RawResult:
            try:
                sol = self._convert_usual(qp, raw, t1 - t0, t2 - t1, t0)
            except Exception:  # e.g. a producer's odd matrix type: the checked path explains
                sol = None
        if sol is None:
            sol = self._finish(qp, raw, t1 - t0, t2 - t1, t0)
        return verified(qp, sol, *self._accuracy()) if self.verifies_optimal else sol

    def resolve(
        self, qp: QP, warm_start: np.ndarray | None = None, time_limit: float | None = None
    ) -> LeanAnswer | QPSolution:
        """:meth:`solve` for a hot loop: the usual answer as a :class:`LeanAnswer`.

        For a producer that builds one QP after another of one structure
        (:meth:`QP.trusted`) and needs only the primal solution: a QP of the
        structure the solver is set up for is loaded in place and solved
        exactly as :meth:`solve` does it (the same native calls with the same
        numbers, so the same answer), and a usable, well-formed, finite ``x``
        comes back as ``(x, status, iterations, message)``, without the
        objective, the duals, the timings or a :class:`QPSolution`; a
        ``time_limit`` is loaded (a loaded one unloaded) as :meth:`solve` loads
        it. Anything else returns what :meth:`solve` would have returned: the
        first QP of a structure (it sets the solver up), a failure (a stop at
        the time limit included), a malformed answer (explained in the
        message). Never raises for a solver failure.

        Nothing is validated: ``qp`` must be a :class:`QP` and ``warm_start``
        ``None`` or a finite float64 vector of shape ``(n,)`` that the caller
        does not modify afterwards (a solver may keep it).

        Parameters
        ----------
        qp : QP
            The problem.
        warm_start : ndarray, shape (n,), optional
            Primal guess, used as :meth:`solve` uses it.
        time_limit : float, optional
            As :meth:`solve`'s (a positive number of seconds).

        Returns
        -------
        LeanAnswer or QPSolution
            The lean answer when usable, else the full solution.
        """
        structure, bounded = qp.structure, qp.lb is not None or qp.ub is not None
        same = structure is self._structure or structure == self._structure
        if not same or bounded is not self._has_bounds or (time_limit is not None and not _valid_seconds(time_limit)):
            return self.solve(qp, warm_start, time_limit)  # set-up, a bad time limit: the general path
        t0 = t1 = time.perf_counter()
        try:
            self._update(qp)
            self.updates += 1
            limit = self._call_time_limit = None if time_limit is None else float(time_limit)
            if (limit is not None or self._loaded_time_limit is not None) and self.supports_time_limit:
                self._apply_time_limit(limit)  # as solve loads and unloads it
                self._loaded_time_limit = limit
            t1 = time.perf_counter()
            split = _SPLIT.get(type(self))
            if split is None:
                split = _SPLIT[type(self)] = _splits_solve(type(self))
            if split:
                handle = self._run(qp, warm_start)
                x, code, message, iterations = self._primal(qp, handle)
            else:  # _solve overridden below the class that split it: _solve it is
                handle = self._solve(qp, warm_start)
                x, code, message, iterations = BackendBase._primal(self, qp, handle)
            usable = self._usable
            if usable[0] is not self.status_map:
                usable = self._usable = _usable_codes(self.status_map)
            if type(code) in usable[1]:
                status = usable[2].get(code)  # OPTIMAL or OPTIMAL_INACCURATE, else None
                if (
                    status is not None
                    and (not self.verifies_optimal or (split and self._meets_tolerance(handle)))
                    and type(x) is _NDARRAY
                    and x.shape == qp.q.shape
                    and (x.dtype is _FLOAT or x.dtype == _FLOAT)
                    and all_finite(x)  # compiled: a NumPy reduction costs more in a closed loop
                    and (iterations is None or (type(iterations) is int and iterations >= 0))
                    and type(message) is str
                ):
                    return LeanAnswer(x if self.fresh_results else x.copy(), status, iterations, message)
            raw = self._complete(qp, handle) if split else handle  # anything unusual: the whole answer, checked
        except Exception as exc:  # a solver crash must not propagate (as in solve)
            return self._crashed(qp, exc, t0, t1)
        t2 = time.perf_counter()
        sol = self._finish(qp, raw, t1 - t0, t2 - t1, t0)
        x = sol.x
        if self.verifies_optimal and verified(qp, sol, *self._accuracy()).status.is_usable and x is not None:
            return LeanAnswer(x, sol.status, sol.iterations, sol.message)  # checked: the usual answer
        return sol

    def _meets_tolerance(self, handle: Any) -> bool:  # optional hook: the answer in handle within tolerance?
        return False  # resolve then converts it whole and checks it (solvers.accuracy.verified)

    def _accuracy(self) -> tuple[float, float]:  # the absolute and relative tolerances checked
        return self.eps_abs, self.eps_rel

    def _crashed(self, qp: QP, exc: Exception, t0: float, t1: float) -> QPSolution:
        """The answer to an exception inside the solver: reset, and a SOLVER_ERROR naming it."""
        self.reset()
        t2 = time.perf_counter()
        return QPSolution(
            status=Status.SOLVER_ERROR,
            setup_time=t1 - t0,
            solve_time=t2 - t1,
            backend=self.name,
            message=f"{type(exc).__name__}: {exc}",
            wall_time=t2 - t0,
            qp=qp,
        )

    def _new_setup(self, qp: QP, structure: QPStructure, x0: np.ndarray | None) -> None:
        """Set the solver up anew for ``qp`` and remember its structure."""
        self._structure = None
        self._loaded_time_limit = None
        self._setup(qp, x0)
        self._structure = structure
        self._has_bounds = qp.has_bounds
        self.setups += 1

    # -------------------------------------------------- backend-specific
    @abstractmethod
    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        """Create the solver object for the structure of ``qp``."""

    @abstractmethod
    def _update(self, qp: QP) -> None:
        """Load the numbers of ``qp`` (same structure as the last setup)."""

    @abstractmethod
    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        """Run the solver on the loaded data."""

    # The three parts of ``_solve`` that :meth:`resolve` uses: the native solve, its primal
    # answer, the rest. A backend that splits its ``_solve`` so (``_solve`` then being
    # ``_complete(qp, _run(qp, warm_start))``) lets resolve skip reading duals and extras.
    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        """The native solve of :meth:`_solve`; returns what :meth:`_primal` and :meth:`_complete` read."""
        return self._solve(qp, warm_start)

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        """``(x, code, message, iterations)`` of the native answer, as :meth:`_complete` would give them.

        ``x`` under the contract of :attr:`fresh_results`; read without changing what
        :meth:`_complete` reads afterwards.
        """
        if type(handle) is RawResult:
            return handle.x, handle.code, handle.message, handle.iterations
        return None, None, None, None

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        """The whole :class:`RawResult` of the native answer (what :meth:`_solve` returns)."""
        return handle

    def _apply_time_limit(self, seconds: float | None) -> None:  # optional hook
        """Load the time limit of the current solve into the set-up solver.

        Called before ``_solve`` by backends with :attr:`supports_time_limit`
        whenever a call gives a ``time_limit`` or the previous call did.
        ``seconds`` is the limit for this call, or ``None`` for the
        configured one (constructor and ``settings``). The default does
        nothing: backends that pass options on every solve read
        ``self._call_time_limit`` instead.
        """

    def _reset(self) -> None:  # optional hook, nothing to drop by default
        """Drop the solver object (override to release native resources)."""

    def __repr__(self) -> str:
        options = f"eps_abs={self.eps_abs:g}, eps_rel={self.eps_rel:g}, max_iter={self.max_iter}"
        return f"{type(self).__name__}({options}, time_limit={self.time_limit}, verbose={self.verbose})"


# ---------------------------------------------------------------- helpers
def _all_finite_first(x: np.ndarray) -> bool:
    """:data:`all_finite`'s first call: it binds the compiled check (Numba's import stays out of ``import solvers``)."""
    global all_finite
    from ._compiled import all_finite as compiled

    all_finite = compiled
    return bool(compiled(x))


#: ``all_finite(x)``: whether every entry of a float64 vector is finite
#: (:func:`solvers._compiled.all_finite`, bound at the first call).
all_finite: Callable[[np.ndarray], bool] = _all_finite_first
_FLOAT, _NDARRAY = np.dtype(float), np.ndarray
#: backend class -> whether resolve may call its _run, _primal and _complete (see _splits_solve)
_SPLIT: dict[type, bool] = {}


def _splits_solve(cls: type) -> bool:
    """Whether ``cls`` solves through its own split ``_run``/``_primal``/``_complete``.

    True when the class that defines the ``_solve`` in use also defines ``_run`` (a built-in
    whose ``_solve`` is ``_complete(_run())``); False when ``_solve`` is overridden below it
    (a subclass changing the answer) or no class splits it: then :meth:`BackendBase.resolve`
    calls ``_solve``.
    """
    solve_owner = next(k for k in cls.__mro__ if "_solve" in k.__dict__)
    run_owner = next(k for k in cls.__mro__ if "_run" in k.__dict__)
    return run_owner is not BackendBase and solve_owner is run_owner
