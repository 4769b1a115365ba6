"""Backend registry: names -> backends.

Built-in backends are listed by name and import path; their modules import
only NumPy/SciPy, and the solver packages are probed with
:func:`importlib.util.find_spec` (no import) until a backend is created.
Users can plug in their own backends with :func:`register`.

The registry is a process-wide table and is not thread-safe to modify;
create backends once and give each controller its own instance (a backend
keeps solver state between calls).
"""

from __future__ import annotations

import functools
import importlib
import inspect
from collections.abc import Callable
from typing import Any

from .backend import Backend, BackendBase
from .errors import BackendExistsError, InvalidArgumentError, InvalidOptionError, UnknownBackendError

__all__ = [
    "all_backends",
    "available_backends",
    "backend_class",
    "backend_versions",
    "get_backend",
    "register",
    "unregister",
]

#: Built-in backends in order of preference, fastest first on small dense
#: QPs. Measured once: 200 QPs with n = 20 (dense P), one general row and
#: every variable boxed, same structure, all numbers changing (the update
#: path); median wall time of ``solve`` on a new QP object each call (so
#: including the QP's conversions), best of 6 runs on a 2-core VM
#: (daqp 0.11, piqp 0.7, osqp 1.1.3, proxsuite 0.8, clarabel 0.11.1,
#: highspy 1.16, cvxpy 1.9.3), in microseconds:
#: daqp 75, piqp 117, osqp 175, proxqp 272, clarabel 305, highs 851,
#: cvxpy-daqp 1888, cvxpy-piqp 2003, cvxpy-clarabel 2227, cvxpy-osqp 2294.
#: (Run-to-run spread was up to 2x; the order of the native backends was
#: stable, the cvxpy ones are within noise of each other.)
_BUILTINS: dict[str, str] = {
    "daqp": ".daqp_:DAQPBackend",
    "piqp": ".piqp_:PIQPBackend",
    "osqp": ".osqp_:OSQPBackend",
    "proxqp": ".proxqp_:ProxQPBackend",
    "clarabel": ".clarabel_:ClarabelBackend",
    "highs": ".highs_:HiGHSBackend",
    "hpipm": ".hpipm_:HPIPMBackend",
    "cvxpy-daqp": ".cvxpy_:CvxpyDAQPBackend",
    "cvxpy-piqp": ".cvxpy_:CvxpyPIQPBackend",
    "cvxpy-clarabel": ".cvxpy_:CvxpyClarabelBackend",
    "cvxpy-osqp": ".cvxpy_:CvxpyOSQPBackend",
}

#: A registered user backend: a ready object, or a factory called with the options.
Registered = Backend | Callable[..., Backend]

# name -> (entry, is_factory), in registration order.
_USER: dict[str, tuple[Registered, bool]] = {}


def backend_class(name: str) -> type[BackendBase]:
    """The class of the built-in backend ``name`` (imports its module only).

    Raises
    ------
    UnknownBackendError
        If ``name`` is not a built-in backend.
    InvalidArgumentError
        If ``name`` is not a string.
    """
    _check_name(name)
    try:
        path = _BUILTINS[name]
    except KeyError:
        raise UnknownBackendError(name, all_backends()) from None
    module_name, _, class_name = path.partition(":")
    cls: type[BackendBase] = getattr(importlib.import_module(module_name, __package__), class_name)
    return cls


def all_backends() -> list[str]:
    """Every known backend name, installed or not, built-ins first."""
    return list(_BUILTINS) + [name for name in _USER if name not in _BUILTINS]


def available_backends() -> list[str]:
    """Names of the usable backends, in order of preference.

    Built-ins whose packages are installed (probed without importing them),
    in the measured order of :data:`_BUILTINS`, then user-registered backends
    in registration order. A user backend registered under a built-in name
    takes that built-in's place.
    """
    names = []
    for name in _BUILTINS:
        if name in _USER or backend_class(name).is_installed():
            names.append(name)
    names.extend(name for name in _USER if name not in _BUILTINS)
    return names


def get_backend(name: str, **options: Any) -> Backend:
    """Create (or return) the backend ``name``.

    Parameters
    ----------
    name : str
        A name from :func:`all_backends`.
    **options
        Constructor options: ``eps_abs``, ``eps_rel``, ``max_iter``,
        ``time_limit``, ``verbose``, ``settings`` for the built-ins (see
        :class:`~solvers.BackendBase`).

    Returns
    -------
    Backend
        A new instance for a built-in or a registered factory (each
        controller owns its solver state); the object itself for a
        registered backend object.

    Raises
    ------
    UnknownBackendError
        If ``name`` is unknown; the message lists the known names.
    BackendNotInstalledError
        If a package the backend needs is missing; the message names the
        pip extra that installs it.
    InvalidOptionError
        If an option of a built-in is unknown or invalid, or a native
        setting in ``settings`` is (see :class:`~solvers.BackendBase`).
    InvalidArgumentError
        If ``name`` is not a string, if options are given for a registered
        backend object, or if a registered factory returns an object without
        a ``solve`` method.
    """
    _check_name(name)
    if name in _USER:
        entry, is_factory = _USER[name]
        if not is_factory:
            if options:
                raise InvalidArgumentError(
                    f"backend {name!r} was registered as an object; options {sorted(options)} cannot be applied to it"
                )
            return entry  # type: ignore[return-value]
        backend = entry(**options)  # type: ignore[operator]
        if not callable(getattr(backend, "solve", None)):
            raise InvalidArgumentError(
                f"the factory registered as {name!r} returned {backend!r}, which has no solve(qp) method"
            )
        return backend
    cls = backend_class(name)
    cls.check_installed()
    names = _option_parameters(cls)
    for key in options:
        if key not in names:
            raise InvalidOptionError(
                f"unknown option {key!r} for backend {name!r}; valid options: {', '.join(names)}"
                " (native solver settings go into settings={...})",
                option=key,
                backend=name,
                valid=names,
            )
    return cls(**options)


def register(backend: Registered, *, name: str | None = None, replace: bool = False) -> str:
    """Plug in a user backend.

    Parameters
    ----------
    backend : Backend, class or callable
        Either an object with a ``name`` and a ``solve(qp, warm_start=None)``
        method (:func:`get_backend` then returns this very object), or a class
        or zero-argument-compatible factory (:func:`get_backend` calls it with
        the options and returns the result).
    name : str, optional
        Registry key; defaults to ``backend.name``.
    replace : bool
        Allow replacing an existing backend (built-in or user) of that name.

    Returns
    -------
    str
        The name under which the backend was registered.

    Raises
    ------
    BackendExistsError
        If the name is taken and ``replace`` is false.
    InvalidArgumentError
        If ``backend`` is neither a backend object nor callable (or is a
        class without a ``solve`` method), if ``name`` is not a non-empty
        string, if no name is given and ``backend.name`` is not one, or if
        ``replace`` is not a bool. The message names the argument and
        its value.
    """
    if not isinstance(replace, bool):
        raise InvalidArgumentError(f"register(): replace must be a bool, got {replace!r}")
    is_factory = isinstance(backend, type) or not hasattr(backend, "solve")
    if is_factory and not callable(backend):
        raise InvalidArgumentError(
            "register(): backend must be an object with a solve(qp, warm_start=None) method, "
            f"or a class/factory returning one; got {backend!r} of type {type(backend).__name__}"
        )
    if isinstance(backend, type) and not callable(getattr(backend, "solve", None)):
        raise InvalidArgumentError(f"register(): the class backend={backend.__name__} has no solve(qp) method")
    if not is_factory and not callable(getattr(backend, "solve", None)):
        raise InvalidArgumentError(
            f"register(): backend.solve must be callable, got {getattr(backend, 'solve', None)!r} on {backend!r}"
        )
    key: Any = name
    if name is not None:
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError(f"register(): name must be a non-empty string, got {name!r}")
    else:
        key = getattr(backend, "name", None)
        if not isinstance(key, str) or not key:
            raise InvalidArgumentError(
                "register(): pass name=... or give the backend a non-empty string attribute 'name'; "
                f"backend={backend!r} has name={key!r}"
            )
    if not replace and (key in _USER or key in _BUILTINS):
        raise BackendExistsError(key)
    _USER[key] = (backend, is_factory)
    return key


def unregister(name: str) -> None:
    """Remove a user backend (a replaced built-in becomes visible again).

    Raises
    ------
    UnknownBackendError
        If no user backend has this name.
    InvalidArgumentError
        If ``name`` is not a string.
    """
    _check_name(name)
    if name not in _USER:
        raise UnknownBackendError(name, list(_USER))
    del _USER[name]


def backend_versions() -> dict[str, str | None]:
    """Installed versions of the packages behind each built-in backend.

    Returns
    -------
    dict
        Backend name -> version string (``"1.1.3"``; for cvxpy backends
        ``"cvxpy 1.9.3, osqp 1.1.3"``), or ``None`` if not installed.
    """
    return {name: backend_class(name).version() for name in _BUILTINS}


def _check_name(name: Any) -> None:
    if not isinstance(name, str):
        raise InvalidArgumentError(f"a backend name must be a string, got {name!r} of type {type(name).__name__}")


@functools.cache
def _option_parameters(cls: type) -> list[str]:
    """Names of the keyword-only constructor parameters of a built-in backend class."""
    return [p.name for p in inspect.signature(cls).parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY]
