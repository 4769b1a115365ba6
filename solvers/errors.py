"""Exceptions raised by the :mod:`solvers` package.

Every exception that :mod:`solvers` raises on purpose derives from
:class:`SolverError`, so callers can catch all of them at once. Each one also
derives from the matching built-in exception (:class:`ValueError`,
:class:`TypeError`, :class:`ImportError`, :class:`RuntimeError`) so that
generic code keeps working.

Note that a *solver failure* (infeasible problem, iteration limit, crash of a
native library) is never raised: it is reported through
:attr:`solvers.qp.QPSolution.status`. The exceptions below are for programming
errors and for configuration problems.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "BackendExistsError",
    "BackendNotInstalledError",
    "InvalidArgumentError",
    "InvalidOptionError",
    "InvalidQPError",
    "NativeSolverError",
    "SolverError",
    "UnknownBackendError",
    "UnsupportedError",
]

#: Name of the distribution whose extras install the optional solvers.
DISTRIBUTION = "lmpc-cvx"


class SolverError(Exception):
    """Root of all exceptions raised by :mod:`solvers`."""


class InvalidQPError(SolverError, ValueError):
    """The data given to :class:`solvers.qp.QP` do not define a valid QP."""


class InvalidArgumentError(SolverError, TypeError, ValueError):
    """An argument of a :mod:`solvers` function or method is of the wrong kind.

    Raised for a ``qp`` that is not a :class:`solvers.qp.QP`, a badly shaped
    or non-finite ``warm_start``, a bad ``time_limit`` of a single solve, a
    point of the wrong shape given to a residual, and bad arguments of
    :func:`solvers.registry.register`. It derives from both
    :class:`TypeError` and :class:`ValueError`, so that ``except TypeError``
    and ``except ValueError`` clauses both catch it.
    """


class InvalidOptionError(SolverError, ValueError):
    """A backend option or native setting is unknown or has an invalid value.

    Raised when a backend is created (by its constructor or by
    :func:`solvers.registry.get_backend`), never by a solve.

    Parameters
    ----------
    message : str
        What is wrong.
    option : str, optional
        Name of the offending option or native setting, when known.
    backend : str, optional
        Name of the backend.
    valid : iterable of str, optional
        The names that would have been accepted (for an unknown name).

    Attributes
    ----------
    option : str or None
    backend : str or None
    valid : tuple of str
    """

    def __init__(
        self,
        message: str,
        *,
        option: str | None = None,
        backend: str | None = None,
        valid: Iterable[str] = (),
    ) -> None:
        self.option = option
        self.backend = backend
        self.valid = tuple(valid)
        super().__init__(message)


class NativeSolverError(SolverError, RuntimeError):
    """A native solver call reported a failure inside a backend.

    Raised inside :meth:`solvers.BackendBase.solve` and turned there into
    a :class:`solvers.qp.QPSolution` with status ``SOLVER_ERROR``: it does not
    reach the caller of ``solve``.
    """


class UnsupportedError(SolverError, NotImplementedError):
    """The backend does not offer the operation asked for.

    Raised by :meth:`solvers.timing.BareCalls.bare_call` of a backend without
    a native per-step call (the cvxpy backends and user backends that do not
    implement it).
    """


class UnknownBackendError(SolverError, ValueError):
    """No backend of this name is built in or registered.

    Parameters
    ----------
    name
        The name that was asked for.
    known
        Every name that would have been accepted.
    """

    def __init__(self, name: str, known: Iterable[str]) -> None:
        self.name = name
        self.known = tuple(known)
        listed = ", ".join(repr(k) for k in self.known) or "none"
        super().__init__(f"unknown backend {name!r}; known backends: {listed}")


class BackendNotInstalledError(SolverError, ImportError):
    """A known backend needs a Python package that is not installed.

    Parameters
    ----------
    backend
        Name of the backend, e.g. ``"osqp"``.
    package
        Import name of the missing package, e.g. ``"highspy"``.
    extra
        The pip extra of :data:`DISTRIBUTION` that installs it, e.g.
        ``"highs"``.
    """

    def __init__(self, backend: str, package: str, extra: str) -> None:
        self.backend = backend
        self.package = package
        self.extra = extra
        super().__init__(
            f'backend {backend!r} needs the package {package!r}: pip install "{DISTRIBUTION}[{extra}]"',
            name=package,
        )


class BackendExistsError(SolverError, ValueError):
    """:func:`solvers.registry.register` was asked to reuse a taken name.

    Parameters
    ----------
    name
        The backend name that is already taken.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        super().__init__(f"a backend named {name!r} already exists; pass replace=True to replace it")
