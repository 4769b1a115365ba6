"""Calls of a solver's C functions from compiled (Numba) code, by address.

A compiled caller (a control step compiled end to end) calls a native solver's own C API
through the function addresses of the solver's shared library, passed as 64-bit integers.
The calls are Numba intrinsics that cast the integer to a function pointer of the
declared C signature: unlike a ``ctypes`` function object (a global that Numba cannot cache,
or an argument whose typing costs hundreds of microseconds per call), an address is an
ordinary argument, so the caller is cached (``@njit(cache=True)``) and dispatched at the
cost of an integer.

Pointers are passed as integers too (``array.ctypes.data``, the address of a C struct). The
signatures are the C ones of the callee, on the platforms' 64-bit ABIs (an ``int`` is 32-bit).
:func:`store_int64` and :func:`load_int32` write and read a C struct's fields by address (a
pointer field, an ``int`` field), which compiles to one instruction where a view of an array as
another type would compile a view kernel for each type.

:func:`monotonic` reads the clock of :func:`time.perf_counter` (``CLOCK_MONOTONIC`` on Linux),
so that a compiled caller reports the times of its phases in the caller's time base.
"""

from __future__ import annotations

import ctypes
import functools
import sys
import time
from typing import Any

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .native_address import address

__all__ = [
    "address",
    "call_int_int_ptr",
    "call_int_int_ptr_ptr",
    "call_void_pointers",
    "call_void_ptr_ptr",
    "clock",
    "load_int32",
    "monotonic",
    "store_int64",
]

_I8P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)


def _call_int_int_ptr_ptr(typingctx: Any, fn: Any, a: Any, p: Any, q: Any) -> Any:
    """``int fn(int a, void *p, void *q)``: all arguments int64 (``a`` truncated to ``int``)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = ir.FunctionType(_I32, [_I32, _I8P, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(
            f, [builder.trunc(args[1], _I32), builder.inttoptr(args[2], _I8P), builder.inttoptr(args[3], _I8P)]
        )

    return sig, codegen


#: The intrinsic of :func:`_call_int_int_ptr_ptr`.
call_int_int_ptr_ptr: Any = intrinsic(_call_int_int_ptr_ptr)


def _call_int_int_ptr(typingctx: Any, fn: Any, a: Any, p: Any) -> Any:
    """``int fn(int a, void *p)``: all arguments int64 (``a`` truncated to ``int``)."""
    sig = types.int32(types.int64, types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = ir.FunctionType(_I32, [_I32, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.trunc(args[1], _I32), builder.inttoptr(args[2], _I8P)])

    return sig, codegen


#: The intrinsic of :func:`_call_int_int_ptr`.
call_int_int_ptr: Any = intrinsic(_call_int_int_ptr)


def _call_void_ptr_ptr(typingctx: Any, fn: Any, p: Any, q: Any) -> Any:
    """``void fn(void *p, void *q)``: all arguments int64."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P)])
        return context.get_dummy_value()

    return sig, codegen


#: The intrinsic of :func:`_call_void_ptr_ptr`.
call_void_ptr_ptr: Any = intrinsic(_call_void_ptr_ptr)


def _call_void_pointers(typingctx: Any, fn: Any, pointers: Any) -> Any:
    """``void fn(void *p_0, ..., void *p_{n-1})``: ``fn`` int64, ``pointers`` a tuple of ``n`` int64.

    The tuple's length is the callee's arity (one compiled call per arity), for the C functions
    that take nothing but pointers (HPIPM's ``d_ocp_qp_set_all`` takes 27).
    """
    if not (isinstance(pointers, types.UniTuple) and isinstance(pointers.dtype, types.Integer)):
        return None
    sig = types.void(types.int64, pointers)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        count = signature.args[1].count
        fnty = ir.FunctionType(ir.VoidType(), [_I8P] * count)
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(builder.extract_value(args[1], i), _I8P) for i in range(count)])
        return context.get_dummy_value()

    return sig, codegen


#: The intrinsic of :func:`_call_void_pointers`.
call_void_pointers: Any = intrinsic(_call_void_pointers)


def _store_int64(typingctx: Any, p: Any, v: Any) -> Any:
    """``*(int64_t *)p = v``: both arguments int64 (a C struct's 64-bit field, e.g. a pointer)."""
    sig = types.void(types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        builder.store(args[1], builder.inttoptr(args[0], ir.IntType(64).as_pointer()))
        return context.get_dummy_value()

    return sig, codegen


#: The intrinsic of :func:`_store_int64`.
store_int64: Any = intrinsic(_store_int64)


def _load_int32(typingctx: Any, p: Any) -> Any:
    """``*(int32_t *)p`` (a C struct's ``int`` field) for the int64 address ``p``."""
    sig = types.int32(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.load(builder.inttoptr(args[0], _I32.as_pointer()))

    return sig, codegen


#: The intrinsic of :func:`_load_int32`.
load_int32: Any = intrinsic(_load_int32)


#: The options of :func:`monotonic`: cached, and no C callback wrapper (not a first-class function).
_OPTIONS: dict[str, Any] = {"cache": True, "no_cfunc_wrapper": True}

#: ``CLOCK_MONOTONIC`` (Linux), the clock of :func:`time.perf_counter` there.
_CLOCK_MONOTONIC = 1


@njit(**_OPTIONS)
def monotonic(clock: int, timespec: Any) -> float:
    """The time of :func:`time.perf_counter` [s], read by ``clock_gettime`` at address ``clock``.

    Parameters
    ----------
    clock : int
        The address of ``clock_gettime`` (:func:`clock`); 0: no clock, the result is 0.0.
    timespec : ndarray of int64, shape (2,)
        Scratch for ``struct timespec`` (seconds, nanoseconds).

    Returns
    -------
    float
        Seconds, as :func:`time.perf_counter` gives them (0.0 without a clock).
    """
    if clock == 0:
        return 0.0
    call_int_int_ptr(clock, _CLOCK_MONOTONIC, timespec.ctypes.data)
    return timespec[0] + 1e-9 * timespec[1]


@functools.cache
def clock() -> int:
    """The address of ``clock_gettime`` when it reads :func:`time.perf_counter`'s clock, else 0.

    Checked once per process: on Linux, where ``perf_counter`` is ``CLOCK_MONOTONIC``, a
    reading of :func:`monotonic` must fall between two readings of ``perf_counter``.

    Returns
    -------
    int
        The address, or 0 (elsewhere, or if the check fails; the LMPC then keeps its
        phase-by-phase route, whose phases Python times).
    """
    if not sys.platform.startswith("linux"):
        return 0
    try:
        fn = address(ctypes.CDLL(None), "clock_gettime")
    except (OSError, AttributeError):  # pragma: no cover - glibc and musl export it
        return 0
    import numpy as np

    scratch = np.zeros(2, dtype=np.int64)
    monotonic(fn, scratch)  # compile or load first
    before = time.perf_counter()
    now = monotonic(fn, scratch)
    after = time.perf_counter()
    return fn if before - 1e-6 <= now <= after + 1e-6 else 0
