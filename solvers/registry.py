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

import importlib
from collections.abc import Callable
from typing import Any, Union

from .base import Backend, BackendBase
from .errors import BackendExistsError, UnknownBackendError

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
#: QPs (n = 20, one general row, all variables boxed, numbers changing),
#: median per-call time of ``solve`` on the update path, measured once with
#: the versions pinned in the project (see the package README):
#: daqp 21 us, proxqp 31 us, piqp 43 us, highs 85 us, osqp 90 us,
#: clarabel 180 us, cvxpy-daqp 1.0 ms, cvxpy-osqp 1.4 ms, cvxpy-clarabel
#: 1.4 ms, cvxpy-piqp 1.2 ms, cvxpy-proxqp 1.3 ms, cvxpy-highs 1.6 ms.
_BUILTINS: dict[str, str] = {
    "daqp": ".daqp_:DAQPBackend",
    "proxqp": ".proxqp_:ProxQPBackend",
    "piqp": ".piqp_:PIQPBackend",
    "highs": ".highs_:HiGHSBackend",
    "osqp": ".osqp_:OSQPBackend",
    "clarabel": ".clarabel_:ClarabelBackend",
    "cvxpy-daqp": ".cvxpy_:CvxpyDAQPBackend",
    "cvxpy-piqp": ".cvxpy_:CvxpyPIQPBackend",
    "cvxpy-proxqp": ".cvxpy_:CvxpyProxQPBackend",
    "cvxpy-osqp": ".cvxpy_:CvxpyOSQPBackend",
    "cvxpy-clarabel": ".cvxpy_:CvxpyClarabelBackend",
}

#: A registered user backend: a ready object, or a factory called with the options.
Registered = Union[Backend, Callable[..., Backend]]

# name -> (entry, is_factory), in registration order.
_USER: dict[str, tuple[Registered, bool]] = {}


def backend_class(name: str) -> type[BackendBase]:
    """The class of the built-in backend ``name`` (imports its module only).

    Raises
    ------
    UnknownBackendError
        If ``name`` is not a built-in backend.
    """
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
        :class:`~solvers.base.BackendBase`).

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
    TypeError
        If options are given for a registered backend object.
    """
    if name in _USER:
        entry, is_factory = _USER[name]
        if is_factory:
            return entry(**options)  # type: ignore[operator]
        if options:
            raise TypeError(
                f"backend {name!r} was registered as an object; options "
                f"{sorted(options)} cannot be applied to it"
            )
        return entry  # type: ignore[return-value]
    cls = backend_class(name)
    cls.check_installed()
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
    TypeError
        If ``backend`` is neither a backend object nor callable, or no name
        can be found.
    """
    is_factory = isinstance(backend, type) or not hasattr(backend, "solve")
    if is_factory and not callable(backend):
        raise TypeError(
            "backend must be an object with a solve(qp, warm_start=None) method, "
            f"or a class/factory returning one; got {type(backend).__name__}"
        )
    if not is_factory and not callable(getattr(backend, "solve")):
        raise TypeError("backend.solve must be callable")
    key = name if name is not None else getattr(backend, "name", None)
    if not isinstance(key, str) or not key:
        raise TypeError("pass name=... or give the backend a non-empty string attribute 'name'")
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
    """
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
