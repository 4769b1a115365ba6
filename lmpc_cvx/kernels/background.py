"""Kernels compiled in a second process while this one compiles others: a cold start on two cores.

Numba compiles one kernel at a time in a process (its compiler holds a global lock), and a
step's kernels cost seconds to compile where Numba's cache is empty (a fresh install, a new
machine, a cluster worker). Their compilations are independent when the step calls them by
address (:mod:`lmpc_cvx.kernels.linking`), so :func:`start` hands some of them to a second
Python process, which compiles them into the same cache (``NUMBA_CACHE_DIR``) while this
process compiles the others; :meth:`Compilation.wait` waits for it, after which the kernels
load from the cache as any cached kernel does.

A kernel goes to the second process only where that can save time and cannot change a result:

* the machine lets this process use two CPUs or more;
* the kernel is cached (``cache=True``) and is neither compiled in this process nor in the
  cache for these types (:func:`start` loads a cached one at once);
* ``LMPC_CVX_BACKGROUND_COMPILE`` is not ``0`` (set it to ``0`` to compile everything here).

The second process imports the kernels from the same ``sys.path`` and compiles the same source
for the same types, so its cache entries are the ones this process would write. Whatever it
does not leave in the cache (it failed, was killed, or the cache is not writable), this process
compiles itself when it asks for the kernel: the background only ever saves time.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Sequence
from typing import Any

from numba.core.caching import FunctionCache

#: The environment variable that turns the background compilation off (``0``).
SWITCH = "LMPC_CVX_BACKGROUND_COMPILE"
#: The second process's program: this process's ``sys.path`` first (read from stdin, so that it
#: imports the same source), then :func:`_main` (the jobs' types are unpickled on that path).
_BOOTSTRAP = f"import pickle, sys; sys.path[:] = pickle.load(sys.stdin.buffer); from {__name__} import _main; _main()"
#: The longest wait for the second process [s]; after it, it is stopped and this process compiles.
TIMEOUT = 300.0


def _cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _cached(kernel: Any, argtypes: tuple[Any, ...]) -> bool:
    """Whether ``kernel`` is compiled here for ``argtypes`` or loaded now from Numba's cache."""
    if tuple(argtypes) in kernel.overloads:
        return True
    if kernel._cache.load_overload(argtypes, kernel.targetctx) is None:
        return False
    kernel.compile(argtypes)  # load it into the dispatcher
    return True


class Compilation:
    """A second process compiling kernels into Numba's cache (or nothing to wait for).

    Parameters
    ----------
    process : subprocess.Popen or None
        The second process (``None``: nothing to wait for).
    names : tuple of str
        The kernels it compiles (``module.function``; empty when no process was started).
    """

    def __init__(self, process: subprocess.Popen[bytes] | None, names: tuple[str, ...]) -> None:
        self._process = process
        self.names = names

    def wait(self) -> bool:
        """Wait for the process (at most :data:`TIMEOUT`, then stop it); whether it compiled every kernel."""
        process, self._process = self._process, None
        if process is None:
            return not self.names
        try:
            return process.wait(timeout=TIMEOUT) == 0
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            return False


def start(jobs: Sequence[tuple[Any, tuple[Any, ...]]]) -> Compilation:
    """Start compiling ``jobs`` in a second process, those not compiled or cached yet.

    Parameters
    ----------
    jobs : sequence of (Dispatcher, tuple of numba types)
        The kernels and the argument types to compile them for.

    Returns
    -------
    Compilation
        Its :meth:`~Compilation.wait` returns once the kernels are in the cache (or the process
        gave up); with nothing to compile, or no second CPU, no process is started.
    """
    if os.environ.get(SWITCH, "1") == "0" or _cpus() < 2 or not sys.executable:
        return Compilation(None, ())
    todo = [
        (kernel, tuple(argtypes))
        for kernel, argtypes in jobs
        if isinstance(kernel._cache, FunctionCache) and not _cached(kernel, argtypes)
    ]
    if not todo:
        return Compilation(None, ())
    payload = pickle.dumps(list(sys.path)) + pickle.dumps(
        [(k.py_func.__module__, k.py_func.__name__, argtypes) for k, argtypes in todo]
    )
    process = subprocess.Popen(
        [sys.executable, "-c", _BOOTSTRAP],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    assert process.stdin is not None
    try:
        process.stdin.write(payload)
        process.stdin.close()
    except OSError:  # it died at start: this process compiles the kernels
        process.kill()
        process.wait()
        return Compilation(None, ())
    return Compilation(process, tuple(f"{k.py_func.__module__}.{k.py_func.__name__}" for k, _ in todo))


def _main() -> None:
    """The second process, once :data:`_BOOTSTRAP` set its ``sys.path``: compile each job read from stdin."""
    import importlib

    for module, name, argtypes in pickle.load(sys.stdin.buffer):
        getattr(importlib.import_module(module), name).compile(argtypes)
