"""DAQP's own C API from compiled code: the in-place update and the solve of a backend's workspace.

:meth:`solvers.daqp_.DAQPBackend.native_handles` gives a compiled caller (a control step compiled end to
end) the handles of the workspace that the backend's ``daqp.Model`` holds, and
:func:`solvers.daqp_compiled.update_and_solve` makes, on that workspace, the two C calls that ``Model.update``
(with ``H``, ``f``, ``A``, ``bupper``, ``blower``) and ``Model.solve()`` make:
``daqp_update_ldp(mask, work, qp)`` and ``daqp_solve(result, work)``. The numbers are the
same, the workspace is the same (DAQP's working set carries over between the two routes),
so the answer is bitwise the one of :meth:`~solvers.BackendBase.solve`.

The handles are found, not assumed. ``Model`` keeps the problem struct ``DAQPProblem``
(``n, m, ms`` then the pointers ``H, f, A, bupper, blower``; DAQP's public ``types.h``)
right after its workspace pointer; :func:`locate` looks in the ``Model`` object for the
five pointers of the backend's own arrays (the ones it gave ``setup``) preceded by the
problem's dimensions, reads the workspace pointer before them, and accepts it only if the
workspace points back at that problem with the same dimensions (a ``DAQPWorkspace``
begins with ``qp, n, m, ms``). If they are not found
(another binding layout), there are no handles and the caller takes the Python route. The backend locates them
right after its setup, while the problem is known to point at its arrays.
:func:`~solvers.daqp_compiled.update_and_solve` checks, before each update, that the struct still points at the
backend's arrays (a ``Model.update`` with other arrays, as the bare call makes, moves
them): if not, it does nothing and says so.
"""

from __future__ import annotations

import ctypes
import functools
import importlib
from typing import Any

import numpy as np

from .native_address import address

__all__ = [
    "NOT_ATTEMPTED",
    "SOLVED",
    "UPDATE_ALL",
    "UPDATE_FAILED",
    "UPDATE_NO_A",
    "UPDATE_RINV",
    "DAQPNative",
    "locate",
]

#: ``DAQP_UPDATE_Rinv | DAQP_UPDATE_M | DAQP_UPDATE_v | DAQP_UPDATE_d`` (DAQP's constants.h): what
#: ``Model.update`` updates when given ``H``, ``A``, ``f`` and the bounds.
UPDATE_ALL = 1 | 2 | 4 | 8
#: Without ``A`` (a QP without constraint rows: ``Model.update`` is not given it).
UPDATE_NO_A = 1 | 4 | 8
#: ``DAQP_UPDATE_Rinv``: the Hessian's bit, not set for a least-distance problem (its identity
#: Hessian is never updated; :mod:`solvers.ldp`).
UPDATE_RINV = 1

#: Answers of :func:`solvers.daqp_compiled.update_and_solve`.
SOLVED, NOT_ATTEMPTED, UPDATE_FAILED = 0, 1, 2


class DAQPNative:
    """The C handles of a set-up ``daqp.Model`` and the arrays its problem points at.

    Attributes
    ----------
    model : daqp.Model
        The model (kept alive with its workspace).
    functions : ndarray of int64, shape (2,)
        The addresses of ``daqp_update_ldp`` and ``daqp_solve``.
    work, qp : int
        The addresses of the workspace and of the model's ``DAQPProblem``.
    pointers : ndarray of uint64, shape (5,)
        A view of the problem's data pointers (``H, f, A, bupper, blower``), in the model.
    expected : ndarray of uint64, shape (5,)
        The addresses they must hold: the backend's arrays (0 for an ``A`` without rows).
    mask : int
        The update mask of ``Model.update`` with the backend's arrays.
    result : ndarray of float64, shape (8,)
        A ``DAQPResult`` (``x``, ``lam``, ``fval``, ``soft_slack``, ``exitflag``, ``iter``,
        ``nodes``, ``solve_time``, ``setup_time``).
    x, lam : ndarray
        The primal and dual answers of the last solve.
    arrays : tuple of ndarray
        The backend's ``H, f, A, bupper, blower``: what the problem points at.
    ldp : bool
        Whether the problem is the least-distance form of the QP (:mod:`solvers.ldp`): ``H``
        is the identity, ``f`` and ``A`` are formed from the QP by
        :func:`solvers.ldp.least_distance` into these arrays, and DAQP's answer is ``y``.
    L, U : ndarray, shape (n, n)
        The factors of the least-distance form (empty otherwise).
    y : ndarray
        DAQP's answer in the least-distance form (``x`` itself otherwise); ``x = U y``.
    """

    __slots__ = (
        "L",
        "U",
        "arrays",
        "expected",
        "functions",
        "lam",
        "ldp",
        "mask",
        "model",
        "pointers",
        "qp",
        "result",
        "work",
        "x",
        "y",
    )

    def __init__(
        self,
        model: Any,
        functions: np.ndarray,
        work: int,
        qp: int,
        pointers: np.ndarray,
        expected: np.ndarray,
        arrays: tuple[np.ndarray, ...],
    ) -> None:
        self.model, self.functions, self.work, self.qp = model, functions, work, qp
        self.pointers, self.expected, self.arrays = pointers, expected, arrays
        self.mask = UPDATE_ALL if expected[2] else UPDATE_NO_A
        n = ctypes.c_int.from_address(qp).value
        m = ctypes.c_int.from_address(qp + 4).value
        self.result = np.zeros(8)
        self.x, self.lam = np.zeros(n), np.zeros(m)
        self.ldp = False
        self.L = self.U = np.zeros((0, 0))
        self.y = self.x

    def least_distance(self, L: np.ndarray, U: np.ndarray) -> None:
        """Mark the problem as the least-distance form with the factors ``L`` and ``U`` (the backend's).

        The update then leaves the identity Hessian alone (no ``DAQP_UPDATE_Rinv``), and DAQP's
        answer goes to :attr:`y`.
        """
        self.ldp = True
        self.L, self.U = L, U
        self.mask &= ~UPDATE_RINV
        self.y = np.zeros_like(self.x)


@functools.cache
def _functions() -> np.ndarray:
    library = ctypes.CDLL(importlib.import_module("daqp").__file__)
    functions = np.array([address(library, "daqp_update_ldp"), address(library, "daqp_solve")], dtype=np.int64)
    functions.setflags(write=False)
    return functions


def locate(model: Any, arrays: dict[str, np.ndarray], n: int, m: int, ms: int) -> DAQPNative | None:
    """The handles of a set-up ``Model`` whose problem points at ``arrays``, or None if not found.

    Parameters
    ----------
    model : daqp.Model
        Set up (``Model.setup``) with ``arrays``.
    arrays : dict of str to ndarray
        The arrays given to ``setup`` and ``update``: ``H``, ``f``, ``A``, ``bupper``, ``blower``
        (float64, C-contiguous, so that ``Model`` keeps them rather than copies).
    n, m, ms : int
        The problem's variables, constraints (bounds included) and simple bounds.

    Returns
    -------
    DAQPNative or None
        ``None`` if the problem struct is not found in the object (or the library does not
        export the two functions).
    """
    if ctypes.sizeof(ctypes.c_void_p) != 8:  # the struct is read as 64-bit words
        return None
    try:
        if not _functions().all():
            return None
    except (OSError, AttributeError, ImportError):
        return None
    A = arrays["A"]
    expected = np.array(
        [
            arrays["H"].ctypes.data,
            arrays["f"].ctypes.data,
            A.ctypes.data if A.size else 0,
            arrays["bupper"].ctypes.data,
            arrays["blower"].ctypes.data,
        ],
        dtype=np.uint64,
    )
    base = id(model)
    size = type(model).__basicsize__ // 8 * 8
    words = np.frombuffer(ctypes.string_at(base, size), dtype=np.uint64)
    dims = np.array([n, m, ms], dtype=np.int32)
    for found in np.flatnonzero(words[: size // 8 - 4] == expected[0]):
        i = int(found)
        if i < 3 or not np.array_equal(words[i : i + 5], expected):
            continue
        start = (i - 2) * 8  # n, m, ms (3 ints and padding) before the pointers
        if not np.array_equal(np.frombuffer(words[i - 2 : i].tobytes()[:12], dtype=np.int32), dims):
            continue
        work = int(words[i - 3])
        if work == 0:
            continue
        # The workspace begins with a pointer to its problem and the same dimensions
        # (DAQPWorkspace: qp, n, m, ms): a word that is not the workspace fails this.
        head = ctypes.string_at(work, 20)
        if int(np.frombuffer(head[:8], dtype=np.uint64)[0]) != base + start:
            continue
        if not np.array_equal(np.frombuffer(head[8:20], dtype=np.int32), dims):
            continue
        pointers = np.ctypeslib.as_array((ctypes.c_uint64 * 5).from_address(base + i * 8))
        ordered = tuple(arrays[key] for key in ("H", "f", "A", "bupper", "blower"))
        return DAQPNative(model, _functions().copy(), work, base + start, pointers, expected, ordered)
    return None
