"""The compiled kernels of one LMPC step, on the block of :class:`~lmpc_cvx.step.buffers.Buffers`.

A step is the same sequence of kernels for every backend, form and option
(:class:`~lmpc_cvx.step.pipeline.Pipeline` calls them, :mod:`lmpc_cvx.step.runner` loops
around them):

1. prepare: the reference (7)-(10) on the horizon, the law at the measured state, the warm
   start, the linearization along it and the QP's numbers with the row of (12e);
2. the backend's solve (in Python: any :class:`solvers.Backend`; or DAQP's own update and
   solve on the backend's workspace, compiled);
3. finish: the plan, the objective and the accepting branch of the certification of the
   first thrust.

One kernel per form makes them, :func:`condensed_step` and :func:`sparse_step`, each part
chosen by a flag of ``mode``: a prepare is ``mode=PREPARE``, a finish ``mode=FINISH``, and
with DAQP on the condensed form a usual step is the three in one call (``mode=WHOLE``), which
saves the Python round trip of the solve. With HPIPM on the sparse form, :func:`hpipm_step` is
the same for the sparse form: its prepare, HPIPM's load and active-set guess on the backend's
arrays (:func:`solvers.hpipm_held.guess_step`) and its finish. An entry copies its inputs into the block (the
measured state, the plan, the solution), calls its form's prepare and finish by address
(:mod:`lmpc_cvx.step.phases`: each compiled once, alone, as the kernels they call) and makes
DAQP's update and solve itself; it is compiled for size (its code is glue).

Each prepare returns :data:`READY` or why there is nothing to solve: the law not finite at the
state (:data:`LAW_NOT_FINITE`), a reference too slow on the horizon (:data:`SLOW_REFERENCE`), a
diverged warm start (:data:`DIVERGED`) or a non-finite QP (:data:`NON_FINITE`).
"""

from __future__ import annotations

import math
from typing import Any

from numba import types

from solvers.daqp_compiled import solve, update
from solvers.daqp_native import NOT_ATTEMPTED, SOLVED
from solvers.hpipm_handles import HANDLES
from solvers.hpipm_held import guess_step
from solvers.hpipm_kernels import GUESSED
from solvers.ldp import least_distance, primal
from solvers.native import monotonic
from solvers.packing import array, signature, slots, template, unpacker

from ..kernels import HELPER, KERNEL, STAGE, njit
from ..kernels.linking import optimize_size
from ..kernels.qp import sparse_rows
from .layout import (
    BLOCK,
    BLOCK_NDIM,
    PLAN,
    STAMPS,
    X_BAR,
    StepRecords,
    Z,
    read_condensed,
    read_constraints,
    read_sparse,
    records,
    view1,
    view2,
)
from .phases import (
    DIVERGED,
    FINISH_KERNEL,
    KERNELS,
    LAW_NOT_FINITE,
    NON_FINITE,
    PREPARE_KERNEL,
    READY,
    SLOW_REFERENCE,
    Settings,
    call_finish_condensed,
    call_finish_sparse,
    call_prepare_condensed,
    call_prepare_sparse,
)

__all__ = [
    "BLOCK",
    "BLOCK_NDIM",
    "CONDENSED_STABLE",
    "DIVERGED",
    "HPIPM_STABLE",
    "LAW_NOT_FINITE",
    "NON_FINITE",
    "READY",
    "SLOW_REFERENCE",
    "Settings",
    "StepRecords",
    "condensed_step",
    "hpipm_step",
    "records",
    "sparse_step",
]

#: The routes of :func:`condensed_step` (and :func:`hpipm_step`'s: :data:`NOT_GUESSED`, the guess did not
#: answer; :data:`NOT_PACKED`, its words are not of :data:`HPIPM_STABLE`).
DONE, NOT_PREPARED, UNUSUAL, UPDATE_FAILED, NOT_UPDATED, NOT_GUESSED, NOT_PACKED = 0, 1, 2, 3, 4, 5, 6
_F1, _I1, _CSC = array(types.float64), array(types.int64), (array(types.float64), *[array(types.int32)] * 2)
#: The arguments of :func:`hpipm_step` that do not change between steps, packed
#: (:mod:`solvers.packing`): the block, its layout, the sparse QP's arrays (the permutation,
#: ``P`` and ``A`` as CSC with 32-bit indices, ``q``, ``l``, ``u``, ``lb``, ``ub``), HPIPM's
#: handles, the QP's solution and the clock's scratch.
HPIPM_STABLE = template(_F1, array(types.int64, 2), template(_I1, *_CSC, *_CSC, *[_F1] * 5), HANDLES, _F1, _I1)
HPIPM_STABLE_SLOTS, HPIPM_STABLE_SIGNATURE = slots(HPIPM_STABLE), signature(HPIPM_STABLE)
_unpack_hpipm_stable = unpacker(HPIPM_STABLE)
_F2, _U1 = array(types.float64, 2), array(types.uint64)
#: The arguments of :func:`condensed_step` that do not change between steps, packed: the block, its
#: layout, DAQP's arrays and handles ``(Hd, fd, Ad, bupper, blower, functions, work, qp, mask,
#: pointers, expected, result, lam)`` (or :data:`~lmpc_cvx.step.pipeline.NO_DAQP`'s) and the clock's
#: scratch.
_DAQP = template(_F2, _F1, _F2, _F1, _F1, _I1, types.int64, types.int64, types.int64, _U1, _U1, _F1, _F1)
CONDENSED_STABLE = template(_F1, array(types.int64, 2), _DAQP, _I1)
CONDENSED_STABLE_SLOTS, CONDENSED_STABLE_SIGNATURE = slots(CONDENSED_STABLE), signature(CONDENSED_STABLE)
_unpack_condensed_stable = unpacker(CONDENSED_STABLE)
#: The parts of a step that :func:`condensed_step` and :func:`sparse_step` make (flags of their ``mode``),
#: and :data:`SHIFTED`: the plan given is the previous step's, rolled out a step on (its row ``j + 1``
#: at row ``j``, the last one twice), as :meth:`~lmpc_cvx.control.lmpc.LMPC._shifted_guess` shifts it.
PREPARE, SOLVE, FINISH, SHIFTED = 1, 2, 4, 8
#: A whole step with DAQP.
WHOLE = PREPARE | SOLVE | FINISH


def stale(kernel: str) -> RuntimeError:
    """The error of a call that returned :data:`NOT_PACKED`: ``kernel`` was compiled for other packed arguments.

    Numba's cache keys a kernel on its own file, so a kernel cached before a template of
    :mod:`solvers.packing` changed in another module is still loaded; it refuses the new words.

    Parameters
    ----------
    kernel : str
        The kernel's name in this module (``"condensed_step"``).

    Returns
    -------
    RuntimeError
        Naming the kernel, with what to do: empty Numba's cache.
    """
    return RuntimeError(
        f"lmpc_cvx.step.compiled.{kernel} was compiled (or loaded from Numba's cache) for other packed "
        "arguments than this version of lmpc_cvx packs: empty Numba's cache (the folder NUMBA_CACHE_DIR "
        "names, or the __pycache__ folders beside lmpc_cvx's sources) and run again"
    )


@njit(**STAGE)
def _copied(block: Any, layout: Any, x: Any, plan: Any, shift: int) -> int:
    """The measured state into ``x_bar_0`` and the plan into the block's ``plan``; the plan's rows.

    ``shift`` 1: the plan is the previous step's, and its row ``j + 1`` goes to row ``j`` (the
    last row twice); 0: as given.
    """
    x_bar = view2(block, layout, X_BAR)
    for i in range(x.shape[0]):
        x_bar[0, i] = x[i]
    rows = view2(block, layout, PLAN)
    last = plan.shape[0] - 1
    for j in range(plan.shape[0]):
        k = min(j + shift, last)
        for i in range(plan.shape[1]):
            rows[j, i] = plan[k, i]
    return plan.shape[0]


@njit(**STAGE)
def _solution(block: Any, layout: Any, z: Any) -> None:
    """The QP's solution into the block's ``z`` (the finish's)."""
    copy = view1(block, layout, Z)
    for i in range(z.shape[0]):
        copy[i] = z[i]


@njit(**KERNEL, nogil=True)
def condensed_step(
    stable: Any, ldp: Any, x: Any, plan: Any, z: Any, t: float, settings: Any, out: Any, clock: int, mode: int
) -> Any:
    """The condensed form's step, or the parts of it that ``mode`` names: prepare, DAQP's solve, finish.

    Parameters
    ----------
    stable : ndarray of int64
        The words of :data:`CONDENSED_STABLE` (:func:`solvers.packing.pack`), the arguments that
        do not change from step to step, unpacked here: the step's arrays and their layout
        (:func:`records`); with :data:`SOLVE` the backend's DAQP arrays ``(Hd, fd, Ad, bupper,
        blower)`` (``bupper = [ub; u]``, ``blower = [lb; l]``), :class:`solvers.daqp_native.DAQPNative`'s
        handles ``(functions, work, qp, mask, pointers, expected, result)`` and DAQP's dual answer
        ``lam``, otherwise :data:`~lmpc_cvx.step.pipeline.NO_DAQP`'s (of the same types); the
        clock's scratch (``int64``, shape (2,)).
    ldp : tuple or None
        The least-distance form, ``(L, U, y)``: with it DAQP's problem is the QP in ``y = R z``
        (:mod:`solvers.ldp`), ``Hd`` the identity, and DAQP's answer ``y`` gives ``z = U y``;
        ``None`` compiles no least-distance code.
    x : ndarray, shape (6,)
        The measured state.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out for the warm start (with :data:`SHIFTED`, the previous step's plan,
        rolled out a step on); empty: under ``h_sat``.
    z : ndarray, shape (nN,)
        The QP's solution ``w = (w_0, .., w_{N-1})``: given to :data:`FINISH` alone, out with
        :data:`SOLVE` (DAQP's primal answer).
    t : float
        The time [s]: ``t + offsets`` are the horizon's times.
    settings : tuple
        The fields of :class:`Settings`, in order (the prepare multiplies the Hessian and the
        gradient by its ``scale``).
    out : tuple of ndarray
        The fields of :class:`~lmpc_cvx.kernels.records.Answer`: out, the plan and the first thrust.
    clock : int
        :func:`solvers.native.clock` (0: no phase times).
    mode : int
        The parts, a sum of :data:`PREPARE`, :data:`SOLVE`, :data:`FINISH` (:data:`WHOLE`: all
        three), and :data:`SHIFTED` with a plan to roll out a step on.

    Returns
    -------
    route : int
        :data:`DONE` (the parts are done), :data:`NOT_PREPARED` (nothing to solve: ``flag`` is
        the prepare's code), :data:`NOT_UPDATED` (prepared, not solved: DAQP's problem no longer
        points at the backend's arrays, or the least-distance form does not apply),
        :data:`UNUSUAL` (solved; the answer is not a usable finite one), :data:`UPDATE_FAILED`
        (DAQP's update failed; nothing solved), :data:`NOT_PACKED` (``stable`` is not of
        :data:`CONDENSED_STABLE` as this kernel was compiled, e.g. one cached before the
        template changed: nothing done; ``flag`` is :data:`NOT_PACKED` too, never :data:`READY`).
    flag, iterations : int
        The prepare's code (:data:`READY`, or why there is nothing to solve: :data:`LAW_NOT_FINITE`,
        :data:`SLOW_REFERENCE`, :data:`DIVERGED`, :data:`NON_FINITE`) without :data:`SOLVE`;
        with it DAQP's exit flag (the update's when it failed) and iterations.
    code : int
        The finish's: 0 or 1, the first thrust accepted (1 after clipping a rounding excess);
        2, left to :func:`~lmpc_cvx.control.certify.certify` (and without :data:`FINISH`).
    violation, cost_scale, objective : float
        ``g (u_0 - h_aux)``, ``sum |g_i| reach_i`` and ``0.5 z'Hz + f'z`` (cost-scaled, as solved),
        with :data:`FINISH`.

    Notes
    -----
    The prepare's QP is in the block: ``H``, ``f``, the row of (12e) in ``Arow`` and its
    right-hand side in ``u[0]``. The block's ``stamps`` receive the clock after the warm start,
    the linearization, the copy into DAQP's arrays, the solve (the least-distance form, DAQP's
    update and solve) and the certification, and after DAQP's update [s,
    :func:`time.perf_counter`'s time base].
    """
    optimize_size()
    if stable.shape[0] != CONDENSED_STABLE_SLOTS or stable[0] != CONDENSED_STABLE_SIGNATURE:  # compiled for others
        return NOT_PACKED, NOT_PACKED, 0, 2, 0.0, 0.0, 0.0
    block, layout, daqp, timespec = _unpack_condensed_stable(stable)
    kernels = settings[KERNELS]
    if mode & PREPARE:
        planned = _copied(block, layout, x, plan, 1 if mode & SHIFTED else 0)
        prepared = call_prepare_condensed(
            kernels[PREPARE_KERNEL], block, layout, settings, float(t), planned, clock, timespec
        )
        if prepared != READY:
            return NOT_PREPARED, prepared, 0, 2, 0.0, 0.0, 0.0
    flag, iterations = READY, 0
    if mode & SOLVE:
        qp, stamps = read_condensed(block, layout), view1(block, layout, STAMPS)
        route, flag, iterations = _daqp_solve(
            qp.H, qp.f, read_constraints(block, layout), daqp, ldp, z, stamps, clock, timespec
        )
        if route != DONE:
            return route, flag, 0, 2, 0.0, 0.0, 0.0
        square = 0.0
        for i in range(z.shape[0]):
            square += z[i] * z[i]
        if not ((flag == 1 or flag == 2) and math.isfinite(square) and iterations >= 0):
            return UNUSUAL, flag, iterations, 2, 0.0, 0.0, 0.0
    if not mode & FINISH:
        return DONE, flag, iterations, 2, 0.0, 0.0, 0.0
    _solution(block, layout, z)
    code, violation, cost_scale, objective = call_finish_condensed(kernels[FINISH_KERNEL], block, layout, settings, out)
    if mode & SOLVE:
        view1(block, layout, STAMPS)[4] = monotonic(clock, timespec)
    return DONE, flag, iterations, code, violation, cost_scale, objective


@njit(**KERNEL, nogil=True)
def sparse_step(
    block: Any,
    layout: Any,
    x: Any,
    plan: Any,
    t: float,
    settings: Any,
    z: Any,
    out: Any,
    P: Any,
    clock: int,
    timespec: Any,
    mode: int,
) -> Any:
    """The sparse form's prepare or finish (``mode`` :data:`PREPARE` or :data:`FINISH`), as :func:`condensed_step`'s.

    The prepare writes the constraint entries (the (12e) row its last ``n``), ``beq``, ``q``
    and ``q_scaled`` (``scale q``) into the block; the finish takes ``z`` and the scaled
    Hessian's CSC ``P = (data, indices, indptr)``. The other arguments are
    :func:`condensed_step`'s.

    Returns
    -------
    code : int
        The prepare's (:data:`READY` or why there is nothing to solve; :data:`READY` for a finish).
    rhs : float
        The right-hand side of (12e)'s row (a prepare's).
    finished, violation, cost_scale, objective
        The finish's ``code`` and numbers, as :func:`condensed_step`'s (2 and zeros for a prepare).
    """
    optimize_size()
    kernels = settings[KERNELS]
    if mode & PREPARE:
        planned = _copied(block, layout, x, plan, 1 if mode & SHIFTED else 0)
        code, rhs = call_prepare_sparse(
            kernels[PREPARE_KERNEL], block, layout, settings, float(t), planned, clock, timespec
        )
        return code, rhs, 2, 0.0, 0.0, 0.0
    _solution(block, layout, z)
    code, violation, cost_scale, objective = call_finish_sparse(kernels[FINISH_KERNEL], block, layout, settings, out, P)
    return READY, 0.0, code, violation, cost_scale, objective


@njit(**KERNEL, nogil=True)
def hpipm_step(stable: Any, x: Any, plan: Any, shift: int, t: float, settings: Any, out: Any, clock: int) -> Any:
    """The sparse form's step with HPIPM's active-set guess: prepare, the QP's rows, HPIPM's load and guess, finish.

    ``stable``: the words of :data:`HPIPM_STABLE` (:func:`solvers.packing.pack`), the arguments
    that do not change from step to step, unpacked here: the block and its layout, the sparse
    QP's arrays ``(perm, P_data, P_indices, P_indptr, A_data, A_indices, A_indptr, q, l, u, lb,
    ub)`` (``A_data``, ``l`` and ``u`` written, as :meth:`~lmpc_cvx.step.pipeline.Pipeline.qp`
    writes them), the backend's handles (:meth:`solvers.hpipm_handles.GuessHandles.guess_handles`),
    whose :func:`~solvers.hpipm_held.guess_step` loads the QP and guesses ``z``, the QP's
    solution, and the clock's scratch. ``shift`` 1: ``plan`` is the previous step's, rolled out a
    step on (:data:`SHIFTED`). The other arguments are :func:`sparse_step`'s.

    Returns
    -------
    route : int
        :data:`DONE`, :data:`NOT_PREPARED` (``flag`` the prepare's code), :data:`NOT_GUESSED`
        (loaded, not answered: ``flag`` and ``held`` are ``guess_step``'s route and code) or
        :data:`NOT_PACKED` (``stable`` is not of :data:`HPIPM_STABLE` as this kernel was
        compiled: nothing done).
    flag, held : int
        As above (:data:`READY` and 0 when done).
    code, violation, cost_scale, objective
        The finish's, as :func:`condensed_step`'s.
    rhs : float
        The right-hand side of (12e)'s row.

    Notes
    -----
    The block's ``stamps`` receive the clock after the warm start and the linearization (the
    prepare's), after the QP's rows, after the guess and after the finish.
    """
    optimize_size()
    if stable.shape[0] != HPIPM_STABLE_SLOTS or stable[0] != HPIPM_STABLE_SIGNATURE:  # compiled for others
        return NOT_PACKED, NOT_PACKED, 0, 2, 0.0, 0.0, 0.0, 0.0
    block, layout, qp, hpipm, z, timespec = _unpack_hpipm_stable(stable)
    kernels = settings[KERNELS]
    planned = _copied(block, layout, x, plan, shift)
    code, rhs = call_prepare_sparse(
        kernels[PREPARE_KERNEL], block, layout, settings, float(t), planned, clock, timespec
    )
    if code != READY:
        return NOT_PREPARED, code, 0, 2, 0.0, 0.0, 0.0, rhs
    perm, P_data, P_indices, P_indptr, A_data, A_indices, A_indptr, q, l, u, lb, ub = qp
    vals, beq, _ = read_sparse(block, layout)
    sparse_rows(vals, perm, A_data, beq, rhs, l, u)
    stamps = view1(block, layout, STAMPS)
    stamps[2] = monotonic(clock, timespec)
    sources = (P_data, A_data, q, l, u, lb, ub)
    matrices = (P_indptr, P_indices, P_data, A_indptr, A_indices, A_data, q, l, u, lb, ub)
    route, held = guess_step(hpipm, sources, matrices, z)
    stamps[3] = monotonic(clock, timespec)
    if route != GUESSED:
        return NOT_GUESSED, route, held, 2, 0.0, 0.0, 0.0, rhs
    _solution(block, layout, z)
    P = (P_data, P_indices, P_indptr)
    code, violation, cost_scale, objective = call_finish_sparse(kernels[FINISH_KERNEL], block, layout, settings, out, P)
    stamps[4] = monotonic(clock, timespec)
    return DONE, READY, 0, code, violation, cost_scale, objective, rhs


@njit(**HELPER)
def _daqp_solve(
    H: Any, f: Any, constraints: Any, daqp: Any, ldp: Any, z: Any, stamps: Any, clock: int, timespec: Any
) -> Any:
    """The backend's update (``[ub; u]``, ``[lb; l]`` and the QP or its least-distance form) and DAQP's solve.

    ``ldp``: the least-distance form ``(L, U, y)`` or ``None`` (pruned by Numba: no stage).
    Returns ``(route, flag, iterations)`` with ``route`` :data:`DONE` for an answer to check,
    :data:`NOT_UPDATED` (nothing done: the problem no longer points at the backend's arrays, or
    the least-distance form does not apply) or :data:`UPDATE_FAILED`.
    """
    Arow, l, u, lb, ub = constraints
    Hd, fd, Ad, bupper, blower, functions, work, qp, mask, pointers, expected, result, lam = daqp
    nb = lb.shape[0]
    for i in range(nb):
        bupper[i] = ub[i]
        blower[i] = lb[i]
    for i in range(u.shape[0]):
        bupper[nb + i] = u[i]
        blower[nb + i] = l[i]
    if ldp is None:
        y = z  # DAQP's answer is the QP's
        m = f.shape[0]
        for i in range(m):
            fd[i] = f[i]
            for j in range(m):
                Hd[i, j] = H[i, j]
        for i in range(Arow.shape[0]):
            for j in range(m):
                Ad[i, j] = Arow[i, j]
    else:
        L, U, y = ldp
    stamps[2] = monotonic(clock, timespec)
    if ldp is not None and not least_distance(H, f, Arow, True, L, U, Ad, fd):
        return NOT_UPDATED, 0, 0  # the backend leaves this P to DAQP
    done, flag = update(functions, work, qp, mask, pointers, expected)
    stamps[5] = monotonic(clock, timespec)
    if done == NOT_ATTEMPTED:
        return NOT_UPDATED, 0, 0
    if done != SOLVED:
        stamps[3] = stamps[5]
        return UPDATE_FAILED, flag, 0
    flag, iterations, _ = solve(functions, work, result, y, lam)
    if ldp is not None:
        primal(U, y, z)
    stamps[3] = monotonic(clock, timespec)
    return DONE, flag, iterations
