"""The usual condensed LMPC step in one or few compiled calls, from the measured state to the certified thrust.

:func:`condensed_prepare` makes the step up to its condensed QP in one call: the reference, the
warm start (:func:`~lmpc_cvx.compiled_qp.warm_start`), the linearization and condensing with
the row of (12e) (:func:`~lmpc_cvx.compiled_qp.linearize_condensed`). The lean step
(:class:`~lmpc_cvx.leanstep.LeanStep`) calls it for every backend on the condensed form, then
builds the QP of its arrays and solves it with the backend.

:func:`condensed_daqp_step` makes the whole step with the :class:`~solvers.daqp_.DAQPBackend`
in one call: :func:`condensed_prepare`, the QP's numbers copied into DAQP's arrays as the
backend's update copies them, DAQP's update and solve on the backend's own workspace
(:func:`solvers.daqp_native.update_and_solve`), and the plan, the objective and the
certification of the first thrust (:func:`~lmpc_cvx.compiled_answer.finish_condensed`). The
same kernels in the same order on the same numbers as the lean step with the backend's
``resolve``: the applied thrust and the record are bitwise the same, and so is DAQP's working
set carried to the next step.

Whatever the lean step hands to the general route, these calls hand back before a solver is
touched (:data:`GENERAL`, or ``ready`` False): a law not finite at the state, a diverged warm
start, a reference too slow on the horizon (the general route raises its error), a non-finite
QP, a DAQP problem that no longer points at the backend's arrays. A solve whose answer is not a
usable finite one (:data:`UNUSUAL`) and an update that fails (:data:`UPDATE_FAILED`) come back
with DAQP's flag, for the general end of a step.
"""

from __future__ import annotations

import math
from typing import Any

from solvers.daqp_native import NOT_ATTEMPTED, SOLVED

from .compiled import AVAILABLE, figure_eight_derivatives, sine_derivatives
from .compiled import njit as njit

if AVAILABLE:  # without Numba the step is never compiled (LeanStep keeps its phases)
    from solvers.daqp_compiled import solve, update
    from solvers.ldp import least_distance, primal
    from solvers.native import monotonic
from .compiled_answer import finish_condensed
from .compiled_qp import linearize_condensed, warm_start

#: The routes of :func:`condensed_daqp_step`.
DONE, GENERAL, UNUSUAL, UPDATE_FAILED = 0, 1, 2, 3

#: The arrays of a step in the block of :class:`~lmpc_cvx.steppath.StepPath`, in order, with the
#: number of dimensions the kernel views each with.
_BLOCK = (
    ("t", 1),
    ("offsets", 1),
    ("D", 3),
    ("eta", 2),
    ("eta_dot", 2),
    ("eta_ddot", 2),
    ("state", 2),
    ("h", 1),
    ("g", 1),
    ("h_sat", 1),
    ("x_bar", 2),
    ("u_bar", 2),
    ("A", 3),
    ("B", 3),
    ("error", 2),
    ("Kp", 2),
    ("Kd", 2),
    ("M", 2),
    ("Minv", 2),
    ("Dl", 2),
    ("Dq", 1),
    ("Bm", 2),
    ("Bp", 2),
    ("lower", 1),
    ("upper", 1),
    ("center", 1),
    ("radius", 1),
    ("reach", 1),
    ("W", 3),
    ("Rbar2", 2),
    ("q_u", 1),
    ("G", 3),
    ("w_bar", 1),
    ("H", 2),
    ("f", 1),
    ("Arow", 2),
    ("l", 1),
    ("u", 1),
    ("lb", 1),
    ("ub", 1),
    ("stamps", 1),
)
#: Their names.
BLOCK = tuple(name for name, _ in _BLOCK)
#: Their numbers of dimensions.
BLOCK_NDIM = tuple(ndim for _, ndim in _BLOCK)
(
    _T,
    _OFFSETS,
    _D,
    _ETA,
    _ETA_DOT,
    _ETA_DDOT,
    _STATE,
    _H_LAW,
    _G_ROW,
    _H_SAT,
    _X_BAR,
    _U_BAR,
    _A,
    _B,
    _ERROR,
    _KP,
    _KD,
    _M,
    _MINV,
    _DL,
    _DQ,
    _BM,
    _BP,
    _LOWER,
    _UPPER,
    _CENTER,
    _RADIUS,
    _REACH,
    _W,
    _RBAR2,
    _Q_U,
    _G,
    _W_BAR,
    _HESSIAN,
    _GRADIENT,
    _AROW,
    _L,
    _U,
    _LB,
    _UB,
    _STAMPS,
) = range(len(BLOCK))

#: The trajectories whose derivatives the step computes itself (``kind`` of :func:`condensed_daqp_step`).
DERIVATIVES_GIVEN, SINE, FIGURE_EIGHT = 0, 1, 2


@njit(cache=True)
def _v1(block: Any, layout: Any, i: int) -> Any:
    o = layout[i, 0]
    return block[o : o + layout[i, 1]]


@njit(cache=True)
def _v2(block: Any, layout: Any, i: int) -> Any:
    o, a, b = layout[i, 0], layout[i, 1], layout[i, 2]
    return block[o : o + a * b].reshape((a, b))


@njit(cache=True)
def _v3(block: Any, layout: Any, i: int) -> Any:
    o, a, b, c = layout[i, 0], layout[i, 1], layout[i, 2], layout[i, 3]
    return block[o : o + a * b * c].reshape((a, b, c))


@njit(cache=True, nogil=True)
def condensed_prepare(
    block: Any,
    layout: Any,
    x: Any,
    plan: Any,
    t: float,
    kind: int,
    params: Any,
    dt: float,
    rk4: bool,
    cor: bool,
    symmetric: bool,
    min_speed2: float,
    speed_limit: float,
    saturated: bool,
    on: bool,
    scale: float,
    clock: int,
    timespec: Any,
) -> Any:
    """The step up to its condensed QP: the reference, the warm start, the linearization and condensing.

    What :func:`condensed_daqp_step` computes before DAQP is touched (the same calls on the
    block's arrays); the lean step (:class:`~lmpc_cvx.leanstep.LeanStep`) makes it in this one
    call for every backend on the condensed form, then builds the QP of the block's arrays
    (:meth:`~lmpc_cvx.steppath.StepPath.build`).

    Parameters
    ----------
    block, layout, x, plan, t, kind, params, dt, rk4, cor, symmetric, min_speed2, speed_limit, saturated, on, scale
        As :func:`condensed_daqp_step`.
    clock : int
        :func:`solvers.native.clock` (0: no phase times).
    timespec : ndarray of int64, shape (2,)
        Scratch of the clock.

    Returns
    -------
    ready : bool
        False (nothing to solve: the general route takes the step) for a law not finite at the
        state, a diverged warm start, a reference too slow on the horizon or a non-finite QP.
    rhs : float
        The right-hand side of (12e)'s row (in the block's ``u[0]`` too).

    Notes
    -----
    The block's ``stamps`` receive the clock after the warm start and after the linearization
    [s, :func:`time.perf_counter`'s time base].
    """
    times = _v1(block, layout, _STAMPS)
    ts = _v1(block, layout, _T)
    offsets = _v1(block, layout, _OFFSETS)
    for k in range(ts.shape[0]):
        ts[k] = t + offsets[k]
    D = _v3(block, layout, _D)
    if kind == SINE:
        sine_derivatives(ts, params, D)
    elif kind == FIGURE_EIGHT:
        figure_eight_derivatives(ts, params, D)
    eta, eta1, eta2 = _v2(block, layout, _ETA), _v2(block, layout, _ETA_DOT), _v2(block, layout, _ETA_DDOT)
    state = _v2(block, layout, _STATE)
    h, g, h_sat = _v1(block, layout, _H_LAW), _v1(block, layout, _G_ROW), _v1(block, layout, _H_SAT)
    xs, us = _v2(block, layout, _X_BAR), _v2(block, layout, _U_BAR)
    Kp, Kd = _v2(block, layout, _KP), _v2(block, layout, _KD)
    M, Minv, Dl = _v2(block, layout, _M), _v2(block, layout, _MINV), _v2(block, layout, _DL)
    Dq, B, Bp = _v1(block, layout, _DQ), _v2(block, layout, _BM), _v2(block, layout, _BP)
    lower, upper = _v1(block, layout, _LOWER), _v1(block, layout, _UPPER)
    law = (dt, rk4, Kp, Kd, M, Minv, Dl, Dq, cor, B, Bp, lower, upper)
    slowest, fastest, finite = warm_start(D, eta, eta1, eta2, state, x, *law, plan, h, g, h_sat, xs, us)
    if not (slowest >= min_speed2 and finite and fastest <= speed_limit):  # NaN fails too
        return False, 0.0
    times[0] = monotonic(clock, timespec)
    h_aux = h_sat if saturated else h
    A_out, B_out, error = _v3(block, layout, _A), _v3(block, layout, _B), _v2(block, layout, _ERROR)
    W = _v3(block, layout, _W)
    center, radius = _v1(block, layout, _CENTER), _v1(block, layout, _RADIUS)
    Rbar2, q_u = _v2(block, layout, _RBAR2), _v1(block, layout, _Q_U)
    G, w_bar = _v3(block, layout, _G), _v1(block, layout, _W_BAR)
    H, f = _v2(block, layout, _HESSIAN), _v1(block, layout, _GRADIENT)
    Arow = _v2(block, layout, _AROW)
    n = h.shape[0]
    row = Arow[0, :n]
    linearized = (xs, us, state, dt, rk4, M, Minv, Dl, Dq, cor, B, A_out, B_out, error, W, center, radius, symmetric)
    finite, rhs = linearize_condensed(*linearized, Rbar2, q_u, G, w_bar, H, f, g, h_aux, on, row, scale)
    times[1] = monotonic(clock, timespec)
    _v1(block, layout, _U)[0] = rhs
    if not finite:
        return False, 0.0
    return True, rhs


@njit(cache=True, nogil=True)
def condensed_finish(
    block: Any,
    layout: Any,
    z: Any,
    saturated: bool,
    on: bool,
    symmetric: bool,
    bound_rtol: float,
    rtol: float,
    thrusts: Any,
    states: Any,
    thrust: Any,
) -> Any:
    """:func:`~lmpc_cvx.compiled_answer.finish_condensed` on the block's arrays, after a backend's solve.

    The end of the lean step on the condensed form with a backend other than DAQP, after
    :func:`condensed_prepare` and the backend's ``resolve``; the same call as the one that ends
    :func:`condensed_daqp_step`.

    Parameters
    ----------
    block, layout, saturated, on, symmetric, bound_rtol, rtol, thrusts, states, thrust
        As :func:`condensed_daqp_step`.
    z : ndarray, shape (nN,)
        A finite solution of the block's QP.

    Returns
    -------
    code, violation, scale, objective
        As :func:`~lmpc_cvx.compiled_answer.finish_condensed`.
    """
    h_aux = _v1(block, layout, _H_SAT) if saturated else _v1(block, layout, _H_LAW)
    box = (
        _v1(block, layout, _LOWER),
        _v1(block, layout, _UPPER),
        _v1(block, layout, _REACH),
        _v2(block, layout, _X_BAR),
        _v1(block, layout, _RADIUS),
        _v1(block, layout, _CENTER),
        symmetric,
    )
    return finish_condensed(
        z,
        h_aux,
        on,
        bound_rtol,
        rtol,
        thrusts,
        states,
        thrust,
        _v1(block, layout, _G_ROW),
        *box,
        _v3(block, layout, _G),
        _v1(block, layout, _W_BAR),
        _v2(block, layout, _HESSIAN),
        _v1(block, layout, _GRADIENT),
    )


@njit(cache=True, nogil=True)
def condensed_daqp_step(
    block: Any,
    layout: Any,
    x: Any,
    plan: Any,
    t: float,
    kind: int,
    params: Any,
    dt: float,
    rk4: bool,
    cor: bool,
    symmetric: bool,
    min_speed2: float,
    speed_limit: float,
    saturated: bool,
    on: bool,
    scale: float,
    bound_rtol: float,
    rtol: float,
    Hd: Any,
    fd: Any,
    Ad: Any,
    bupper: Any,
    blower: Any,
    functions: Any,
    work: int,
    qp: int,
    mask: int,
    pointers: Any,
    expected: Any,
    result: Any,
    z: Any,
    lam: Any,
    ldp: bool,
    L: Any,
    U: Any,
    y: Any,
    thrusts: Any,
    states: Any,
    thrust: Any,
    clock: int,
    timespec: Any,
) -> Any:
    """One usual step: warm start, linearization, DAQP's update and solve, certification.

    Parameters
    ----------
    block : ndarray
        The step's arrays (:class:`~lmpc_cvx.steppath.StepPath`'s), in the order of
        :data:`BLOCK`; the phases read and write them there.
    layout : ndarray of int64, shape (len(BLOCK), 4)
        Each array's offset in ``block`` and its dimensions.
    x : ndarray, shape (6,)
        The measured state.
    plan : ndarray, shape (N, n) or (0, n)
        Thrusts to roll out for the warm start; empty: under ``h_sat``.
    t : float
        The time [s]: ``t + offsets`` are the horizon's times.
    kind : int
        :data:`SINE` or :data:`FIGURE_EIGHT` (the derivatives computed here, with ``params``),
        :data:`DERIVATIVES_GIVEN` (already in the block).
    params : ndarray
        The trajectory's parameters (see :func:`~lmpc_cvx.compiled.sine_derivatives`).
    dt, rk4, cor, symmetric : float and bool
        The step, the integrator, the model's Coriolis terms, the box's symmetry.
    min_speed2 : float
        The smallest squared reference speed allowed (``MIN_REFERENCE_SPEED ** 2``).
    speed_limit : float
        The largest speed of a warm start that has not diverged.
    saturated : bool
        Whether (12e)'s auxiliary thrust is ``h_sat`` (else ``h``).
    on : bool
        Whether (12e) is imposed.
    scale : float
        The run's cost scale.
    bound_rtol, rtol : float
        ``BOUND_PROJECTION_RTOL`` and ``CONTRACTION_RTOL``.
    Hd, fd, Ad, bupper, blower : ndarray
        The backend's DAQP arrays (``bupper = [ub; u]``, ``blower = [lb; l]``).
    functions, work, qp, mask, pointers, expected, result
        :class:`solvers.daqp_native.DAQPNative`'s handles.
    z, lam : ndarray
        Out: the QP's primal answer and DAQP's dual one.
    ldp : bool
        Whether DAQP's problem is the QP's least-distance form (:mod:`solvers.ldp`): ``Hd`` is
        the identity, ``fd`` and ``Ad`` receive :func:`solvers.ldp.least_distance`'s ``g`` and
        ``M``, and DAQP's answer ``y`` gives ``z = U y``.
    L, U : ndarray, shape (nN, nN)
        The least-distance form's factors (``ldp`` only).
    y : ndarray, shape (nN,)
        Out: DAQP's answer in the least-distance form (``ldp`` only; else ``z`` itself).
    thrusts, states, thrust : ndarray
        Out: the plan and the certified first thrust
        (:func:`~lmpc_cvx.compiled_answer.finish_condensed`).
    clock : int
        :func:`solvers.native.clock` (0: no phase times).
    timespec : ndarray of int64, shape (2,)
        Scratch of the clock.

    Returns
    -------
    route : int
        :data:`DONE` (the step's answer is complete), :data:`GENERAL` (nothing solved: the
        general route takes the step), :data:`UNUSUAL` (solved; the answer is not a usable
        finite one), :data:`UPDATE_FAILED` (DAQP's update failed; nothing solved).
    flag, iterations : int
        DAQP's exit flag (the update's when it failed) and iterations.
    code : int
        :func:`~lmpc_cvx.compiled_answer.finish_condensed`'s code (``DONE`` only).
    violation, cost_scale, objective : float
        Its numbers (``DONE`` only; the objective cost-scaled).

    Notes
    -----
    The block's ``stamps`` receive the clock after the warm start, the linearization, the
    copy into DAQP's arrays, the solve (the least-distance form, DAQP's update and solve) and the
    certification, and (last) after DAQP's update
    [s, :func:`time.perf_counter`'s time base].
    """
    args = (kind, params, dt, rk4, cor, symmetric, min_speed2, speed_limit, saturated, on, scale)
    ready, _ = condensed_prepare(block, layout, x, plan, t, *args, clock, timespec)  # (12e)'s rhs is in u[0]
    if not ready:
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0
    times = _v1(block, layout, _STAMPS)
    H, f = _v2(block, layout, _HESSIAN), _v1(block, layout, _GRADIENT)
    Arow = _v2(block, layout, _AROW)
    l, u = _v1(block, layout, _L), _v1(block, layout, _U)
    lb, ub = _v1(block, layout, _LB), _v1(block, layout, _UB)
    # The backend's update: [ub; u] and [lb; l], and plain copies of the condensed QP or (timed
    # with the solve, as in the backend's update) its least-distance form.
    nb = lb.shape[0]
    for i in range(nb):
        bupper[i] = ub[i]
        blower[i] = lb[i]
    for i in range(u.shape[0]):
        bupper[nb + i] = u[i]
        blower[nb + i] = l[i]
    if not ldp:
        Hd[:, :] = H
        Ad[:, :] = Arow
        fd[:] = f
    times[2] = monotonic(clock, timespec)
    if ldp and not least_distance(H, f, Arow, True, L, U, Ad, fd):
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0  # the backend leaves this P to DAQP
    done, flag = update(functions, work, qp, mask, pointers, expected)
    times[5] = monotonic(clock, timespec)
    if done == NOT_ATTEMPTED:
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0
    if done != SOLVED:
        times[3] = times[5]
        return UPDATE_FAILED, flag, 0, 2, 0.0, 0.0, 0.0
    flag, iterations, _ = solve(functions, work, result, y, lam)
    if ldp:
        primal(U, y, z)
    times[3] = monotonic(clock, timespec)
    square = 0.0
    for i in range(z.shape[0]):
        square += z[i] * z[i]
    if not ((flag == 1 or flag == 2) and math.isfinite(square) and iterations >= 0):
        return UNUSUAL, flag, iterations, 2, 0.0, 0.0, 0.0
    code, violation, cost_scale, objective = condensed_finish(
        block, layout, z, saturated, on, symmetric, bound_rtol, rtol, thrusts, states, thrust
    )
    times[4] = monotonic(clock, timespec)
    return DONE, flag, iterations, code, violation, cost_scale, objective
