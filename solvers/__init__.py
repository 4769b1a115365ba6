"""Solver-neutral convex QP interface with interchangeable backends.

Build a :class:`QP`, pick a backend by name and solve::

    from solvers import QP, get_backend

    backend = get_backend("osqp")            # one instance per controller
    solution = backend.solve(QP(P, q, A, l, u, lb, ub))
    if solution.status.is_usable:
        z = solution.x

A backend keeps its solver between calls and updates the numbers in place
when the next QP has the same structure (sizes, sparsity patterns, which
bounds are finite). :func:`available_backends` lists the installed backends,
fastest first for small dense QPs. This package knows nothing about the
application that produces the QPs.

Solver failures come back as a :class:`Status`, never as an exception. Every
exception raised on purpose derives from :class:`SolverError`: for instance
:class:`InvalidOptionError` for an unknown or invalid option or native
setting (raised when the backend is created; ``BackendBase.option_names()``
lists the valid settings) and :class:`InvalidArgumentError` for a bad
argument.
"""

from __future__ import annotations

from typing import Any

from .answers import RawResult
from .backend import Backend, BackendBase, LeanAnswer
from .errors import (
    BackendExistsError,
    BackendNotInstalledError,
    InvalidArgumentError,
    InvalidOptionError,
    InvalidQPError,
    NativeSolverError,
    SolverError,
    UnknownBackendError,
    UnsupportedError,
)
from .extras import scalar_fields
from .qp import QP, QPSolution, QPStructure, Status
from .registry import (
    all_backends,
    available_backends,
    backend_versions,
    get_backend,
    register,
    unregister,
)
from .stages import Stages

__all__ = [
    "QP",
    "Backend",
    "BackendBase",
    "BackendExistsError",
    "BackendNotInstalledError",
    "InvalidArgumentError",
    "InvalidOptionError",
    "InvalidQPError",
    "LeanAnswer",
    "NativeSolverError",
    "QPSolution",
    "QPStructure",
    "RawResult",
    "SolverError",
    "Stages",
    "Status",
    "UnknownBackendError",
    "UnsupportedError",
    "all_backends",
    "available_backends",
    "backend_versions",
    "get_backend",
    "register",
    "scalar_fields",
    "solve_qp",
    "unregister",
]


def solve_qp(qp: QP, backend: str | Backend = "osqp", **options: Any) -> QPSolution:
    """Solve one QP with a fresh backend (convenience for one-off solves).

    Parameters
    ----------
    qp : QP
        The problem.
    backend : str or Backend
        A backend name (a new instance is created with ``options``) or a
        backend object (used as is; ``options`` must then be empty).
    **options
        Backend options (``eps_abs``, ``eps_rel``, ``max_iter``,
        ``time_limit``, ``verbose``, ``settings``).

    Returns
    -------
    QPSolution

    Raises
    ------
    InvalidArgumentError
        If ``backend`` is neither a name nor an object with a ``solve``
        method, or if ``options`` are given with a backend object.

    Notes
    -----
    In a loop, create the backend once with :func:`get_backend` instead, so
    that its solver is reused and updated in place.
    """
    if isinstance(backend, str):
        return get_backend(backend, **options).solve(qp)
    if not callable(getattr(backend, "solve", None)):
        raise InvalidArgumentError(f"backend must be a backend name or an object with a solve method, got {backend!r}")
    if options:
        raise InvalidArgumentError("options can only be given together with a backend name")
    return backend.solve(qp)
