"""The usual condensed LMPC step with DAQP in one compiled call, from the measured state to the certified thrust.

:func:`condensed_daqp_step` makes, in one call, what the lean step
(:class:`~lmpc_cvx.leanstep.LeanStep`) makes in one call per phase with the
:class:`~solvers.daqp_.DAQPBackend`: the warm start (:func:`~lmpc_cvx.compiled_qp.warm_start`),
the linearization and condensing with the row of (12e)
(:func:`~lmpc_cvx.compiled_qp.linearize_condensed`), the QP's numbers copied into DAQP's
arrays as the backend's update copies them, DAQP's update and solve on the backend's own
workspace (:func:`solvers.daqp_native.update_and_solve`), and the plan, the objective and the
certification of the first thrust (:func:`~lmpc_cvx.compiled_answer.finish_condensed`). The
same kernels in the same order on the same numbers: the applied thrust and the record are
bitwise the lean step's, and so is DAQP's working set carried to the next step.

Whatever the lean step hands to the general route, this call hands back before DAQP is
touched (:data:`GENERAL`): a law not finite at the state, a diverged warm start, a reference
too slow on the horizon (the general route raises its error), a non-finite QP, a DAQP problem
that no longer points at the backend's arrays. A solve whose answer is not a usable finite
one (:data:`UNUSUAL`) and an update that fails (:data:`UPDATE_FAILED`) come back with DAQP's
flag, for the general end of a step.
"""

from __future__ import annotations

import math
from typing import Any

from solvers.daqp_compiled import update_and_solve
from solvers.daqp_native import NOT_ATTEMPTED, SOLVED
from solvers.native import monotonic

from .compiled import njit as njit
from .compiled_answer import finish_condensed
from .compiled_qp import linearize_condensed, warm_start

#: The routes of :func:`condensed_daqp_step`.
DONE, GENERAL, UNUSUAL, UPDATE_FAILED = 0, 1, 2, 3


@njit(cache=True)
def condensed_daqp_step(
    D: Any,
    eta: Any,
    eta1: Any,
    eta2: Any,
    state: Any,
    x: Any,
    dt: float,
    rk4: bool,
    Kp: Any,
    Kd: Any,
    M: Any,
    Minv: Any,
    Dl: Any,
    Dq: Any,
    cor: bool,
    B: Any,
    Bp: Any,
    lower: Any,
    upper: Any,
    plan: Any,
    h: Any,
    g: Any,
    h_sat: Any,
    xs: Any,
    us: Any,
    min_speed2: float,
    speed_limit: float,
    saturated: bool,
    A_out: Any,
    B_out: Any,
    error: Any,
    W: Any,
    center: Any,
    radius: Any,
    symmetric: bool,
    Rbar2: Any,
    q_u: Any,
    G: Any,
    w_bar: Any,
    H: Any,
    f: Any,
    on: bool,
    row: Any,
    scale: float,
    Arow: Any,
    l: Any,
    u: Any,
    lb: Any,
    ub: Any,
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
    reach: Any,
    bound_rtol: float,
    rtol: float,
    thrusts: Any,
    states: Any,
    thrust: Any,
    clock: int,
    timespec: Any,
    times: Any,
) -> Any:
    """One usual step: warm start, linearization, DAQP's update and solve, certification.

    Parameters
    ----------
    D, eta .. us
        The arguments of :func:`~lmpc_cvx.compiled_qp.warm_start` (``plan`` empty: roll out
        under ``h_sat``).
    min_speed2 : float
        The smallest squared reference speed allowed (``MIN_REFERENCE_SPEED ** 2``).
    speed_limit : float
        The largest speed of a warm start that has not diverged.
    saturated : bool
        Whether (12e)'s auxiliary thrust is ``h_sat`` (else ``h``).
    A_out .. row, scale
        The arguments of :func:`~lmpc_cvx.compiled_qp.linearize_condensed` after ``xs, us,
        state, dt, rk4, M, Minv, Dl, Dq, cor, B`` (the same arrays as above).
    Arow, l, u, lb, ub : ndarray
        The QP's constraint row (``row`` is its first entries), its sides (``u[0]`` is set
        to the row's bound) and the normalized thrust bounds.
    Hd, fd, Ad, bupper, blower : ndarray
        The backend's DAQP arrays (``bupper = [ub; u]``, ``blower = [lb; l]``).
    functions, work, qp, mask, pointers, expected, result
        :class:`solvers.daqp_native.DAQPNative`'s handles.
    z, lam : ndarray
        Out: DAQP's primal and dual answers.
    reach, bound_rtol, rtol, thrusts, states, thrust
        The arguments of :func:`~lmpc_cvx.compiled_answer.finish_condensed` that are not
        above; ``thrusts``, ``states``, ``thrust`` are out.
    clock : int
        :func:`solvers.native.clock` (0: no phase times).
    timespec : ndarray of int64, shape (2,)
        Scratch of the clock.
    times : ndarray, shape (5,)
        Out: the clock after the warm start, the linearization, the copy into DAQP's arrays,
        the solve and the certification [s, :func:`time.perf_counter`'s time base].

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
    violation, scale, objective : float
        Its numbers (``DONE`` only; the objective cost-scaled).
    """
    slowest, fastest, finite = warm_start(
        D,
        eta,
        eta1,
        eta2,
        state,
        x,
        dt,
        rk4,
        Kp,
        Kd,
        M,
        Minv,
        Dl,
        Dq,
        cor,
        B,
        Bp,
        lower,
        upper,
        plan,
        h,
        g,
        h_sat,
        xs,
        us,
    )
    if not (slowest >= min_speed2 and finite and fastest <= speed_limit):  # NaN fails too
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0
    times[0] = monotonic(clock, timespec)
    h_aux = h_sat if saturated else h
    finite, rhs = linearize_condensed(
        xs,
        us,
        state,
        dt,
        rk4,
        M,
        Minv,
        Dl,
        Dq,
        cor,
        B,
        A_out,
        B_out,
        error,
        W,
        center,
        radius,
        symmetric,
        Rbar2,
        q_u,
        G,
        w_bar,
        H,
        f,
        g,
        h_aux,
        on,
        row,
        scale,
    )
    times[1] = monotonic(clock, timespec)
    u[0] = rhs
    if not finite:
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0
    # The backend's update: plain copies of the condensed QP, then [ub; u] and [lb; l].
    Hd[:, :] = H
    Ad[:, :] = Arow
    fd[:] = f
    nb = lb.shape[0]
    for i in range(nb):
        bupper[i] = ub[i]
        blower[i] = lb[i]
    for i in range(u.shape[0]):
        bupper[nb + i] = u[i]
        blower[nb + i] = l[i]
    times[2] = monotonic(clock, timespec)
    done, flag, iterations, _ = update_and_solve(functions, work, qp, mask, pointers, expected, result, z, lam)
    times[3] = monotonic(clock, timespec)
    if done == NOT_ATTEMPTED:
        return GENERAL, 0, 0, 2, 0.0, 0.0, 0.0
    if done != SOLVED:
        return UPDATE_FAILED, flag, 0, 2, 0.0, 0.0, 0.0
    square = 0.0
    for i in range(z.shape[0]):
        square += z[i] * z[i]
    if not ((flag == 1 or flag == 2) and math.isfinite(square) and iterations >= 0):
        return UNUSUAL, flag, iterations, 2, 0.0, 0.0, 0.0
    code, violation, cost_scale, objective = finish_condensed(
        z,
        h_aux,
        on,
        bound_rtol,
        rtol,
        thrusts,
        states,
        thrust,
        g,
        lower,
        upper,
        reach,
        xs,
        radius,
        center,
        symmetric,
        G,
        w_bar,
        H,
        f,
    )
    times[4] = monotonic(clock, timespec)
    return DONE, flag, iterations, code, violation, cost_scale, objective
