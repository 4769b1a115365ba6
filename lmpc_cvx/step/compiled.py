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
saves the Python round trip of the solve. One entry per form is also one compilation per form:
Numba compiles each entry with all it calls, so the entries share nothing but their sources.
The stages between (:func:`_head`, :func:`_condensed`, ...) are inlined into the entry
(:data:`~lmpc_cvx.kernels.STAGE`), the kernels they call compiled once each.

Each prepare returns :data:`READY` or why there is nothing to solve: the law not finite at the
state (:data:`LAW_NOT_FINITE`), a reference too slow on the horizon (:data:`SLOW_REFERENCE`), a
diverged warm start (:data:`DIVERGED`) or a non-finite QP (:data:`NON_FINITE`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from solvers.daqp_compiled import solve, update
from solvers.daqp_native import NOT_ATTEMPTED, SOLVED
from solvers.ldp import least_distance, primal
from solvers.native import monotonic

from ..kernels import HELPER, KERNEL, STAGE, njit
from ..kernels.finish import certify_first, condensed_plan, dense_objective, sparse_objective, sparse_plan
from ..kernels.horizon import linearize, predict
from ..kernels.qp import condense, contraction_row, sparse_values
from ..kernels.records import Answer, Box, Condensed, Costs, Gains, Linearization, Reference, Sparse, Vehicle, WarmStart
from ..kernels.reference import augment, derivatives

#: What a prepare found: a QP to solve, or why there is none.
READY, LAW_NOT_FINITE, SLOW_REFERENCE, DIVERGED, NON_FINITE = 0, 1, 2, 3, 4
#: The routes of :func:`condensed_step`.
DONE, NOT_PREPARED, UNUSUAL, UPDATE_FAILED, NOT_UPDATED = 0, 1, 2, 3, 4
#: The parts of a step that :func:`condensed_step` and :func:`sparse_step` make (flags of their ``mode``).
PREPARE, SOLVE, FINISH = 1, 2, 4
#: A whole step with DAQP.
WHOLE = PREPARE | SOLVE | FINISH

#: The arrays of a step in the block, in the order :func:`records` reads them, with their numbers
#: of dimensions: the horizon's times and offsets, then the records' fields in their own order.
_BLOCK = (
    ("t", 1),
    ("offsets", 1),
    *(("D", 3), ("eta", 2), ("eta_dot", 2), ("eta_ddot", 2), ("state", 2)),  # Reference
    *(("h", 1), ("g", 1), ("h_sat", 1), ("x_bar", 2), ("u_bar", 2)),  # WarmStart
    *(("A", 3), ("B", 3), ("error", 2)),  # Linearization
    *(("Kp", 2), ("Kd", 2)),  # Gains
    *(("M", 2), ("Minv", 2), ("Dl", 2), ("Dq", 1), ("Bm", 2), ("Bp", 2)),  # Vehicle (its coriolis flag apart)
    *(("lower", 1), ("upper", 1), ("center", 1), ("radius", 1), ("reach", 1)),  # Box (its symmetry apart)
    *(("W", 3), ("Rbar2", 2), ("q_u", 1)),  # Costs
    *(("G", 3), ("w_bar", 1), ("H", 2), ("f", 1)),  # Condensed
    *(("Arow", 2), ("l", 1), ("u", 1), ("lb", 1), ("ub", 1)),  # the condensed QP's constraints
    *(("vals", 1), ("beq", 1), ("q", 1)),  # Sparse
    ("q_scaled", 1),
    ("stamps", 1),
)
#: Their names.
BLOCK = tuple(name for name, _ in _BLOCK)
#: Their numbers of dimensions.
BLOCK_NDIM = tuple(ndim for _, ndim in _BLOCK)


class StepRecords(NamedTuple):
    """The block read as records (:func:`records`)."""

    t: Any
    offsets: Any
    ref: Reference
    ws: WarmStart
    lin: Linearization
    gains: Gains
    vehicle: Vehicle
    box: Box
    costs: Costs
    qp: Condensed
    constraints: Any  # (Arow, l, u, lb, ub)
    sparse: Sparse
    q_scaled: Any
    stamps: Any


class Settings(NamedTuple):
    """The numbers of a run that the compiled step reads (:meth:`~lmpc_cvx.step.pipeline.Pipeline.settings`).

    Attributes
    ----------
    kind : int
        The trajectory whose derivatives the step computes (:data:`~lmpc_cvx.kernels.reference.SINE`,
        :data:`~lmpc_cvx.kernels.reference.FIGURE_EIGHT`) or 0 (already in the block).
    params : ndarray
        The trajectory's parameters.
    dt, rk4, coriolis, symmetric : float and bool
        The step, the integrator (``rk4``: ``True``, or ``None`` for Euler, so that an Euler run
        compiles no RK4 code), the model's Coriolis terms, the box's symmetry.
    min_speed2, speed_limit : float
        The smallest squared reference speed allowed; the largest speed of a warm start that
        has not diverged.
    saturated, contraction : bool
        Whether (12e)'s auxiliary thrust is ``h_sat`` (else ``h``); whether (12e) is imposed.
    scale : float
        The run's cost scale.
    tolerances : tuple of float
        ``(BOUND_PROJECTION_RTOL, CONTRACTION_RTOL)``.
    """

    kind: int
    params: Any
    dt: float
    rk4: bool | None
    coriolis: bool
    symmetric: bool
    min_speed2: float
    speed_limit: float
    saturated: bool
    contraction: bool
    scale: float
    tolerances: Any


@njit(**HELPER)
def _v1(block: Any, layout: Any, i: int) -> Any:
    o = layout[i, 0]
    return block[o : o + layout[i, 1]]


@njit(**HELPER)
def _v2(block: Any, layout: Any, i: int) -> Any:
    o, a, b = layout[i, 0], layout[i, 1], layout[i, 2]
    return block[o : o + a * b].reshape((a, b))


@njit(**HELPER)
def _v3(block: Any, layout: Any, i: int) -> Any:
    o, a, b, c = layout[i, 0], layout[i, 1], layout[i, 2], layout[i, 3]
    return block[o : o + a * b * c].reshape((a, b, c))


@njit(**STAGE)
def records(block: Any, layout: Any, coriolis: bool, symmetric: bool) -> StepRecords:
    """The block's arrays as the kernels' records, read in the order of :data:`BLOCK`.

    Parameters
    ----------
    block : ndarray
        The step's arrays (:class:`~lmpc_cvx.step.buffers.Buffers`').
    layout : ndarray of int64, shape (len(BLOCK), 4)
        Each array's offset in ``block`` and its dimensions.
    coriolis, symmetric : bool
        The vehicle's Coriolis flag and the box's symmetry (not in the block).

    Returns
    -------
    StepRecords
    """
    i = layout.shape[0] - layout.shape[0]  # a run-time 0: one compiled view per rank, not one per index
    return StepRecords(
        _v1(block, layout, i),
        _v1(block, layout, i + 1),
        Reference(
            _v3(block, layout, i + 2),
            _v2(block, layout, i + 3),
            _v2(block, layout, i + 4),
            _v2(block, layout, i + 5),
            _v2(block, layout, i + 6),
        ),
        WarmStart(
            _v1(block, layout, i + 7),
            _v1(block, layout, i + 8),
            _v1(block, layout, i + 9),
            _v2(block, layout, i + 10),
            _v2(block, layout, i + 11),
        ),
        Linearization(_v3(block, layout, i + 12), _v3(block, layout, i + 13), _v2(block, layout, i + 14)),
        Gains(_v2(block, layout, i + 15), _v2(block, layout, i + 16)),
        Vehicle(
            _v2(block, layout, i + 17),
            _v2(block, layout, i + 18),
            _v2(block, layout, i + 19),
            _v1(block, layout, i + 20),
            coriolis,
            _v2(block, layout, i + 21),
            _v2(block, layout, i + 22),
        ),
        Box(
            _v1(block, layout, i + 23),
            _v1(block, layout, i + 24),
            _v1(block, layout, i + 25),
            _v1(block, layout, i + 26),
            _v1(block, layout, i + 27),
            symmetric,
        ),
        Costs(_v3(block, layout, i + 28), _v2(block, layout, i + 29), _v1(block, layout, i + 30)),
        Condensed(
            _v3(block, layout, i + 31),
            _v1(block, layout, i + 32),
            _v2(block, layout, i + 33),
            _v1(block, layout, i + 34),
        ),
        (
            _v2(block, layout, i + 35),
            _v1(block, layout, i + 36),
            _v1(block, layout, i + 37),
            _v1(block, layout, i + 38),
            _v1(block, layout, i + 39),
        ),
        Sparse(_v1(block, layout, i + 40), _v1(block, layout, i + 41), _v1(block, layout, i + 42)),
        _v1(block, layout, i + 43),
        _v1(block, layout, i + 44),
    )


@njit(**STAGE)
def _head(r: StepRecords, x: Any, plan: Any, t: float, s: Settings, clock: int, timespec: Any) -> int:
    """The reference on the horizon, the law at ``x``, the warm start and the linearization along it."""
    ts = r.t
    for k in range(ts.shape[0]):
        ts[k] = t + r.offsets[k]
    derivatives(s.kind, ts, s.params, r.ref.D)
    slowest = augment(r.ref)
    fastest, finite = predict(r.vehicle, r.gains, r.box, r.ref, x, s.dt, s.rk4, plan, r.ws)
    r.stamps[0] = monotonic(clock, timespec)
    if not finite:
        return LAW_NOT_FINITE
    if not slowest >= s.min_speed2:  # NaN fails too
        return SLOW_REFERENCE
    if not fastest <= s.speed_limit:
        return DIVERGED
    linearize(r.vehicle, r.ws, r.ref.state, s.dt, s.rk4, r.lin)
    return READY


@njit(**STAGE)
def _row(r: StepRecords, s: Settings, row: Any) -> float:
    """The normalized row of (12e) into ``row`` and its right-hand side (zeros and inf when it is off)."""
    if s.contraction:
        return contraction_row(r.ws.g, r.ws.h_sat if s.saturated else r.ws.h, r.box, row)
    for i in range(row.shape[0]):
        row[i] = 0.0
    return math.inf


@njit(**STAGE)
def _condensed(r: StepRecords, x: Any, plan: Any, t: float, s: Settings, clock: int, timespec: Any) -> int:
    """The condensed prepare on the block's records: :func:`_head`, condensing and the row of (12e)."""
    code = _head(r, x, plan, t, s, clock, timespec)
    if code != READY:
        return code
    finite = condense(r.lin, r.ws.u_bar, r.costs, r.box, r.qp, s.scale)
    Arow, _, u, _, _ = r.constraints
    u[0] = _row(r, s, Arow[0, : r.ws.h.shape[0]])
    r.stamps[1] = monotonic(clock, timespec)
    return READY if finite else NON_FINITE


@njit(**STAGE)
def _condensed_end(r: StepRecords, z: Any, s: Settings, answer: Answer) -> Any:
    """The condensed finish on the block's records: the plan, the objective and :func:`_certified`."""
    condensed_plan(z, r.box, r.ws.x_bar, r.qp, answer)
    objective = dense_objective(r.qp.H, r.qp.f, z)
    return _certified(r, s, answer, objective)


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
    r = records(block, layout, s.coriolis, s.symmetric)
    if mode & PREPARE:
        prepared = _condensed(r, x, plan, t, s, clock, timespec)
        if prepared != READY:
            return NOT_PREPARED, prepared, 0, 2, 0.0, 0.0, 0.0
    flag, iterations = READY, 0
    if mode & SOLVE:
        route, flag, iterations = _daqp_solve(
            r.qp.H, r.qp.f, r.constraints, daqp, daqp[13], z, r.stamps, clock, timespec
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
    code, violation, cost_scale, objective = _condensed_end(r, z, s, Answer(*out))
    if mode & SOLVE:
        r.stamps[4] = monotonic(clock, timespec)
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
    r = records(block, layout, s.coriolis, s.symmetric)
    if mode & PREPARE:
        code, rhs = _sparse_prepared(r, x, plan, t, s, clock, timespec)
        return code, rhs, 2, 0.0, 0.0, 0.0
    answer = Answer(*out)
    sparse_plan(z, r.box, r.ws.x_bar, answer)
    objective = sparse_objective(P[0], P[1], P[2], r.q_scaled, z)
    code, violation, cost_scale, objective = _certified(r, s, answer, objective)
    return READY, 0.0, code, violation, cost_scale, objective


@njit(**STAGE)
def _sparse_prepared(r: StepRecords, x: Any, plan: Any, t: float, s: Settings, clock: int, timespec: Any) -> Any:
    """The sparse prepare on the block's records: :func:`_head`, the QP's numbers, the row of (12e)."""
    code = _head(r, x, plan, t, s, clock, timespec)
    if code != READY:
        return code, 0.0
    vals, beq, q = r.sparse
    sparse_values(r.lin, r.ws.u_bar, r.costs.W, r.box, vals, beq, q)
    n = r.ws.h.shape[0]
    rhs = _row(r, s, vals[vals.shape[0] - n :])
    finite = True
    for i in range(vals.shape[0]):
        finite = finite and math.isfinite(vals[i])
    for i in range(beq.shape[0]):
        finite = finite and math.isfinite(beq[i])
    for i in range(q.shape[0]):
        r.q_scaled[i] = q[i] * s.scale
        finite = finite and math.isfinite(r.q_scaled[i])
    r.stamps[1] = monotonic(clock, timespec)
    return (READY if finite else NON_FINITE), rhs


@njit(**STAGE)
def _certified(r: StepRecords, s: Settings, answer: Answer, objective: float) -> Any:
    h_aux = r.ws.h_sat if s.saturated else r.ws.h
    code, violation, scale = certify_first(
        answer.thrusts[0], r.ws.g, h_aux, r.box, s.tolerances, s.contraction, answer.thrust
    )
    return code, violation, scale, objective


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
