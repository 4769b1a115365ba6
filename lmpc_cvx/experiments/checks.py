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


def check_nmpc_available() -> None:
    """Raise before any run if the nonlinear reference cannot be built (CasADi missing).

    Raises
    ------
    BackendUnavailableError
        If CasADi is not installed; the message names the pip extra.
    """
    import importlib.util

    if importlib.util.find_spec("casadi") is None:
        raise BackendUnavailableError(
            "the nonlinear MPC reference needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]' (or leave it out)"
        )
