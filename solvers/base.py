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
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import math
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType, ModuleType
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .errors import BackendNotInstalledError
from .qp import QP, QPSolution, QPStructure, Status

__all__ = ["Backend", "BackendBase", "RawResult"]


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
        """Solve ``qp``, optionally starting from the primal point ``warm_start``."""
        ...  # pragma: no cover


class RawResult(NamedTuple):
    """What a backend's ``_solve`` hands back to :meth:`BackendBase.solve`.

    ``code`` is looked up in the backend's ``status_map``. ``setup_time`` and
    ``solve_time`` override the wall-clock split measured by the base class
    when the backend knows better (the cvxpy backends do).
    """

    x: np.ndarray | None
    y: np.ndarray | None
    y_bounds: np.ndarray | None
    code: Any
    message: str
    iterations: int | None = None
    setup_time: float | None = None
    solve_time: float | None = None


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
        Wall-clock limit in seconds; ``None`` means none. A backend whose
        solver has no time limit warns and ignores it.
    verbose : bool
        Let the solver print its log.
    settings : mapping, optional
        Native settings applied last, overriding the ones derived above
        (names as in the solver's own documentation).

    Attributes
    ----------
    setups, updates : int
        How many solves set the solver up (first call, structure changes,
        recovery after an exception) and how many updated it in place.

    Raises
    ------
    BackendNotInstalledError
        If a package the backend needs is not installed.
    ValueError
        If an option is out of range.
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
    #: Whether the solver honours :attr:`time_limit`.
    supports_time_limit: ClassVar[bool] = True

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
        self.eps_abs = _tolerance("eps_abs", self.default_eps_abs if eps_abs is None else eps_abs)
        self.eps_rel = _tolerance("eps_rel", self.default_eps_rel if eps_rel is None else eps_rel)
        if max_iter is None:
            max_iter = self.default_max_iter
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
        self.max_iter = int(max_iter)
        if time_limit is not None:
            if not (isinstance(time_limit, (int, float)) and time_limit > 0):
                raise ValueError(f"time_limit must be a positive number of seconds or None, got {time_limit!r}")
            if not self.supports_time_limit:
                warnings.warn(
                    f"backend {self.name!r} has no time limit; time_limit={time_limit} is ignored",
                    UserWarning,
                    stacklevel=2,
                )
        self.time_limit = None if time_limit is None else float(time_limit)
        self.verbose = bool(verbose)
        self.settings: dict[str, Any] = dict(settings or {})
        #: Number of solver setups (first call and structure changes).
        self.setups = 0
        #: Number of in-place data updates (calls with an unchanged structure).
        self.updates = 0
        self._structure: QPStructure | None = None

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
        self._reset()

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve ``qp``.

        Parameters
        ----------
        qp : QP
            The problem.
        warm_start : ndarray, shape (n,), optional
            Primal guess. Used by the solvers that can exploit one (see each
            backend's docstring); the others ignore it.

        Returns
        -------
        QPSolution
            Never raises for a solver failure: see ``status`` and ``message``.

        Raises
        ------
        TypeError
            If ``qp`` is not a :class:`~solvers.qp.QP`.
        ValueError
            If ``warm_start`` has the wrong shape or is not finite.
        """
        if not isinstance(qp, QP):
            raise TypeError(f"qp must be a solvers.QP, got {type(qp).__name__}")
        x0 = _warm_start(qp, warm_start)
        t0 = time.perf_counter()
        t1 = t0
        try:
            structure = qp.structure
            if structure == self._structure:
                self._update(qp)
                self.updates += 1
            else:
                self._structure = None
                self._setup(qp, x0)
                self._structure = structure
                self.setups += 1
            t1 = time.perf_counter()
            raw = self._solve(qp, x0)
        except Exception as exc:  # a solver crash must not propagate
            self.reset()
            t2 = time.perf_counter()
            return QPSolution(
                status=Status.SOLVER_ERROR,
                setup_time=t1 - t0,
                solve_time=t2 - t1,
                backend=self.name,
                message=f"{type(exc).__name__}: {exc}",
                wall_time=t2 - t0,
            )
        t2 = time.perf_counter()
        return self._finish(qp, raw, t1 - t0, t2 - t1, t0)

    def _finish(self, qp: QP, raw: RawResult, setup: float, solve: float, t0: float) -> QPSolution:
        status = self.status_map.get(raw.code, Status.UNKNOWN)
        x = _copy_or_none(raw.x)
        if x is not None and not np.all(np.isfinite(x)):
            if status.is_usable:
                status = Status.NUMERICAL_ERROR
            x = None
        y = _copy_or_none(raw.y)
        y_bounds = _copy_or_none(raw.y_bounds) if qp.has_bounds else None
        return QPSolution(
            x=x,
            y=y,
            y_bounds=y_bounds,
            status=status,
            iterations=None if raw.iterations is None else int(raw.iterations),
            setup_time=setup if raw.setup_time is None else raw.setup_time,
            solve_time=solve if raw.solve_time is None else raw.solve_time,
            objective=None if x is None else qp.objective(x),
            backend=self.name,
            message=raw.message,
            wall_time=time.perf_counter() - t0,
        )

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

    def _reset(self) -> None:  # noqa: B027 - optional hook, nothing to drop by default
        """Drop the solver object (override to release native resources)."""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(eps_abs={self.eps_abs:g}, eps_rel={self.eps_rel:g}, "
            f"max_iter={self.max_iter}, time_limit={self.time_limit}, verbose={self.verbose})"
        )


# ---------------------------------------------------------------- helpers
def _tolerance(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return float(value)


def _warm_start(qp: QP, warm_start: Any) -> np.ndarray | None:
    if warm_start is None:
        return None
    x0 = np.asarray(warm_start, dtype=float)
    if x0.shape != (qp.n,):
        raise ValueError(f"warm_start must have shape ({qp.n},), got {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError("warm_start must be finite")
    return x0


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


def _copy_or_none(a: Any) -> np.ndarray | None:
    return None if a is None else np.array(a, dtype=float)
