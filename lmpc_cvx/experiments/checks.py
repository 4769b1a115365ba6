"""The checks of an experiment's arguments, made before any run: backends, steps, the NMPC.

:func:`~lmpc_cvx.experiments.bench.bench`, :func:`~lmpc_cvx.experiments.compare.compare` and
:func:`~lmpc_cvx.experiments.reproduce.reproduce` refuse a bad argument with one of these
before the first closed loop starts, and the command line checks its options with them.
"""

from __future__ import annotations

from collections.abc import Sequence

from .._validation import as_count
from ..errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError
from ..sim import MAX_STEPS


def check_backends(names: Sequence[str]) -> list[str]:
    """Check that every name is a known and installed QP backend, before any run.

    Parameters
    ----------
    names : sequence of str
        Backend names (see :func:`solvers.all_backends`).

    Returns
    -------
    list of str
        The names, in order.

    Raises
    ------
    InvalidArgumentError
        If ``names`` is a string, is empty or holds an empty or non-string name.
    UnknownBackendError
        If a name is not a known backend; the message lists the known ones.
    BackendUnavailableError
        If a backend's package is not installed; the message names the pip extra.
    """
    import solvers

    if isinstance(names, str):
        raise InvalidArgumentError(f"backends must be a sequence of names, not the string {names!r}")
    out = list(names)
    if not out:
        raise InvalidArgumentError("backends must name at least one backend, got none")
    known = solvers.all_backends()
    available = set(solvers.available_backends())
    for name in out:
        if not isinstance(name, str) or not name.strip():
            raise InvalidArgumentError(f"backends: invalid backend name {name!r}")
        if name not in known:
            raise UnknownBackendError(f"unknown backend {name!r}; known backends: {', '.join(known)}")
        if name not in available:
            try:
                solvers.get_backend(name)
            except ImportError as exc:
                raise BackendUnavailableError(str(exc)) from None
    return out


def check_steps(steps: int | None) -> int | None:
    """``steps`` checked: ``None`` (the scenario's) or an integer from 1 to :data:`~lmpc_cvx.sim.loop.MAX_STEPS`.

    Parameters
    ----------
    steps : int or None
        The number of steps.

    Returns
    -------
    int or None
        ``steps``.

    Raises
    ------
    InvalidArgumentError
        If ``steps`` is anything else.
    """
    if steps is None:
        return None
    n = as_count("steps", steps, minimum=1)
    if n > MAX_STEPS:
        raise InvalidArgumentError(f"steps must be an integer from 1 to {MAX_STEPS}, got {n}")
    return n


def check_nmpc_available(methods: Sequence[str] = ("ipopt",)) -> None:
    """Raise before any run if the nonlinear reference cannot be built (CasADi or a method's plugin missing).

    Parameters
    ----------
    methods : sequence of str
        The NLP methods that will run (see :func:`check_methods`).

    Raises
    ------
    BackendUnavailableError
        If CasADi is not installed (the message names the pip extra), or has no plugin of a method.
    """
    import importlib.util

    if importlib.util.find_spec("casadi") is None:
        raise BackendUnavailableError(
            "the nonlinear MPC reference needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]' (or leave it out)"
        )
    import casadi

    for method in methods:
        if not casadi.has_nlpsol(method):
            raise BackendUnavailableError(
                f"this CasADi ({getattr(casadi, '__version__', '?')}) has no {method!r} NLP solver: "
                "pip install 'casadi>=3.7' (or leave the method out)"
            )


def default_methods() -> list[str]:
    """The NMPC methods an experiment runs by default: IPOPT, and fatrop when CasADi has it.

    Returns
    -------
    list of str
        ``["ipopt", "fatrop"]``, or ``["ipopt"]`` without CasADi's fatrop plugin (or CasADi).
    """
    try:
        import casadi
    except ImportError:  # pragma: no cover - depends on the environment
        return ["ipopt"]
    return ["ipopt", "fatrop"] if casadi.has_nlpsol("fatrop") else ["ipopt"]


def check_methods(names: Sequence[str]) -> list[str]:
    """Check NMPC method names (:data:`~lmpc_cvx.control.nlp.METHODS`), before any run.

    Parameters
    ----------
    names : sequence of str
        NLP methods, e.g. ``["ipopt", "fatrop"]``.

    Returns
    -------
    list of str
        The names, in order, without repeats.

    Raises
    ------
    InvalidArgumentError
        If ``names`` is a string or is empty.
    UnknownNameError
        For a name that is not a method; the message lists the methods.
    """
    from ..control.nlp import METHODS
    from ..settings import check_name

    if isinstance(names, str):
        raise InvalidArgumentError(f"methods must be a sequence of names, not the string {names!r}")
    out = list(dict.fromkeys(names))
    if not out:
        raise InvalidArgumentError("methods must name at least one NMPC method, got none")
    for name in out:
        check_name("methods", name, METHODS)
    return out
