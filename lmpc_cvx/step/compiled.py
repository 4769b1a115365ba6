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
saves the Python round trip of the solve. The prepare's heavy parts are phases compiled alone
(:mod:`lmpc_cvx.step.phases`: the reference, law and warm start, the linearization, condensing,
the sparse QP's numbers) that the entries call by address, so that an entry does not compile
them again; the rest (the row of (12e), DAQP's update and solve, the finish) is inlined into
the entry (:data:`~lmpc_cvx.kernels.STAGE`).

Each prepare returns :data:`READY` or why there is nothing to solve: the law not finite at the
state (:data:`LAW_NOT_FINITE`), a reference too slow on the horizon (:data:`SLOW_REFERENCE`), a
diverged warm start (:data:`DIVERGED`) or a non-finite QP (:data:`NON_FINITE`).
"""

from __future__ import annotations

import math
from typing import Any

from solvers.daqp_compiled import solve, update
from solvers.daqp_native import NOT_ATTEMPTED, SOLVED
from solvers.ldp import least_distance, primal
from solvers.native import monotonic

from ..kernels import HELPER, KERNEL, STAGE, njit
from ..kernels.finish import certify_first, condensed_plan, dense_objective, sparse_objective, sparse_plan
from ..kernels.qp import contraction_row
from ..kernels.records import Answer
from ..kernels.reference import augment
from .layout import (
    AROW,
    BLOCK,
    BLOCK_NDIM,
    OFFSETS,
    PLAN,
    Q_SCALED,
    STAMPS,
    U_BAR,
    StepRecords,
    T,
    U,
    W,
    read_box,
    read_condensed,
    read_constraints,
    read_costs,
    read_gains,
    read_linearization,
    read_reference,
    read_sparse,
    read_vehicle,
    read_warm_start,
    records,
    view1,
    view2,
    view3,
)
from .phases import (
    DERIVATIVES,
    DIVERGED,
    LAW_NOT_FINITE,
    LINEARIZE,
    NON_FINITE,
    PREDICT,
    QP,
    READY,
    SLOW_REFERENCE,
    Settings,
    call_condense,
    call_derivatives,
    call_linearize,
    call_predict,
    call_sparse_values,
)

__all__ = [
    "BLOCK",
    "BLOCK_NDIM",
    "DIVERGED",
    "LAW_NOT_FINITE",
    "NON_FINITE",
    "READY",
    "SLOW_REFERENCE",
    "Settings",
    "StepRecords",
    "condensed_step",
    "records",
    "sparse_step",
]

#: The routes of :func:`condensed_step`.
DONE, NOT_PREPARED, UNUSUAL, UPDATE_FAILED, NOT_UPDATED = 0, 1, 2, 3, 4
#: The parts of a step that :func:`condensed_step` and :func:`sparse_step` make (flags of their ``mode``).
PREPARE, SOLVE, FINISH = 1, 2, 4
#: A whole step with DAQP.
WHOLE = PREPARE | SOLVE | FINISH


@njit(**STAGE)
def _prepare(block: Any, layout: Any, s: Settings, t: float, x: Any, plan: Any, clock: int, timespec: Any) -> int:
    """The reference on the horizon, the law at ``x``, the warm start and the linearization along it.

    The derivatives, the warm start and the linearization are kernels called by address
    (:mod:`~lmpc_cvx.step.phases`); ``x`` and ``plan`` are copied into the block first. The
    records are read here, and passed on one by one (a record passed whole to a stage is a
    reference count per array, compiled at each pass).
    """
    kernels, ts, offsets, stamps = (
        s.kernels,
        view1(block, layout, T),
        view1(block, layout, OFFSETS),
        view1(block, layout, STAMPS),
    )
    for k in range(ts.shape[0]):
        ts[k] = t + offsets[k]
    ref = read_reference(block, layout)
    if s.kind != 0:
        call_derivatives(kernels[DERIVATIVES], ts, s.params, ref.D)
    slowest = augment(ref)
    ws, rows, m = read_warm_start(block, layout), view2(block, layout, PLAN), plan.shape[0]
    x0 = ws.x_bar[0]
    for i in range(x0.shape[0]):
        x0[i] = x[i]
    for j in range(m):
        for i in range(plan.shape[1]):
            rows[j, i] = plan[j, i]
    vehicle, gains, box = (
        read_vehicle(block, layout, s.coriolis),
        read_gains(block, layout),
        read_box(block, layout, s.symmetric),
    )
    fastest, finite = call_predict(kernels[PREDICT], vehicle, gains, box, ref, x0, s.dt, s.rk4, rows[:m], ws)
    stamps[0] = monotonic(clock, timespec)
    if not finite:
        return LAW_NOT_FINITE
    if not slowest >= s.min_speed2:  # NaN fails too
        return SLOW_REFERENCE
    if not fastest <= s.speed_limit:
        return DIVERGED
    lin = read_linearization(block, layout)
    call_linearize(kernels[LINEARIZE], vehicle, ws, ref.state, s.dt, s.rk4, lin)
    return READY


@njit(**STAGE)
def _row(ws: Any, box: Any, s: Settings, row: Any) -> float:
    """The normalized row of (12e) into ``row`` and its right-hand side (zeros and inf when it is off)."""
    if s.contraction:
        return contraction_row(ws.g, ws.h_sat if s.saturated else ws.h, box, row)
    for i in range(row.shape[0]):
        row[i] = 0.0
    return math.inf


@njit(**KERNEL, nogil=True)
def condensed_step(
    block: Any,
    layout: Any,
    x: Any,
    plan: Any,
    t: float,
    settings: Any,
    daqp: Any,
    z: Any,
    out: Any,
    clock: int,
    timespec: Any,
    mode: int,
) -> Any:
    """The condensed form's step, or the parts of it that ``mode`` names: prepare, DAQP's solve, finish.

    Parameters
    ----------
    block, layout : ndarray
        The step's arrays and their layout (:func:`records`).
    x : ndarray, shape (6,)
        The measured state.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out for the warm start; empty: under ``h_sat``.
    t : float
        The time [s]: ``t + offsets`` are the horizon's times.
    settings : tuple
        The fields of :class:`Settings`, in order (the prepare multiplies the Hessian and the
        gradient by its ``scale``).
    daqp : tuple
        With :data:`SOLVE`: the backend's DAQP arrays ``(Hd, fd, Ad, bupper, blower)``
        (``bupper = [ub; u]``, ``blower = [lb; l]``), :class:`solvers.daqp_native.DAQPNative`'s
        handles ``(functions, work, qp, mask, pointers, expected, result)``, DAQP's dual answer
        ``lam`` and the least-distance form, ``(L, U, y)`` or ``None``: with it DAQP's problem is
        the QP in ``y = R z`` (:mod:`solvers.ldp`), ``Hd`` the identity, and DAQP's answer ``y``
        gives ``z = U y``; ``None`` compiles no least-distance code. Otherwise
        :data:`~lmpc_cvx.step.pipeline.NO_DAQP` (of the same types).
    z : ndarray, shape (nN,)
        The QP's solution ``w = (w_0, .., w_{N-1})``: given to :data:`FINISH` alone, out with
        :data:`SOLVE` (DAQP's primal answer).
    out : tuple of ndarray
        The fields of :class:`~lmpc_cvx.kernels.records.Answer`: out, the plan and the first thrust.
    clock : int
        :func:`solvers.native.clock` (0: no phase times).
    timespec : ndarray of int64, shape (2,)
        Scratch of the clock.
    mode : int
        The parts, a sum of :data:`PREPARE`, :data:`SOLVE`, :data:`FINISH` (:data:`WHOLE`: all three).

    Returns
    -------
    route : int
        :data:`DONE` (the parts are done), :data:`NOT_PREPARED` (nothing to solve: ``flag`` is
        the prepare's code), :data:`NOT_UPDATED` (prepared, not solved: DAQP's problem no longer
        points at the backend's arrays, or the least-distance form does not apply),
        :data:`UNUSUAL` (solved; the answer is not a usable finite one), :data:`UPDATE_FAILED`
        (DAQP's update failed; nothing solved).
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
    s = Settings(*settings)
    b, o = block, layout
    stamps, qp, box = view1(b, o, STAMPS), read_condensed(b, o), read_box(b, o, s.symmetric)
    if mode & PREPARE:
        prepared = _prepare(b, o, s, t, x, plan, clock, timespec)
        if prepared == READY:  # condensing (by address) and the row of (12e)
            lin, us, costs = read_linearization(b, o), view2(b, o, U_BAR), read_costs(b, o)
            finite = call_condense(s.kernels[QP], lin, us, costs, box, qp, s.scale)
            Arow, u = view2(b, o, AROW), view1(b, o, U)
            u[0] = _row(read_warm_start(b, o), box, s, Arow[0, : us.shape[1]])
            stamps[1] = monotonic(clock, timespec)
            prepared = READY if finite else NON_FINITE
        if prepared != READY:
            return NOT_PREPARED, prepared, 0, 2, 0.0, 0.0, 0.0
    flag, iterations = READY, 0
    if mode & SOLVE:
        route, flag, iterations = _daqp_solve(
            qp.H, qp.f, read_constraints(b, o), daqp, daqp[13], z, stamps, clock, timespec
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
    answer, ws = Answer(*out), read_warm_start(b, o)
    condensed_plan(z, box, ws.x_bar, qp, answer)
    objective = dense_objective(qp.H, qp.f, z)
    code, violation, cost_scale = certify_first(
        answer.thrusts[0], ws.g, ws.h_sat if s.saturated else ws.h, box, s.tolerances, s.contraction, answer.thrust
    )
    if mode & SOLVE:
        stamps[4] = monotonic(clock, timespec)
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
    s = Settings(*settings)
    b, o = block, layout
    box, ws = read_box(b, o, s.symmetric), read_warm_start(b, o)
    if mode & PREPARE:
        code, rhs = _sparse_prepared(b, o, s, t, x, plan, clock, timespec)
        return code, rhs, 2, 0.0, 0.0, 0.0
    answer = Answer(*out)
    sparse_plan(z, box, ws.x_bar, answer)
    objective = sparse_objective(P[0], P[1], P[2], view1(b, o, Q_SCALED), z)
    code, violation, cost_scale = certify_first(
        answer.thrusts[0], ws.g, ws.h_sat if s.saturated else ws.h, box, s.tolerances, s.contraction, answer.thrust
    )
    return READY, 0.0, code, violation, cost_scale, objective


@njit(**STAGE)
def _sparse_prepared(
    block: Any, layout: Any, s: Settings, t: float, x: Any, plan: Any, clock: int, timespec: Any
) -> Any:
    """The sparse prepare: :func:`_prepare`, the QP's numbers (by address), the row of (12e)."""
    code = _prepare(block, layout, s, t, x, plan, clock, timespec)
    if code != READY:
        return code, 0.0
    b, o = block, layout
    vals, beq, q = read_sparse(b, o)
    box, ws, q_scaled = read_box(b, o, s.symmetric), read_warm_start(b, o), view1(b, o, Q_SCALED)
    call_sparse_values(s.kernels[QP], read_linearization(b, o), ws.u_bar, view3(b, o, W), box, vals, beq, q)
    n = ws.h.shape[0]
    rhs = _row(ws, box, s, vals[vals.shape[0] - n :])
    finite = True
    for i in range(vals.shape[0]):
        finite = finite and math.isfinite(vals[i])
    for i in range(beq.shape[0]):
        finite = finite and math.isfinite(beq[i])
    for i in range(q.shape[0]):
        q_scaled[i] = q[i] * s.scale
        finite = finite and math.isfinite(q_scaled[i])
    view1(b, o, STAMPS)[1] = monotonic(clock, timespec)
    return (READY if finite else NON_FINITE), rhs


@njit(**HELPER)
def _daqp_solve(
    H: Any, f: Any, constraints: Any, daqp: Any, ldp: Any, z: Any, stamps: Any, clock: int, timespec: Any
) -> Any:
    """The backend's update (``[ub; u]``, ``[lb; l]`` and the QP or its least-distance form) and DAQP's solve.

    ``ldp``: ``daqp``'s least-distance form ``(L, U, y)`` or ``None`` (pruned by Numba: no stage).
    Returns ``(route, flag, iterations)`` with ``route`` :data:`DONE` for an answer to check,
    :data:`NOT_UPDATED` (nothing done: the problem no longer points at the backend's arrays, or
    the least-distance form does not apply) or :data:`UPDATE_FAILED`.
    """
    Arow, l, u, lb, ub = constraints
    Hd, fd, Ad, bupper, blower, functions, work, qp, mask, pointers, expected, result, lam, _ = daqp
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
