"""Silence a native library's unconditional prints to the process's stdout.

OSQP 1.x prints "Polishing not needed - no active set detected at optimal point"
from C on every solve without an active set, even with ``verbose=False``
(osqp/osqp#785). :func:`quiet_c_stdout` flushes C's stdout buffer and points file
descriptor 1 at ``/dev/null`` for the duration of the call, then restores it.
Python-level output in other threads during that window is lost too, so it is
used only around the native solve call.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_LOCK = threading.Lock()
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
