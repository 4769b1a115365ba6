"""The active-set guess's held inequalities, compiled: HPIPM's sensitivities called by address.

Where the solution ``z_0`` of the problem without inequalities breaks one to three of them
(:mod:`solvers.hpipm_shortcut`, step 2), :func:`held` makes the rest of the guess in one call:
for each broken inequality its direction ``z_v`` (its row, or a bound's unit vector, seeded as
the cost's linear term and back-solved on the factorization of ``z_0`` by HPIPM's
``d_ocp_qp_ipm_sens_frw``), the inequalities' values along the directions, the ``|V| x |V|``
system for the multipliers ``s``, their signs, the inequalities at ``z = z_0 + sum_v s_v z_v``,
and ``z`` with its multipliers. The guess's Python route and the compiled caller's
(:func:`guess_step`: the load, the guess and its check in one call) both call it, so that both
give the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._compiled import AVAILABLE, njit
from .hpipm_kernels import (
    BROKEN_INEQUALITIES,
    BROKEN_STRUCTURE,
    GUESSED,
    LOADED,
    NO_GUESS,
    free_solve,
    guess_kkt,
    inequality_values,
    load_block,
    violated,
)

if AVAILABLE:
    from .native import call_int_int_ptr_ptr, call_void_pointers

__all__ = ["guess_step", "held"]

#: The fields of a seed: ``r`` (the inputs' linear cost term) and ``q`` (the states').
SEED_R, SEED_Q = 0, 1


@njit(cache=True)
def _direction(calls: Any, seeds: Any, i: int, block: Any, solution: Any, column: Any) -> None:
    """Inequality ``i``'s direction into ``column`` (``[u, x, pi]``): its seed, HPIPM's back-solve, the copy."""
    set_zero, set_r, set_q, sens_frw, get_all, seed, sens_args, get_all_args = calls
    kind, bound_stage, bound_field, bound_size, bound_component, rows, row_stage, scratch = seeds
    call_void_pointers(set_zero, (seed,))
    if kind[i] >= 0:  # a bound: the unit vector of its component
        for j in range(bound_size[i]):
            scratch[j] = 0.0
        scratch[bound_component[i]] = 1.0
        fn = set_r if bound_field[i] == SEED_R else set_q
        call_int_int_ptr_ptr(fn, bound_stage[i], scratch.ctypes.data, seed)
    else:  # a row of stage k: its D row into r, its C row into q
        r = -1 - kind[i]
        first, ng, _, nu, _, nx, C0, D0 = rows[r]
        row, k = i - first, row_stage[r]
        if nu:
            for j in range(nu):
                scratch[j] = block[D0 + j * ng + row]
            call_int_int_ptr_ptr(set_r, k, scratch.ctypes.data, seed)
        if nx:
            for j in range(nx):
                scratch[j] = block[C0 + j * ng + row]
            call_int_int_ptr_ptr(set_q, k, scratch.ctypes.data, seed)
    call_void_pointers(sens_frw, sens_args)
    call_void_pointers(get_all, get_all_args)
    at = 0
    for part in solution:
        for j in range(part.shape[0]):
            column[at + j] = part[j]
        at += part.shape[0]


@njit(cache=True)
def _solved(S: Any, rhs: Any, k: int, s: Any) -> bool:
    """``S[:k, :k] s = rhs`` by Gaussian elimination, partial pivoting (``S``, ``rhs`` overwritten); singular: False."""
    for col in range(k):
        pivot = col
        for r in range(col + 1, k):
            if abs(S[r, col]) > abs(S[pivot, col]):
                pivot = r
        if S[pivot, col] == 0.0:
            return False
        if pivot != col:
            for j in range(k):
                S[col, j], S[pivot, j] = S[pivot, j], S[col, j]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for r in range(col + 1, k):
            factor = S[r, col] / S[col, col]
            for j in range(col, k):
                S[r, j] -= factor * S[col, j]
            rhs[r] -= factor * rhs[col]
    for col in range(k - 1, -1, -1):
        total = rhs[col]
        for j in range(col + 1, k):
            total -= S[col, j] * s[j]
        s[col] = total / S[col, col]
    return True


@njit(cache=True)
def held(guess: Any, z0: Any, k: int, block: Any, tol: float, z: Any, lam: Any) -> bool:
    """The guess with the ``k`` broken inequalities held at their broken sides: ``z`` and ``lam``, if it holds.

    Parameters
    ----------
    guess : tuple
        ``(calls, seeds, solution, inequalities, work, broken)``: HPIPM's functions and pointers
        (seed, sensitivity, solution), the seeds' tables, the free problem's solution arrays,
        the inequalities' tables (:func:`~solvers.hpipm_kernels.inequality_values`,
        :func:`~solvers.hpipm_kernels.violated`), the scratch ``(Z, C, S, rhs, s, c)`` and
        ``(active, upper, c0, lam_index)``: the broken inequalities (the first ``k``), their
        sides, the values at ``z0`` and each inequality's place in ``lam``.
    z0 : ndarray
        ``[u, x, pi]`` of the problem without inequalities (its factorization is HPIPM's last).
    k : int
        How many are broken (1 to ``active``'s size).
    block : ndarray
        The main problem's float block (rows and sides).
    tol : float
        The absolute tolerance of the inequalities and of the multipliers' signs.
    z, lam : ndarray
        Out: the guess ``[u, x, pi]`` and the signed multipliers (zero off the held ones).

    Returns
    -------
    bool
        Whether the guess holds: every direction's own value negative, the system regular, every
        multiplier of its side's sign, no inequality broken at ``z``.
    """
    calls, seeds, solution, inequalities, work, broken = guess
    bounds, rows, sides, masks = inequalities
    Z, C, S, rhs, s, c = work
    active, upper, c0, lam_index = broken
    lo, hi = sides
    n_ux = solution[0].shape[0] + solution[1].shape[0]
    for j in range(k):
        _direction(calls, seeds, active[j], block, solution, Z[j])
        inequality_values(Z[j, :n_ux], bounds, rows, block, C[j])
    for a in range(k):
        if not C[a, active[a]] < 0.0:  # a_i' z_i = -a_i' M a_i < 0 unless M a_i = 0
            return False
        for b in range(k):
            S[a, b] = C[b, active[a]]
        side = block[hi[active[a]]] if upper[a] else block[lo[active[a]]]
        rhs[a] = side - c0[active[a]]
    if not _solved(S, rhs, k, s):
        return False
    for a in range(k):
        if (upper[a] and s[a] < -tol) or (not upper[a] and s[a] > tol):
            return False
    for i in range(c.shape[0]):
        total = c0[i]
        for j in range(k):
            total += C[j, i] * s[j]
        c[i] = total
    held_active, held_upper = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.bool_)
    for a in range(k):  # loops, not slices: a slice's shape check compiles an error message's code
        held_active[a], held_upper[a] = active[a], upper[a]
    broken_at_z = violated(c, block, sides, masks, tol, active, upper)
    for a in range(k):
        active[a], upper[a] = held_active[a], held_upper[a]
    if broken_at_z:
        return False
    for i in range(z.shape[0]):
        total = z0[i]
        for j in range(k):
            total += Z[j, i] * s[j]
        z[i] = total
    for i in range(lam.shape[0]):
        lam[i] = 0.0
    for a in range(k):
        lam[lam_index[held_active[a]]] = s[a]
    return True


@njit(cache=True)
def guess_step(handles: Any, sources: Any, matrices: Any, x: Any) -> tuple[int, int]:
    """The load (:func:`~solvers.hpipm_kernels.load_block`), the guess (broken inequalities held) and its check.

    The load and the guess of :meth:`~solvers.hpipm_.HPIPMBackend.resolve` for a QP of the
    set-up structure, in one call (:meth:`~solvers.hpipm_handles.GuessHandles.guess_handles`).

    Parameters
    ----------
    handles : tuple
        The backend's arrays: ``load_block``'s ``(bases, values, gather, sign, block, checks)``,
        ``free_solve``'s ``(calls, solution, z, inequalities, c, tol, active, upper)``, the zero
        multipliers, ``guess_kkt``'s ``maps``, the ``y`` and ``y_bounds`` it writes and the
        tolerance of the check, and :func:`held`'s ``guess`` with its outputs ``z`` and ``lam``.
    sources : tuple of 7 ndarray
        As :func:`~solvers.hpipm_kernels.load_block`'s: ``P``'s stored entries, ``A``'s, ``q``,
        ``l``, ``u``, ``lb``, ``ub``.
    matrices : tuple
        As :func:`~solvers.hpipm_kernels.guess_kkt`'s ``qp``.
    x : ndarray
        The QP's solution (written when answered).

    Returns
    -------
    route, code : int
        :data:`GUESSED` (``x`` is the QP's solution; code: how many were held);
        :data:`BROKEN_INEQUALITIES` (more broken than the guess holds; code: how many);
        :data:`NO_GUESS` (the free solve failed, the held guess or its check refused; code -1:
        the interior point); or :data:`BROKEN_STRUCTURE` (code:
        :func:`~solvers.hpipm_kernels.load_block`'s; nothing was loaded).
    """
    bases, values, gather, sign, block, checks = handles[0]
    calls, solution, z, inequalities, c, tol, active, upper = handles[1]
    lam, maps, y, y_bounds, eps = handles[2]
    guess, z_held, lam_held = handles[3]
    code = load_block(sources, bases, values, gather, sign, block, checks)
    if code != LOADED:
        return BROKEN_STRUCTURE, code
    status, broken = free_solve(calls, solution, z, inequalities, block, c, tol, active, upper)
    if status != 0:
        return NO_GUESS, -1
    if broken:
        if broken > guess[4][0].shape[0]:  # more than the guess holds
            return BROKEN_INEQUALITIES, broken
        if not held(guess, z, broken, block, tol, z_held, lam_held):
            return NO_GUESS, -1
        z, lam = z_held, lam_held
    dual, dual_scale, primal, primal_scale = guess_kkt(z, lam, maps, matrices, (x, y, y_bounds))
    if dual <= eps * dual_scale and primal <= eps * primal_scale:
        return GUESSED, broken
    return NO_GUESS, -1
