"""DAQP's update and solve on a backend's workspace, from compiled code (Numba).

See :mod:`solvers.daqp_native` for the handles and why the answer is bitwise the one of
:meth:`~solvers.BackendBase.solve`.
"""

from __future__ import annotations

from typing import Any

from numba import njit

from .daqp_native import NOT_ATTEMPTED, SOLVED, UPDATE_FAILED
from .native import call_int_int_ptr_ptr, call_void_ptr_ptr, load_int32, store_int64

__all__ = ["solve", "update", "update_and_solve"]

#: The kernels' options: cached, without the GIL, and no C callback wrapper (not a first-class function).
_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "no_cfunc_wrapper": True}
#: The options of :func:`update` and :func:`solve`, which only compiled code calls: no entry point
#: from Python either (Numba's CPython wrapper, compiled for nothing otherwise; calling them from
#: Python would crash: call :func:`update_and_solve`).
_CALLED_COMPILED: dict[str, Any] = {**_OPTIONS, "no_cpython_wrapper": True}


@njit(**_CALLED_COMPILED)
def update(functions: Any, work: int, qp: int, mask: int, pointers: Any, expected: Any) -> Any:
    """``daqp_update_ldp(mask, work, qp)``, as ``Model.update`` makes it, if the problem points at the arrays.

    Parameters
    ----------
    functions : ndarray of int64, shape (2,)
        The addresses of ``daqp_update_ldp`` and ``daqp_solve``.
    work, qp : int
        The workspace and the problem struct.
    mask : int
        The update mask.
    pointers, expected : ndarray of uint64, shape (5,)
        The problem's data pointers and the addresses they must hold.

    Returns
    -------
    code : int
        :data:`SOLVED` (updated); :data:`NOT_ATTEMPTED` (the problem points elsewhere: nothing
        was called); :data:`UPDATE_FAILED` (the update's flag is negative).
    flag : int
        The update's flag.
    """
    for i in range(expected.shape[0]):
        if pointers[i] != expected[i]:
            return NOT_ATTEMPTED, 0
    flag = call_int_int_ptr_ptr(functions[0], mask, work, qp)
    if flag < 0:
        return UPDATE_FAILED, flag
    return SOLVED, flag


@njit(**_CALLED_COMPILED)
def solve(functions: Any, work: int, result: Any, x: Any, lam: Any) -> Any:
    """``daqp_solve(result, work)``, as ``Model.solve`` makes it (a zeroed ``DAQPResult`` into ``x``, ``lam``).

    Parameters
    ----------
    functions : ndarray of int64, shape (2,)
        The addresses of ``daqp_update_ldp`` and ``daqp_solve``.
    work : int
        The workspace.
    result : ndarray of float64, shape (8,)
        Scratch for the ``DAQPResult``: afterwards its ``fval`` (entry 2), ``solve_time``
        (entry 6) and, as int32, ``exitflag``, ``iter``, ``nodes`` (entries 8, 9, 10).
    x, lam : ndarray
        Out: the primal and dual answers (sized as the problem's ``n`` and ``m``).

    Returns
    -------
    flag : int
        DAQP's exit flag.
    iterations : int
        DAQP's iterations.
    fval : float
        DAQP's objective.
    """
    for i in range(result.shape[0]):
        result[i] = 0.0
    base = result.ctypes.data  # the struct's fields by address: no array views to compile
    store_int64(base, x.ctypes.data)
    store_int64(base + 8, lam.ctypes.data if lam.shape[0] > 0 else 0)
    call_void_ptr_ptr(functions[1], base, work)
    return load_int32(base + 32), load_int32(base + 36), result[2]


@njit(**_OPTIONS)
def update_and_solve(
    functions: Any, work: int, qp: int, mask: int, pointers: Any, expected: Any, result: Any, x: Any, lam: Any
) -> Any:
    """:func:`update` then :func:`solve`: ``Model.update`` and ``Model.solve``.

    Parameters
    ----------
    functions, work, qp, mask, pointers, expected
        As :func:`update`.
    result, x, lam
        As :func:`solve`.

    Returns
    -------
    code : int
        As :func:`update` (no solve unless :data:`SOLVED`).
    flag : int
        DAQP's exit flag (the update's when it failed).
    iterations : int
        DAQP's iterations.
    fval : float
        DAQP's objective.
    """
    code, flag = update(functions, work, qp, mask, pointers, expected)
    if code != SOLVED:
        return code, flag, 0, 0.0
    flag, iterations, fval = solve(functions, work, result, x, lam)
    return SOLVED, flag, iterations, fval
