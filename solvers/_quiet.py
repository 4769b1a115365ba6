"""Silence a native library's unconditional prints to the process's stdout.

OSQP 1.x prints "Polishing not needed - no active set detected at optimal point"
on every solve without an active set, even with ``verbose=False``
(osqp/osqp#785). :func:`quiet_c_stdout` flushes C's stdout buffer and points file
descriptor 1 at ``/dev/null`` for the duration of the call, then restores it.
Python-level output in other threads during that window is lost too, so it is
used only around the native solve call. When the library prints through
Python's ``sys.stdout`` instead (osqp 1.1's extension does), the much cheaper
:data:`quiet_python_stdout` does: it swaps ``sys.stdout`` for a sink for the
duration of the call.

:func:`captured_c_output` does the same for descriptors 1 and 2 but keeps the
text, so that a native library's error message (printed, not raised) can be
reported; it is used when a backend checks its settings at construction.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import io
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_LOCK = threading.RLock()  # re-entrant: the two context managers may nest
_DEVNULL: int | None = None
_LIBC: Any = None


def _libc() -> Any:
    global _LIBC
    if _LIBC is None:
        name = ctypes.util.find_library("c")
        _LIBC = ctypes.CDLL(name) if name else False
    return _LIBC


def _flush_c() -> None:
    libc = _libc()
    if libc:
        libc.fflush(None)  # flush every C stream, stdout included


@contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Discard what native code writes to file descriptor 1 inside the block."""
    global _DEVNULL
    try:
        fd = sys.stdout.fileno() if sys.stdout is not None else 1
    except (AttributeError, OSError, ValueError):  # e.g. captured stdout without a descriptor
        fd = 1
    with _LOCK:
        if _DEVNULL is None:
            _DEVNULL = os.open(os.devnull, os.O_WRONLY)
        try:
            if sys.stdout is not None:
                sys.stdout.flush()
        except (OSError, ValueError):
            pass
        saved = os.dup(fd)
        try:
            _flush_c()
            os.dup2(_DEVNULL, fd)
            yield
        finally:
            _flush_c()
            os.dup2(saved, fd)
            os.close(saved)


class _Sink:
    """A text stream that discards what is written to it."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


class _QuietPythonStdout:
    """Context manager: ``sys.stdout`` is a sink inside the block (re-entrant, one lock)."""

    def __init__(self) -> None:
        self._sink = _Sink()
        self._saved: list[Any] = []

    def __enter__(self) -> None:
        _LOCK.acquire()
        self._saved.append(sys.stdout)
        sys.stdout = self._sink

    def __exit__(self, *exc: object) -> None:
        sys.stdout = self._saved.pop()
        _LOCK.release()


#: Discard what is written to ``sys.stdout`` inside the block (cheap: no file descriptor is touched).
quiet_python_stdout = _QuietPythonStdout()


@contextmanager
def captured_c_output() -> Iterator[list[str]]:
    """Collect what is written to file descriptors 1 and 2 and to ``sys.stdout``/``sys.stderr`` inside the block.

    Yields a list that receives the captured text (one string per channel)
    when the block ends, also when it raises. Python objects are captured
    too because some extensions print through ``sys.stdout`` rather than C's
    ``stdout``.
    """
    text: list[str] = []
    python_out = io.StringIO()
    with _LOCK, tempfile.TemporaryFile(mode="w+b") as sink:
        _flush_python()
        saved = [os.dup(1), os.dup(2)]
        try:
            _flush_c()
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(python_out), contextlib.redirect_stderr(python_out):
                yield text
        finally:
            _flush_python()
            _flush_c()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            text.append(sink.read().decode(errors="replace"))
            text.append(python_out.getvalue())


def _flush_python() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):
            pass
