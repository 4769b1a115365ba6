"""Kernels compiled in a second process while this one compiles others: a cold start on two cores.

Numba compiles one kernel at a time in a process (its compiler holds a global lock), and a
step's kernels cost seconds to compile where Numba's cache is empty (a fresh install, a new
machine, a cluster worker). Their compilations are independent when the step calls them by
address (:mod:`lmpc_cvx.kernels.linking`), so :func:`start` hands some of them to a second
Python process, which compiles them into the same cache (``NUMBA_CACHE_DIR``) while this
process compiles the others; :meth:`Compilation.wait` waits for it, after which the kernels
load from the cache as any cached kernel does.

A kernel goes to the second process only where that can save time and cannot change a result:

* the machine lets this process use two CPUs or more (its affinity, and a container's CPU
  quota), and the interpreter is a plain Python (not a frozen application);
* the kernel is cached (``cache=True``) and is neither compiled in this process nor in the
  cache for these types (:func:`start` loads a cached one at once);
* ``LMPC_CVX_BACKGROUND_COMPILE`` is not ``0`` (set it to ``0`` to compile everything here;
  a campaign's worker processes have it so, as they already use every CPU).

The second process touches Numba's cache for its jobs' kernels only: the kernels they call are
compiled there afresh, neither loaded from nor saved to the cache (Numba writes an entry's index
before its data, so a reader between the two could take an older version's data; this process
compiles the same helpers meanwhile). It imports the kernels from this process's ``sys.path``
and checks that they come from the same source files; this process loads the jobs' entries only
once it has exited. Whatever it does not leave in the cache (it failed, was stopped, or the
cache is not writable), this process compiles itself when it asks for the kernel, after a
warning: the background only ever saves time.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from numba.core.caching import FunctionCache
from numba.core.compiler_lock import global_compiler_lock

#: The environment variable that turns the background compilation off (``0``).
SWITCH = "LMPC_CVX_BACKGROUND_COMPILE"
#: The second process's program: this process's ``sys.path`` first (read from stdin, so that it
#: imports the same source), then :func:`_main` (the jobs' types are unpickled on that path).
_BOOTSTRAP = f"import pickle, sys; sys.path[:] = pickle.load(sys.stdin.buffer); from {__name__} import _main; _main()"
#: The longest wait for the second process [s]; after it, it is stopped and this process compiles.
TIMEOUT = 60.0
#: The second process's exit code when a kernel it imported is not from the source this process runs.
OTHER_SOURCE = 3


#: Where Linux's control groups (v2, then v1) give a CPU quota: ``(file, file of the period or None)``.
_QUOTAS = (
    ("/sys/fs/cgroup/cpu.max", None),
    ("/sys/fs/cgroup/cpu/cpu.cfs_quota_us", "/sys/fs/cgroup/cpu/cpu.cfs_period_us"),
)


def _quota(quotas: Sequence[tuple[str, str | None]] = _QUOTAS) -> float:
    """The CPUs a control group's quota allows this process (``inf`` without a quota, or where none is read).

    A container limited to one CPU (``docker run --cpus 1``) still shows the machine's CPUs to
    ``os.sched_getaffinity``; a second compiling process there would share the one CPU's time.
    """
    for quota_file, period_file in quotas:
        try:
            with open(quota_file) as f:
                fields = f.read().split()
            if period_file is not None:
                with open(period_file) as f:
                    fields.append(f.read().strip())
            if fields[0] in ("max", "-1"):
                return float("inf")
            quota, period = float(fields[0]), float(fields[1])
        except (OSError, IndexError, ValueError):
            continue
        return quota / period if period > 0.0 else float("inf")
    return float("inf")


def _cpus() -> float:
    """The CPUs this process may run on: its affinity, and a control group's quota."""
    try:
        count = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        count = os.cpu_count() or 1
    return min(float(count), _quota())


def _cached(kernel: Any, argtypes: tuple[Any, ...]) -> bool:
    """Whether ``kernel`` is compiled here for ``argtypes`` or in Numba's cache (then loaded as ``compile`` loads it).

    The steps of ``Dispatcher.compile`` on a cache hit, without its compiling on a miss.
    """
    sig = tuple(argtypes)
    with global_compiler_lock:
        if sig in kernel.overloads:
            return True
        cres = kernel._cache.load_overload(sig, kernel.targetctx)
        if cres is None:
            return False
        kernel._cache_hits[sig] += 1
        if not cres.objectmode:
            kernel.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
        kernel.add_overload(cres)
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

    def stop(self) -> None:
        """Stop the process, if any, and reap it (this process compiles what it was compiling)."""
        process, self._process = self._process, None
        if process is not None:
            process.kill()
            process.wait()

    def done(self) -> bool:
        """Whether the process has exited (or none was started): :meth:`wait` then returns at once."""
        return self._process is None or self._process.poll() is not None

    def wait(self) -> bool:
        """Wait for the process (at most :data:`TIMEOUT`, then stop it); whether it compiled every kernel.

        A process that failed or was stopped is reported by a :class:`RuntimeWarning` (this
        process then compiles its kernels when it needs them). An interruption of the wait
        stops it too.
        """
        process = self._process
        if process is None:
            return not self.names
        self._process = None
        try:
            code = process.wait(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            code = None
        except BaseException:  # an interrupt: no process left behind
            process.kill()
            process.wait()
            raise
        if code is None:
            process.kill()
            process.wait()
        if code != 0:
            why = f"exit code {code}" if code is not None else f"stopped after {TIMEOUT:g} s"
            warnings.warn(
                f"the background compilation of {', '.join(self.names)} failed ({why}): this process compiles them",
                RuntimeWarning,
                stacklevel=2,
            )
        return code == 0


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
    off = os.environ.get(SWITCH, "1") == "0" or getattr(sys, "frozen", False) or not sys.executable
    if off or _cpus() < 2:
        return Compilation(None, ())
    todo = [
        (kernel, tuple(argtypes))
        for kernel, argtypes in jobs
        if isinstance(getattr(kernel, "_cache", None), FunctionCache) and not _cached(kernel, argtypes)
    ]
    if not todo:
        return Compilation(None, ())
    described = [(k.py_func.__module__, k.py_func.__name__, k.py_func.__code__.co_filename, a) for k, a in todo]
    payload = pickle.dumps(list(sys.path)) + pickle.dumps(described)
    try:
        process = subprocess.Popen(
            [sys.executable, "-c", _BOOTSTRAP],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env={**os.environ, SWITCH: "0"},  # it never starts one of its own
        )
    except OSError:  # no process: this one compiles the kernels
        return Compilation(None, ())
    assert process.stdin is not None
    try:
        process.stdin.write(payload)
        process.stdin.close()
    except OSError:  # it died at start
        process.kill()
        process.wait()
        return Compilation(None, ())
    return Compilation(process, tuple(f"{module}.{name}" for module, name, _, _ in described))


def _main() -> None:
    """The second process, once :data:`_BOOTSTRAP` set its ``sys.path``: compile each job read from stdin.

    Exits with :data:`OTHER_SOURCE` when a kernel's source file is not the one the first process
    runs. Numba's cache is used for the jobs' kernels only, from before the jobs are read (importing the
    package compiles nothing).
    """
    import importlib

    mine: set[Any] = set()  # the jobs' Python functions, once imported
    load, save = FunctionCache.load_overload, FunctionCache.save_overload

    def load_mine(self: Any, sig: Any, target_context: Any) -> Any:
        return load(self, sig, target_context) if self._py_func in mine else None

    def save_mine(self: Any, sig: Any, data: Any) -> None:
        if self._py_func in mine:
            save(self, sig, data)

    FunctionCache.load_overload = load_mine  # type: ignore[method-assign]
    FunctionCache.save_overload = save_mine  # type: ignore[method-assign]
    jobs = pickle.load(sys.stdin.buffer)
    kernels = [getattr(importlib.import_module(module), name) for module, name, _, _ in jobs]
    if any(k.py_func.__code__.co_filename != filename for k, (_, _, filename, _) in zip(kernels, jobs)):
        sys.exit(OTHER_SOURCE)
    mine.update(k.py_func for k in kernels)
    for kernel, (_, _, _, argtypes) in zip(kernels, jobs):
        kernel.compile(argtypes)
