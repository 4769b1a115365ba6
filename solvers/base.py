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
those methods (or via :meth:`BackendBase.module`), not at module level, so
that listing backends never imports a solver.

Optional hooks: ``_native_option_names`` (the names accepted in
``settings``; none by default), ``option_checks`` (ranges of the native
names the generic options map to), ``_probe_settings`` and
``_check_native_settings`` (apply the settings to a one-variable QP at
construction), ``_apply_time_limit`` (load the ``time_limit`` of one
:meth:`BackendBase.solve` call; set ``supports_time_limit = False`` when the
solver has none), ``_bare`` (the native per-step calls behind
:meth:`BackendBase.bare_call`) and ``_reset``. ``_solve`` may return the
native details in ``RawResult.extras``; a backend whose ``RawResult`` holds
only new arrays and a new extras dict sets ``fresh_results = True`` so that
they are not copied again.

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
"""

from __future__ import annotations

import difflib
import enum
import importlib
import importlib.metadata
import importlib.util
import math
import operator
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from types import MappingProxyType, ModuleType, SimpleNamespace
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from ._convert import point_arg
from .errors import BackendNotInstalledError, InvalidArgumentError, InvalidOptionError, UnsupportedError
from .qp import QP, QPSolution, QPStructure, Status

__all__ = ["Backend", "BackendBase", "LeanAnswer", "RawResult", "is_integer", "is_real", "scalar_fields"]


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


class RawResult(NamedTuple):
    """What a backend's ``_solve`` hands back to :meth:`BackendBase.solve`.

    ``code`` is looked up in the backend's ``status_map``. ``setup_time`` and
    ``solve_time`` override the wall-clock split measured by the base class
    when the backend knows better (the cvxpy backends do). ``extras`` holds
    the native solver's details (becomes :attr:`QPSolution.extras`).

    Nothing here is trusted: :meth:`BackendBase.solve` checks every field and
    turns a malformed one into a non-usable status with an explanation in the
    message, never into an exception. ``x`` must be a finite real vector of
    shape ``(n,)``; ``y`` and ``y_bounds`` must be real vectors of shapes
    ``(m,)`` and ``(n,)`` (a malformed one is dropped, with a note in the
    message, and the status is kept).
    """

    x: np.ndarray | None
    y: np.ndarray | None
    y_bounds: np.ndarray | None
    code: Any
    message: str
    iterations: int | None = None
    setup_time: float | None = None
    solve_time: float | None = None
    extras: Mapping[str, Any] | None = None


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


class BackendBase(ABC):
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
        (names as in the solver's own documentation; :meth:`option_names`
        lists them). They are checked here, at construction: an unknown name,
        a value of the wrong type, and a value that the native solver rejects
        when the settings are applied to a one-variable QP all raise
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
        self.eps_abs = _tolerance("eps_abs", self.default_eps_abs if eps_abs is None else eps_abs, self.name)
        self.eps_rel = _tolerance("eps_rel", self.default_eps_rel if eps_rel is None else eps_rel, self.name)
        if max_iter is None:
            max_iter = self.default_max_iter
        if not _is_count(max_iter):
            raise InvalidOptionError(
                f"max_iter must be a positive integer, got {max_iter!r}", option="max_iter", backend=self.name
            )
        self.max_iter = int(max_iter)
        if not _valid_seconds(time_limit):
            raise InvalidOptionError(
                f"time_limit must be a positive number of seconds or None, got {time_limit!r}",
                option="time_limit",
                backend=self.name,
            )
        limit = None if time_limit is None or math.isinf(time_limit) else float(time_limit)
        if limit is not None and not self.supports_time_limit:
            warnings.warn(
                f"backend {self.name!r} has no time limit; time_limit={time_limit} is ignored",
                UserWarning,
                stacklevel=2,
            )
        self.time_limit: float | None = limit
        if not (isinstance(verbose, (bool, np.bool_)) or (is_integer(verbose) and verbose in (0, 1))):
            raise InvalidOptionError(f"verbose must be a bool, got {verbose!r}", option="verbose", backend=self.name)
        self.verbose = bool(verbose)
        self.settings: dict[str, Any] = self._settings_arg(settings)
        self._check_settings()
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

    # ---------------------------------------------------------- settings
    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """Names accepted as keys of ``settings``, sorted.

        Read from the native solver where it exposes them (its settings
        object, its defaults or its option list), so this imports the solver
        package.

        Returns
        -------
        tuple of str
            The valid names; empty for a backend that takes no native settings.
        """
        return tuple(sorted(cls._native_option_names()))

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        """The valid native setting names (override; the default accepts none)."""
        return frozenset()

    @classmethod
    def _is_native_option(cls, name: str) -> bool:
        """Whether ``name`` is a valid native setting (override when the list is incomplete)."""
        return name in cls._native_option_names()

    def _check_native_settings(self) -> None:  # noqa: B027 - optional hook
        """Apply the native settings to a tiny native problem; raise :class:`InvalidOptionError` if rejected.

        Backends implement it with :meth:`_probe_settings` on the settings
        they would pass to the solver (derived options and ``settings``).
        """

    def _probe(self, values: Mapping[str, Any], owner: type[BackendBase] | None = None) -> None:
        """Run ``owner._probe_settings(values)`` (default: this class's), remembering accepted values.

        The probes are deterministic, so values of plain scalar types that a
        probe accepted once are not probed again in this process.
        """
        owner = type(self) if owner is None else owner
        key = _probe_key(owner, values)
        if key is not None and key in _PROBED:
            return
        owner._probe_settings(values, self.name)
        if key is not None:
            if len(_PROBED) >= _PROBED_MAX:
                _PROBED.clear()
            _PROBED[key] = None

    @classmethod  # noqa: B027 - optional hook
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Apply native ``values`` to a solver for a one-variable QP; raise :class:`InvalidOptionError`.

        A class method, so that a backend that reaches the same solver
        another way (the cvxpy backends) can reuse it; ``backend`` names the
        backend in the message.
        """

    @classmethod
    def _no_time_limit(cls) -> float:
        """The native ``time_limit`` value that means no limit."""
        return math.inf

    def _invalid(self, message: str, option: str | None = None) -> InvalidOptionError:
        """An :class:`InvalidOptionError` of this backend."""
        return InvalidOptionError(message, option=option, backend=self.name)

    def _settings_arg(self, settings: Any) -> dict[str, Any]:
        if settings is None:
            return {}
        if not isinstance(settings, Mapping):
            raise self._invalid(
                f"settings must be a mapping of native setting names to values, got {type(settings).__name__}"
            )
        for key in settings:
            if not isinstance(key, str):
                raise self._invalid(f"settings keys must be strings, got {key!r}")
        return dict(settings)

    def _check_settings(self) -> None:
        for key, value in self.settings.items():
            if not self._is_native_option(key):
                valid = self.option_names()
                close = difflib.get_close_matches(key, valid, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                listed = ", ".join(valid) if valid else f"none (backend {self.name!r} takes no native settings)"
                raise InvalidOptionError(
                    f"unknown setting {key!r} for backend {self.name!r}{hint}; valid settings: {listed}",
                    option=key,
                    backend=self.name,
                    valid=valid,
                )
            kind = self.option_checks.get(key)
            if kind is not None:
                test, requirement = _OPTION_CHECKS[kind]
                if not test(value):
                    raise self._invalid(
                        f"setting {key!r} of backend {self.name!r} must be {requirement}, got {value!r}", key
                    )
            elif isinstance(value, (float, np.floating)) and math.isnan(value):
                raise self._invalid(f"setting {key!r} of backend {self.name!r} must not be NaN", key)
        self._check_native_settings()

    # ----------------------------------------------------------- packages
    @classmethod
    def requirements(cls) -> tuple[tuple[str, str], ...]:
        """``(import name, pip extra)`` of every package the backend needs."""
        return ((cls.package, cls.extra), *cls.extra_requirements)

    @classmethod
    def missing_requirement(cls) -> tuple[str, str] | None:
        """The first ``(import name, extra)`` not installed, or ``None``.

        Uses :func:`importlib.util.find_spec`, which does not import.
        """
        for package, extra in cls.requirements():
            try:
                found = importlib.util.find_spec(package) is not None
            except (ImportError, ValueError):
                found = False
            if not found:
                return package, extra
        return None

    @classmethod
    def is_installed(cls) -> bool:
        """Whether every package the backend needs is installed."""
        return cls.missing_requirement() is None

    @classmethod
    def check_installed(cls) -> None:
        """Raise :class:`BackendNotInstalledError` if a package is missing."""
        missing = cls.missing_requirement()
        if missing is not None:
            raise BackendNotInstalledError(cls.name, *missing)

    @classmethod
    def version(cls) -> str | None:
        """Installed version(s) of the needed packages, ``None`` if missing.

        One package: its version (``"1.1.3"``). Several (cvxpy backends):
        ``"cvxpy 1.9.3, osqp 1.1.3"``.
        """
        versions = []
        for package, _ in cls.requirements():
            found = _distribution_version(package)
            if found is None:
                return None
            versions.append((package, found))
        if len(versions) == 1:
            return versions[0][1]
        return ", ".join(f"{p} {v}" for p, v in versions)

    @classmethod
    def module(cls, name: str | None = None) -> ModuleType:
        """Import and return the solver package (or the named module)."""
        try:
            return importlib.import_module(name or cls.package)
        except ImportError as exc:
            raise BackendNotInstalledError(cls.name, name or cls.package, cls.extra) from exc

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
            x0 = warm_start  # the usual case of _warm_start, inline (see there)
        else:
            x0 = _warm_start(qp, warm_start)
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
        if type(raw) is RawResult:
            try:
                sol = self._convert_usual(qp, raw, t1 - t0, t2 - t1, t0)
            except Exception:  # e.g. a producer's odd matrix type: the checked path explains
                sol = None
            if sol is not None:
                return sol
        return self._finish(qp, raw, t1 - t0, t2 - t1, t0)

    def resolve(self, qp: QP, warm_start: np.ndarray | None = None) -> LeanAnswer | QPSolution:
        """:meth:`solve` for a hot loop: the usual answer as a :class:`LeanAnswer`.

        For a producer that builds one QP after another of one structure
        (:meth:`QP.trusted`) and needs only the primal solution: a QP of the
        structure the solver is set up for is loaded in place and solved
        exactly as :meth:`solve` does it (the same native calls with the same
        numbers, so the same answer), and a usable, well-formed, finite ``x``
        comes back as ``(x, status, iterations, message)``, without the
        objective, the duals, the timings or a :class:`QPSolution`. Anything
        else returns what :meth:`solve` would have returned: the first QP of
        a structure (it sets the solver up), a call after a solve with a
        ``time_limit``, a failure, a malformed answer (explained in the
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

        Returns
        -------
        LeanAnswer or QPSolution
            The lean answer when usable, else the full solution.
        """
        structure = qp.structure
        if (
            (structure is not self._structure and structure != self._structure)
            or self._loaded_time_limit is not None
            or (qp.lb is not None or qp.ub is not None) is not self._has_bounds
        ):
            return self.solve(qp, warm_start)  # set-up, a time limit to unload: the general path
        t0 = t1 = time.perf_counter()
        try:
            self._update(qp)
            self.updates += 1
            self._call_time_limit = None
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
        return self._finish(qp, raw, t1 - t0, t2 - t1, t0)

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

    def bare_call(self, qp: QP, warm_start: np.ndarray | None = None) -> Callable[[], Any]:
        """The native solver's own per-step work for ``qp``, as a function without arguments.

        Sets the native solver up for ``qp`` as a first :meth:`solve` would
        (counted in :attr:`setups`; the data are converted to the native
        layout once, here) and returns a function that does exactly what a
        hand-written loop on the solver's own API does per step for a QP of
        this structure: the native in-place update with these pre-converted
        arrays (and the warm start, where :meth:`solve` passes one on the
        update path), then the native solve call. It converts, checks and
        builds nothing, so timing it against :meth:`solve` on the same QP
        measures this package's overhead.

        The function owns copies of the data: later changes to the arrays of
        ``qp`` do not reach it. It drives the backend's native solver, so it
        shares that solver's state with later calls of :meth:`solve` on QPs
        of the same structure; a structure change sets :meth:`solve` up on a
        new native solver and leaves the function with the old one.

        Parameters
        ----------
        qp : QP
            The problem whose numbers every call loads.
        warm_start : ndarray, shape (n,), optional
            Primal guess, used as :meth:`solve` uses it.

        Returns
        -------
        callable
            Takes no argument and returns what the native solve call returns
            (see each backend's docstring).

        Raises
        ------
        InvalidArgumentError
            If ``qp`` is not a :class:`~solvers.qp.QP` or ``warm_start`` is
            not a finite real vector of shape ``(n,)``.
        UnsupportedError
            If the backend has no native per-step call (a backend that does
            not implement ``_bare``; the cvxpy backends, see
            :mod:`solvers.cvxpy_`).
        NativeSolverError
            If the native setup fails.
        """
        if not isinstance(qp, QP):
            raise InvalidArgumentError(f"qp must be a solvers.QP, got {type(qp).__name__}")
        x0 = None if warm_start is None else _warm_start(qp, warm_start)
        if type(self)._bare is BackendBase._bare:
            raise UnsupportedError(f"backend {self.name!r} has no bare native call")
        self.reset()
        try:
            self._new_setup(qp, qp.structure, x0)
            self._call_time_limit = None
            return self._bare(qp, x0)
        except Exception:
            self.reset()
            raise

    def bare_calls(
        self, qps: Sequence[QP], warm_starts: Sequence[np.ndarray | None] | None = None
    ) -> list[Callable[[], Any]]:
        """:meth:`bare_call` for QPs of one structure on one native solver: a function per QP.

        The native solver is set up for the first QP (as :meth:`bare_call` sets it up) and
        each function makes the native update with its own QP's numbers and the native solve,
        all on that one solver. Called in order, they are a hand-written loop over the QPs:
        each solve starts from what the one before left (the previous working set of an
        active-set solver, the previous iterate of a warm-started one), as in a closed loop,
        whereas a single :meth:`bare_call` called again and again re-solves a QP from its own
        answer.

        Parameters
        ----------
        qps : sequence of QP
            The problems, of one structure.
        warm_starts : sequence of ndarray or None, optional
            A primal guess per QP (or ``None``), used as :meth:`bare_call` uses it.

        Returns
        -------
        list of callable
            One function per QP, as :meth:`bare_call` returns it.

        Raises
        ------
        InvalidArgumentError
            If ``qps`` is empty, if an entry is not a :class:`~solvers.qp.QP` or has another
            structure than the first, or for a bad warm start (as :meth:`bare_call`).
        UnsupportedError, NativeSolverError
            As :meth:`bare_call`.
        """
        qps = list(qps)
        starts = [None] * len(qps) if warm_starts is None else list(warm_starts)
        if not qps or len(starts) != len(qps):
            raise InvalidArgumentError(
                f"qps must be a non-empty sequence with one warm start each, got {len(qps)} QPs "
                f"and {len(starts)} warm starts"
            )
        for i, qp in enumerate(qps):
            if not isinstance(qp, QP):
                raise InvalidArgumentError(f"qps[{i}] must be a solvers.QP, got {type(qp).__name__}")
            if qp.structure != qps[0].structure or qp.has_bounds != qps[0].has_bounds:
                raise InvalidArgumentError(f"qps[{i}] has another structure than qps[0]")
        calls = [self.bare_call(qps[0], starts[0])]
        try:
            for qp, start in zip(qps[1:], starts[1:]):
                x0 = None if start is None else _warm_start(qp, start)
                self._update(qp)  # the backend's arrays now hold this QP's numbers, which _bare copies
                calls.append(self._bare(qp, x0))
        except Exception:
            self.reset()
            raise
        return calls

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """The per-step native calls for ``qp``, just set up (see :meth:`bare_call`; override)."""
        raise UnsupportedError(f"backend {self.name!r} has no bare native call")

    def _finish(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        """Turn a :class:`RawResult` into a :class:`QPSolution`; never raises."""
        try:
            return self._convert(qp, raw, setup, solve, t0)
        except Exception as exc:  # last line of defence: a malformed answer must not propagate
            return QPSolution(
                status=Status.SOLVER_ERROR,
                setup_time=setup,
                solve_time=solve,
                backend=self.name,
                message=f"malformed solver answer ({type(exc).__name__}: {exc})",
                wall_time=time.perf_counter() - t0,
                qp=qp,
            )

    def _convert(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        if type(raw) is RawResult:
            try:
                sol = self._convert_usual(qp, raw, setup, solve, t0)
            except Exception:
                sol = None
            if sol is not None:
                return sol
        return self._convert_checked(qp, raw, setup, solve, t0)

    def _convert_usual(self, qp: QP, raw: RawResult, setup: float, solve: float, t0: float) -> QPSolution | None:
        """The usual well-formed answer as a solution, or ``None`` when anything is unusual.

        A usable status and exact types only (float64 vectors of the right
        shapes, a code of the type of the status table's keys, an ``int``
        count, a ``str`` message, a ``dict`` of extras, a finite ``x`` and
        objective); anything else, failures included, goes to
        :meth:`_convert_checked`, which also explains what is wrong.
        """
        x, y, y_bounds, code, message, iterations, setup_time, solve_time, extras = raw
        table = self.status_map
        keys = self._status_keys
        if keys[0] is not table:
            keys = self._status_keys = (table, _key_types(table))
        if type(code) not in keys[1]:
            return None
        status = table.get(code)
        q = qp.q
        n = q.shape[0]
        f64 = _FLOAT
        if (
            (status is not Status.OPTIMAL and status is not Status.OPTIMAL_INACCURATE)  # failures: the checked path
            or type(x) is not np.ndarray
            or x.shape != (n,)
            or not (x.dtype is f64 or x.dtype == f64)
        ):
            return None
        # x'x is finite exactly when x is (short of an overflow beyond 1e154) and, unlike
        # products with other numbers, raises no floating-point warning for inf or NaN.
        if not math.isfinite(x.dot(x)):
            return None
        P = qp.P
        objective = 0.5 * float(x.dot(P.dot(x) if type(P) is np.ndarray else P @ x)) + float(q.dot(x))
        if not math.isfinite(objective):
            return None
        fresh = self.fresh_results
        if y is not None:
            if type(y) is not np.ndarray or y.shape != (qp.A.shape[0],) or not (y.dtype is f64 or y.dtype == f64):
                return None
            if not fresh:
                y = y.copy()
        if qp.lb is None and qp.ub is None:
            y_bounds = None
        elif y_bounds is not None:
            if (
                type(y_bounds) is not np.ndarray
                or y_bounds.shape != (n,)
                or not (y_bounds.dtype is f64 or y_bounds.dtype == f64)
            ):
                return None
            if not fresh:
                y_bounds = y_bounds.copy()
        if not (
            (iterations is None or (type(iterations) is int and iterations >= 0))
            and type(message) is str
            and (setup_time is None or _is_duration(setup_time))
            and (solve_time is None or _is_duration(solve_time))
        ):
            return None
        if extras is None:
            extras = {}
        elif type(extras) is not dict:
            return None
        elif not fresh:
            extras = extras.copy()
        # Positional (half the cost of keywords here): x, y, y_bounds, status, iterations,
        # setup_time, solve_time, objective, backend, message, wall_time, extras, qp.
        return QPSolution(
            x if fresh else x.copy(),
            y,
            y_bounds,
            status,
            iterations,
            setup if setup_time is None else setup_time,
            solve if solve_time is None else solve_time,
            objective,
            self.name,
            message,
            time.perf_counter() - t0,
            extras,
            qp,
        )

    def _convert_checked(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        """Any answer, every field checked; what is malformed is explained in the message."""
        if not isinstance(raw, RawResult):
            return QPSolution(
                status=Status.SOLVER_ERROR,
                setup_time=setup,
                solve_time=solve,
                backend=self.name,
                message=f"malformed solver answer: _solve returned {type(raw).__name__}, not a RawResult",
                wall_time=time.perf_counter() - t0,
                qp=qp,
            )
        problems: list[str] = []
        status, problem = self._status_of(raw.code)
        if problem:
            problems.append(problem)
        usable = status.is_usable
        x, problem, failure = _result_vector(raw.x, qp.n, "x", strict=usable)
        if problem:
            problems.append(problem)
            if usable:
                status = failure
        if x is None and status.is_usable:
            status = Status.SOLVER_ERROR
            problems.append("the solver reported success but returned no x")
        y, problem, _ = _result_vector(raw.y, qp.m, "y", strict=usable, finite=False)
        if problem:
            problems.append(problem)
        y_bounds = None
        if qp.has_bounds:
            y_bounds, problem, _ = _result_vector(raw.y_bounds, qp.n, "y_bounds", strict=usable, finite=False)
            if problem:
                problems.append(problem)
        iterations, problem = _count(raw.iterations)
        if problem:
            problems.append(problem)
            if status.is_usable:
                status = Status.SOLVER_ERROR
        setup_time, problem = _duration(raw.setup_time, setup, "setup_time")
        if problem:
            problems.append(problem)
        solve_time, problem = _duration(raw.solve_time, solve, "solve_time")
        if problem:
            problems.append(problem)
        extras: dict[str, Any] = {}
        if isinstance(raw.extras, (dict, Mapping)):
            extras = dict(raw.extras)
        elif raw.extras is not None:
            problems.append(f"extras of type {type(raw.extras).__name__} ignored (not a mapping)")
        # x is finite and so is the QP's data: only an overflow could warn here.
        objective = None if x is None else float(0.5 * x @ (qp.P @ x) + qp.q @ x)
        message = raw.message if isinstance(raw.message, str) else str(raw.message)
        if problems:
            note = "; ".join(problems)
            message = f"{message} [{note}]" if message else note
        return QPSolution(
            x=x,
            y=y,
            y_bounds=y_bounds,
            status=status,
            iterations=iterations,
            setup_time=setup_time,
            solve_time=solve_time,
            objective=objective,
            backend=self.name,
            message=message,
            wall_time=time.perf_counter() - t0,
            extras=extras,
            qp=qp,
        )

    def _status_of(self, code: Any) -> tuple[Status, str | None]:
        """Look ``code`` up in :attr:`status_map` (and say what is wrong when it is not there)."""
        table = self.status_map
        key_types = _key_types(table)
        if type(code) in key_types:  # the common case: exact type of the keys
            status = table.get(code)
            if status is not None:
                return status, None
        elif key_types and not any(_is_instance_of_key_type(code, t) for t in key_types):
            keyed_by = ", ".join(sorted(t.__name__ for t in key_types))
            return Status.SOLVER_ERROR, (
                f"status code {code!r} has the unexpected type {type(code).__name__} "
                f"(the status table of backend {self.name!r} is keyed by {keyed_by})"
            )
        try:
            status = table.get(code)
        except TypeError:  # unhashable
            return Status.SOLVER_ERROR, f"status code {code!r} of type {type(code).__name__} is not hashable"
        if status is None:
            return Status.UNKNOWN, f"status code {code!r} is not in the status table of backend {self.name!r}"
        return status, None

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

    def _apply_time_limit(self, seconds: float | None) -> None:  # noqa: B027 - optional hook
        """Load the time limit of the current solve into the set-up solver.

        Called before ``_solve`` by backends with :attr:`supports_time_limit`
        whenever a call gives a ``time_limit`` or the previous call did.
        ``seconds`` is the limit for this call, or ``None`` for the
        configured one (constructor and ``settings``). The default does
        nothing: backends that pass options on every solve read
        ``self._call_time_limit`` instead.
        """

    def _reset(self) -> None:  # noqa: B027 - optional hook, nothing to drop by default
        """Drop the solver object (override to release native resources)."""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(eps_abs={self.eps_abs:g}, eps_rel={self.eps_rel:g}, "
            f"max_iter={self.max_iter}, time_limit={self.time_limit}, verbose={self.verbose})"
        )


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

_REALS = (int, float, np.integer, np.floating)
_FLOAT = np.dtype(float)
_NDARRAY = np.ndarray
_INTEGERS = (int, np.integer)
_BOOLS = (bool, np.bool_)


def is_real(value: Any) -> bool:
    """A real number that is not a bool (Python and NumPy scalars)."""
    return isinstance(value, _REALS) and not isinstance(value, _BOOLS)


def is_integer(value: Any) -> bool:
    """An integer that is not a bool (Python and NumPy integers)."""
    return isinstance(value, _INTEGERS) and not isinstance(value, _BOOLS)


def _is_count(value: Any) -> bool:
    return is_integer(value) and value >= 1


#: Checks that :attr:`BackendBase.option_checks` can name: kind -> (test, requirement).
_OPTION_CHECKS: Mapping[str, tuple[Callable[[Any], bool], str]] = MappingProxyType(
    {
        "tolerance": (lambda v: is_real(v) and math.isfinite(v) and v >= 0, "a finite number >= 0"),
        "iterations": (_is_count, "a positive integer"),
        "seconds": (lambda v: is_real(v) and v > 0, "a positive number of seconds"),
        "seconds_or_zero": (lambda v: is_real(v) and v >= 0, "a number of seconds >= 0"),
    }
)


def _tolerance(name: str, value: Any, backend: str) -> float:
    if not is_real(value):
        raise InvalidOptionError(f"{name} must be a number, got {value!r}", option=name, backend=backend)
    if not (math.isfinite(value) and value >= 0):
        raise InvalidOptionError(f"{name} must be finite and >= 0, got {value!r}", option=name, backend=backend)
    return float(value)


def _valid_seconds(value: Any) -> bool:
    """Whether ``value`` is a valid time limit: ``None`` or a positive number (``inf`` included)."""
    return value is None or (is_real(value) and value > 0)


def _is_float64(dtype: np.dtype) -> bool:
    # Built-in dtypes are singletons, but an unpickled array may carry an equal copy.
    return dtype is _FLOAT or dtype == _FLOAT


def _is_duration(value: Any) -> bool:
    """A reported duration that :func:`_duration` accepts as it is (a plain ``float``)."""
    return type(value) is float and value >= 0 and math.isfinite(value)


def _warm_start(qp: QP, warm_start: Any) -> np.ndarray | None:
    if warm_start is None:
        return None
    if type(warm_start) is np.ndarray and warm_start.shape == (qp.q.shape[0],) and _is_float64(warm_start.dtype):
        # ws'ws is finite exactly when ws is, without a warning for inf or NaN (an
        # overflow, beyond 1e154, only sends the point the long way). The point is
        # only read during the call (the native solvers copy it): it is not copied.
        if math.isfinite(warm_start.dot(warm_start)):
            return warm_start
    x0 = point_arg("warm_start", warm_start, qp.n)
    if not np.all(np.isfinite(x0)):
        raise InvalidArgumentError("warm_start must be finite")
    return x0


#: Settings accepted by a probe: (backend class, sorted (key, type, value) items) -> None.
_PROBED: dict[tuple[Any, ...], None] = {}
_PROBED_MAX = 512
_PLAIN = (bool, int, float, str, type(None))


def _probe_key(owner: type, values: Mapping[str, Any]) -> tuple[Any, ...] | None:
    """A hashable key for ``values`` if all are plain scalars (or enumerations), else ``None``."""
    items = []
    for key, value in values.items():
        if not (type(value) in _PLAIN or isinstance(value, enum.Enum) or hasattr(type(value), "__members__")):
            return None
        items.append((key, type(value), value))
    items.sort(key=lambda item: item[0])
    try:
        hash(tuple(items))
    except TypeError:
        return None
    return (owner, tuple(items))


#: id(status table) -> (table, types of its keys); the table is kept so that its id stays unique.
_KEY_TYPES: dict[int, tuple[Mapping[Any, Status], frozenset[type]]] = {}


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


def _usable_codes(table: Mapping[Any, Status]) -> tuple[Mapping[Any, Status], frozenset[type], dict[Any, Status]]:
    """``table``, the types of its keys and its codes of a usable answer (OPTIMAL, OPTIMAL_INACCURATE)."""
    usable: dict[Any, Status] = {
        code: status for code, status in table.items() if status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)
    }
    return table, _key_types(table), usable


def _key_types(table: Mapping[Any, Status]) -> frozenset[type]:
    entry = _KEY_TYPES.get(id(table))
    if entry is None or entry[0] is not table:
        entry = (table, frozenset(type(key) for key in table))
        _KEY_TYPES[id(table)] = entry
    return entry[1]


def _is_instance_of_key_type(code: Any, key_type: type) -> bool:
    if isinstance(code, (bool, np.bool_)):
        return issubclass(key_type, (bool, np.bool_))
    if issubclass(key_type, int) and not issubclass(key_type, bool):
        return isinstance(code, (int, np.integer))
    return isinstance(code, key_type)


def _result_vector(
    value: Any, size: int, name: str, *, strict: bool, finite: bool = True
) -> tuple[np.ndarray | None, str | None, Status]:
    """A solver's vector as a float array of shape ``(size,)``, or ``None`` and what is wrong.

    Returns ``(array, None, _)`` on success, ``(None, None, _)`` for a missing
    vector, and ``(None, problem, status)`` otherwise, where ``status`` is
    :attr:`Status.NUMERICAL_ERROR` for non-finite (checked only with
    ``finite``) or complex values and :attr:`Status.SOLVER_ERROR` for
    anything else. A complex array whose imaginary part is exactly zero is
    accepted as its real part. Non-finite values are reported only when
    ``strict`` (the solver claimed success): solvers commonly return NaN
    points with a failure status.
    """
    if value is None:
        return None, None, Status.SOLVER_ERROR
    if type(value) is np.ndarray and value.dtype == _FLOAT and value.shape == (size,):  # the usual case
        if not finite or np.isfinite(value).all():
            return value.copy(), None, Status.OPTIMAL
        return None, (f"{name} is not finite" if strict else None), Status.NUMERICAL_ERROR
    try:
        arr = np.asarray(value)
        if arr.dtype.kind == "O":  # e.g. a list of NumPy scalars: let NumPy infer the type
            arr = np.array(arr.tolist())
    except Exception as exc:
        return None, f"{name} could not be read as an array ({type(exc).__name__}: {exc})", Status.SOLVER_ERROR
    if arr.shape != (size,):
        return None, f"{name} has shape {arr.shape}, expected ({size},)", Status.SOLVER_ERROR
    if arr.dtype.kind == "c":
        imag = np.abs(arr.imag)
        if np.any(imag != 0):  # NaN counts as nonzero
            return None, f"{name} is complex (max |imag| = {np.nanmax(imag):.3g})", Status.NUMERICAL_ERROR
        arr = arr.real
    if arr.dtype.kind not in "biuf":
        return None, f"{name} has dtype {arr.dtype}, not real numbers", Status.SOLVER_ERROR
    out = np.array(arr, dtype=float)
    if finite and not np.isfinite(out).all():
        return None, (f"{name} is not finite" if strict else None), Status.NUMERICAL_ERROR
    return out, None, Status.OPTIMAL


def _count(value: Any) -> tuple[int | None, str | None]:
    """An iteration count as an int (``None`` stays ``None``), or what is wrong with it."""
    if value is None:
        return None, None
    if is_integer(value) and value >= 0:
        return int(value), None
    if is_real(value) and math.isfinite(value) and value >= 0 and float(value).is_integer():
        return int(value), None
    return None, f"iterations {value!r} is not a non-negative integer"


def _duration(value: Any, measured: float, name: str) -> tuple[float, str | None]:
    """A reported duration in seconds, or the measured one (and why) when unusable."""
    if value is None:
        return measured, None
    if is_real(value) and math.isfinite(value) and value >= 0:
        return float(value), None
    return measured, f"{name} {value!r} ignored"


def scalar_fields(obj: Any, names: Iterable[str] | None = None) -> dict[str, Any]:
    """The scalar public fields of a native info object (or mapping).

    Parameters
    ----------
    obj : object or mapping
        E.g. a solver's info object; a mapping is read by key.
    names : iterable of str, optional
        The fields to read; default: every public attribute (or key) whose
        value is a scalar.

    Returns
    -------
    dict
        Field -> bool, int, float or str. Enumerations become their name;
        arrays, methods and other objects are left out.

    Notes
    -----
    Called on every solve, so it is kept cheap: the public fields of an
    object's type are listed (with :func:`dir`) once and then read with one
    :func:`operator.attrgetter`, and values of the plain scalar types are
    taken as they are.
    """
    if type(obj) is dict and names is None:  # the usual case, in one pass
        items: Iterable[tuple[str, Any]] = obj.items()
    else:
        items = zip(*_keys_and_values(obj, names), strict=True)
    out: dict[str, Any] = {}
    for key, value in items:
        if type(value) in _PLAIN_SCALARS:
            out[key] = value
        else:
            scalar = _scalar(value)
            if scalar is not None:
                out[key] = scalar
    return out


def _keys_and_values(obj: Any, names: Iterable[str] | None) -> tuple[list[str], list[Any]]:
    """The fields of ``obj`` that :func:`scalar_fields` reads, and their values."""
    if type(obj) is dict or isinstance(obj, Mapping):
        if names is None:
            keys = list(obj)
            values = [obj[k] for k in keys]
        else:
            keys = [k for k in names if k in obj]
            values = [obj[k] for k in keys]
    elif type(obj) is SimpleNamespace and names is None:
        fields = vars(obj)
        keys = _namespace_keys(tuple(fields))
        values = [fields[k] for k in keys]
    else:
        keys, values = _read_fields(obj, names)
    return keys, values


#: Values taken as they are by :func:`scalar_fields`.
_PLAIN_SCALARS = frozenset({bool, int, float, str})
#: (type, names or None) -> (field names, their attrgetter), for :func:`_read_fields`.
_READERS: dict[tuple[type, tuple[str, ...] | None], tuple[list[str], Callable[[Any], Any]]] = {}
#: Keys of a SimpleNamespace (in insertion order) -> its public keys, sorted as dir() sorts them.
_NAMESPACE_KEYS: dict[tuple[str, ...], list[str]] = {}


def _namespace_keys(fields: tuple[str, ...]) -> list[str]:
    keys = _NAMESPACE_KEYS.get(fields)
    if keys is None:
        keys = sorted(k for k in fields if not k.startswith("_"))
        if len(_NAMESPACE_KEYS) < _PROBED_MAX:
            _NAMESPACE_KEYS[fields] = keys
    return keys


def _read_fields(obj: Any, names: Iterable[str] | None) -> tuple[list[str], list[Any]]:
    """Field names and values of ``obj``: ``names``, or its scalar public attributes (listed once per type)."""
    wanted = None if names is None else (names if type(names) is tuple else tuple(names))
    entry = _READERS.get((type(obj), wanted))
    if entry is None:
        if wanted is None:
            keys = [k for k in dir(obj) if not k.startswith("_") and _scalar(getattr(obj, k, None)) is not None]
        else:
            keys = list(wanted)
        entry = (keys, operator.attrgetter(*keys) if keys else lambda _: ())
        _READERS[(type(obj), wanted)] = entry
    keys, getter = entry
    try:
        got = getter(obj)
    except AttributeError:  # e.g. a field that this instance lacks
        return keys, [getattr(obj, k, None) for k in keys]
    return keys, [got] if len(keys) == 1 else list(got)


def _scalar(value: Any) -> bool | int | float | str | None:
    if type(value) in _PLAIN_SCALARS:
        return value
    if type(value) is np.ndarray:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    if hasattr(type(value), "__members__"):  # pybind11 / nanobind enumerations
        label = getattr(value, "name", None)
        if isinstance(label, str):
            return label
    return None


def _distribution_version(package: str) -> str | None:
    """Version of the distribution that provides the import name ``package``."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        pass
    for dist in importlib.metadata.packages_distributions().get(package, []):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None
