"""The phases of a step, compiled once each and called by address.

Numba compiles a kernel with a copy of each kernel it calls (linked into its module, optimized
and turned into machine code again), so a kernel called from two places, or from an entry that
is compiled once per argument type, costs its compilation again each time. The step's kernels
therefore call one another through their native addresses (:func:`lmpc_cvx.kernels.linking.by_address`),
which :func:`addresses` reads from the kernels' compiled (or cached) code when a pipeline makes
its first settings,
so that each is compiled once, alone:

* the entries of :mod:`lmpc_cvx.step.compiled` call a prepare (:func:`prepare_condensed`,
  :func:`prepare_sparse`) and a finish (:func:`finish_condensed`, :func:`finish_sparse`);
* a prepare calls the trajectory's derivatives (:func:`~lmpc_cvx.kernels.reference.sine_derivatives`
  or :func:`~lmpc_cvx.kernels.reference.figure_eight_derivatives`, whichever the run's is: the
  two take the same arguments, so one call serves both and only the run's is compiled), the law
  and the warm start (:func:`~lmpc_cvx.kernels.horizon.predict`), the linearization
  (:func:`~lmpc_cvx.kernels.horizon.linearize`) and condensing (:func:`~lmpc_cvx.kernels.qp.condense`)
  or the sparse QP's numbers (:func:`~lmpc_cvx.kernels.qp.sparse_values`).

An address is that of the kernel compiled for the types of the arguments its caller passes:
:func:`addresses` takes them as ``numba.typeof`` of the same objects (the block, its layout, the
settings, the outputs) or of the same arrays (the records of :class:`~lmpc_cvx.step.buffers.Buffers`,
the views of the block the caller reads). A phase reads its inputs from the block: the entry
copies the measured state, the plan and the QP's solution there first.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
from numba import types

from solvers.native import monotonic

from ..kernels import HELPER, STAGE, background, njit
from ..kernels.finish import certify_first, condensed_plan, dense_objective, sparse_objective, sparse_plan
from ..kernels.horizon import linearize, predict
from ..kernels.linking import address, by_address, declare, optimize_size
from ..kernels.qp import condense, contraction_row, sparse_values
from ..kernels.records import Answer
from ..kernels.reference import FIGURE_EIGHT, SINE, augment, figure_eight_derivatives, sine_derivatives
from .layout import (
    AROW,
    OFFSETS,
    PLAN,
    Q_SCALED,
    STAMPS,
    T,
    U,
    W,
    Z,
    read_box,
    read_condensed,
    read_costs,
    read_gains,
    read_linearization,
    read_reference,
    read_sparse,
    read_vehicle,
    read_warm_start,
    view1,
    view2,
    view3,
)

#: What a prepare found: a QP to solve, or why there is none.
READY, LAW_NOT_FINITE, SLOW_REFERENCE, DIVERGED, NON_FINITE = 0, 1, 2, 3, 4


class Settings(NamedTuple):
    """The numbers of a run that the compiled step reads (:meth:`~lmpc_cvx.step.pipeline.Pipeline.settings`).

    Attributes
    ----------
    kind : int
        The trajectory whose derivatives the step computes (:data:`~lmpc_cvx.kernels.reference.SINE`,
        :data:`~lmpc_cvx.kernels.reference.FIGURE_EIGHT`) or 0 (already in the block).
    params : tuple of 3 float
        The trajectory's parameters (zeros after its own; zeros for 0).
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
    kernels : tuple of int
        The addresses of the kernels the step calls, in the order of :data:`DERIVATIVES` ..
        :data:`FINISH_KERNEL` (:func:`addresses`; 0 for the derivatives of a trajectory without
        a kernel).

    Only numbers: a tuple holding an array costs compiled code a reference count per array at
    each pass to a stage and each field read.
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
    kernels: Any


#: The index of ``contraction`` and ``kernels`` in :class:`Settings`.
CONTRACTION, KERNELS = Settings._fields.index("contraction"), Settings._fields.index("kernels")


#: The calls by address: the derivatives (either trajectory's), the warm start, the linearization,
#: condensing, the sparse QP's numbers.
call_derivatives = by_address(sine_derivatives, types.none)
declare(figure_eight_derivatives, types.none)  # called by the same call
call_predict = by_address(predict, types.Tuple((types.float64, types.boolean)))
call_linearize = by_address(linearize, types.none)
call_condense, call_sparse_values = by_address(condense, types.boolean), by_address(sparse_values, types.none)
#: The places of the addresses in ``Settings.kernels``: the prepare's callees, then the form's
#: prepare and finish.
DERIVATIVES, PREDICT, LINEARIZE, QP, PREPARE_KERNEL, FINISH_KERNEL = range(6)


@njit(**STAGE)
def _prepare(block: Any, layout: Any, s: Settings, t: float, planned: int, clock: int, timespec: Any) -> int:
    """The reference on the horizon, the law at ``x_bar_0``, the warm start and the linearization along it.

    The measured state is ``x_bar_0`` and the plan the block's first ``planned`` rows of ``plan``
    (the entry's copies).
    """
    kernels, ts, offsets = s.kernels, view1(block, layout, T), view1(block, layout, OFFSETS)
    for k in range(ts.shape[0]):
        ts[k] = t + offsets[k]
    ref = read_reference(block, layout)
    if s.kind != 0:
        call_derivatives(kernels[DERIVATIVES], ts, s.params, ref.D)
    slowest = augment(ref)
    ws, vehicle = read_warm_start(block, layout), read_vehicle(block, layout, s.coriolis)
    fastest, finite = call_predict(
        kernels[PREDICT],
        vehicle,
        read_gains(block, layout),
        read_box(block, layout, s.symmetric),
        ref,
        ws.x_bar[0],
        s.dt,
        s.rk4,
        view2(block, layout, PLAN)[:planned],
        ws,
    )
    view1(block, layout, STAMPS)[0] = monotonic(clock, timespec)
    if not finite:
        return LAW_NOT_FINITE
    if not slowest >= s.min_speed2:  # NaN fails too
        return SLOW_REFERENCE
    if not fastest <= s.speed_limit:
        return DIVERGED
    call_linearize(kernels[LINEARIZE], vehicle, ws, ref.state, s.dt, s.rk4, read_linearization(block, layout))
    return READY


@njit(**STAGE)
def _row(s: Settings, ws: Any, box: Any, row: Any) -> float:
    """The normalized row of (12e) into ``row`` and its right-hand side (zeros and inf when it is off)."""
    if s.contraction:
        return contraction_row(ws.g, ws.h_sat if s.saturated else ws.h, box, row)
    for i in range(row.shape[0]):
        row[i] = 0.0
    return math.inf


@njit(**HELPER)
def prepare_condensed(block: Any, layout: Any, settings: Any, t: float, planned: int, clock: int, timespec: Any) -> int:
    """The condensed prepare: the QP's cost-scaled ``H``, ``f``, (12e)'s row in ``Arow`` and its side in ``u[0]``.

    Returns :data:`READY` or why there is nothing to solve (the arguments: :func:`_prepare`'s).
    """
    optimize_size()
    s = Settings(*settings)
    code = _prepare(block, layout, s, t, planned, clock, timespec)
    if code != READY:
        return code
    box, ws = read_box(block, layout, s.symmetric), read_warm_start(block, layout)
    lin, costs, qp = read_linearization(block, layout), read_costs(block, layout), read_condensed(block, layout)
    finite = call_condense(s.kernels[QP], lin, ws.u_bar, costs, box, qp, s.scale)
    view1(block, layout, U)[0] = _row(s, ws, box, view2(block, layout, AROW)[0, : ws.h.shape[0]])
    view1(block, layout, STAMPS)[1] = monotonic(clock, timespec)
    return READY if finite else NON_FINITE


@njit(**HELPER)
def prepare_sparse(block: Any, layout: Any, settings: Any, t: float, planned: int, clock: int, timespec: Any) -> Any:
    """The sparse prepare: the constraint entries (the (12e) row its last ``n``), ``beq``, ``q``, ``q_scaled``.

    Returns ``(code, rhs)``: :data:`READY` or why there is nothing to solve, and the right-hand
    side of (12e)'s row.
    """
    optimize_size()
    s = Settings(*settings)
    code = _prepare(block, layout, s, t, planned, clock, timespec)
    if code != READY:
        return code, 0.0
    vals, beq, q = read_sparse(block, layout)
    box, ws = read_box(block, layout, s.symmetric), read_warm_start(block, layout)
    lin, q_scaled = read_linearization(block, layout), view1(block, layout, Q_SCALED)
    call_sparse_values(s.kernels[QP], lin, ws.u_bar, view3(block, layout, W), box, vals, beq, q)
    n = ws.h.shape[0]
    rhs = _row(s, ws, box, vals[vals.shape[0] - n :])
    finite = True
    for i in range(vals.shape[0]):
        finite = finite and math.isfinite(vals[i])
    for i in range(beq.shape[0]):
        finite = finite and math.isfinite(beq[i])
    for i in range(q.shape[0]):
        q_scaled[i] = q[i] * s.scale
        finite = finite and math.isfinite(q_scaled[i])
    view1(block, layout, STAMPS)[1] = monotonic(clock, timespec)
    return (READY if finite else NON_FINITE), rhs


@njit(**STAGE)
def _certified(s: Settings, ws: Any, box: Any, answer: Answer) -> Any:
    """The accepting branch of the first thrust's certification (:func:`~lmpc_cvx.kernels.finish.certify_first`)."""
    h_aux = ws.h_sat if s.saturated else ws.h
    return certify_first(answer.thrusts[0], ws.g, h_aux, box, s.tolerances, s.contraction, answer.thrust)


@njit(**HELPER)
def finish_condensed(block: Any, layout: Any, settings: Any, out: Any) -> Any:
    """The condensed finish of the block's solution ``z``: the plan into ``out``, the objective, the certification.

    Returns ``(code, violation, cost_scale, objective)`` (:func:`~lmpc_cvx.step.compiled.condensed_step`'s).
    """
    optimize_size()
    s = Settings(*settings)
    z, box, ws = view1(block, layout, Z), read_box(block, layout, s.symmetric), read_warm_start(block, layout)
    qp, answer = read_condensed(block, layout), Answer(*out)
    condensed_plan(z, box, ws.x_bar, qp, answer)
    objective = dense_objective(qp.H, qp.f, z)
    code, violation, cost_scale = _certified(s, ws, box, answer)
    return code, violation, cost_scale, objective


@njit(**HELPER)
def finish_sparse(block: Any, layout: Any, settings: Any, out: Any, P: Any) -> Any:
    """The sparse finish of the block's solution ``z``, with the scaled Hessian's CSC ``P = (data, indices, indptr)``.

    Returns ``(code, violation, cost_scale, objective)``.
    """
    optimize_size()
    s = Settings(*settings)
    z, box, ws = view1(block, layout, Z), read_box(block, layout, s.symmetric), read_warm_start(block, layout)
    answer = Answer(*out)
    sparse_plan(z, box, ws.x_bar, answer)
    objective = sparse_objective(P[0], P[1], P[2], view1(block, layout, Q_SCALED), z)
    code, violation, cost_scale = _certified(s, ws, box, answer)
    return code, violation, cost_scale, objective


#: The prepares and finishes of the two forms (called by the entries).
_FINISHED = types.Tuple((types.int64, types.float64, types.float64, types.float64))
call_prepare_condensed = by_address(prepare_condensed, types.int64)
call_prepare_sparse = by_address(prepare_sparse, types.Tuple((types.int64, types.float64)))
call_finish_condensed, call_finish_sparse = (
    by_address(finish_condensed, _FINISHED),
    by_address(finish_sparse, _FINISHED),
)


def addresses(buffers: Any, settings: tuple[Any, ...], out: Any, P: Any, timespec: Any) -> tuple[int, ...]:
    """The addresses of the kernels a step of these buffers calls (the settings' ``kernels``).

    Each kernel is compiled (or loaded from the cache) for the types of the arguments its caller
    passes it: the block, its layout, the settings, the outputs, the buffers' records (the same
    views of the block as the caller's) and the settings' fields.

    Parameters
    ----------
    buffers : Buffers
        The pipeline's buffers (their form: condensing or the sparse QP's numbers).
    settings : tuple
        The fields of :class:`Settings` but ``kernels``.
    out : tuple of ndarray
        Outputs of the types a finish is given (the plan's thrusts and states, the first thrust).
    P : tuple of ndarray
        The sparse finish's Hessian ``(data, indices, indptr)`` (of its types; ``None`` for the
        condensed form).
    timespec : ndarray of int64
        The clock's scratch the prepare is given.

    Returns
    -------
    tuple of int
        The addresses, in the order of :data:`DERIVATIVES` .. :data:`FINISH_KERNEL`.
    """
    f = numba.typeof
    kernels = [0] * (FINISH_KERNEL + 1)
    b, s = buffers, Settings._make((*settings, tuple(kernels)))
    # the linearization and the QP's numbers compile in a second process meanwhile (where Numba's
    # cache lacks them and the machine has two CPUs): nothing the others compile calls them
    linearizing = tuple(map(f, (b.vehicle, b.ws, b.ref.state, s.dt, s.rk4, b.lin)))
    if b.form == "condensed":
        qp_kernel, qp_types = condense, tuple(map(f, (b.lin, b.ws.u_bar, b.costs, b.box, b.condensed, s.scale)))
    else:
        vals, beq, q = b.sparse
        qp_kernel, qp_types = sparse_values, tuple(map(f, (b.lin, b.ws.u_bar, b.costs.W, b.box, vals, beq, q)))
    elsewhere = background.start([(linearize, linearizing), (qp_kernel, qp_types)])
    try:
        _compile_here(b, s, settings, out, P, timespec, kernels)
    except BaseException:  # an interrupt or an error while compiling here: no process left behind
        elsewhere.stop()
        raise
    elsewhere.wait()
    kernels[LINEARIZE] = address(linearize, linearizing)
    kernels[QP] = address(qp_kernel, qp_types)
    return tuple(kernels)


def _compile_here(
    b: Any, s: Settings, settings: tuple[Any, ...], out: Any, P: Any, timespec: Any, kernels: list[int]
) -> None:
    """The addresses of the derivatives, the warm start, the prepare and the finish into ``kernels``."""
    f = numba.typeof
    if s.kind in (SINE, FIGURE_EIGHT):
        kernel = sine_derivatives if s.kind == SINE else figure_eight_derivatives
        kernels[DERIVATIVES] = address(kernel, (f(b.t), f(s.params), f(b.D)))
    plan = b.plan_view[:0]
    predicting = (b.vehicle, b.gains, b.box, b.ref, b.ws.x_bar[0], s.dt, s.rk4, plan, b.ws)
    kernels[PREDICT] = address(predict, tuple(map(f, predicting)))
    common = (f(b.block), f(b.layout), f((*settings, tuple(kernels))))  # the addresses' values do not change types
    prepared = (*common, numba.float64, numba.int64, numba.int64, f(timespec))
    if b.form == "condensed":
        kernels[PREPARE_KERNEL] = address(prepare_condensed, prepared)
        kernels[FINISH_KERNEL] = address(finish_condensed, (*common, f(out)))
    else:
        kernels[PREPARE_KERNEL] = address(prepare_sparse, prepared)
        kernels[FINISH_KERNEL] = address(finish_sparse, (*common, f(out), f(P)))
