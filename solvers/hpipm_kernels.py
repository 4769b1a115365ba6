"""Compiled kernels of the HPIPM backend: the load of a QP and the checks of the active-set guess.

Each replaces a sequence of NumPy calls on the backend's index arrays (one per field, per
comparison, per fancy index) by one compiled call: in a closed loop those calls cost more
than their arithmetic, since their code and data are out of the caches between steps.

* :func:`load_block`: the QP's values gathered into HPIPM's float block, with the checks
  of the declared stage structure (:meth:`~solvers.hpipm_.HPIPMBackend._load`);
* :func:`inequality_values` and :func:`violated`: every inequality's value at a solution
  and the inequalities it breaks (:meth:`~solvers.hpipm_shortcut.ActiveSetGuess.solve`);
* :func:`free_solve`: HPIPM's solve of the problem without inequalities called by address (its
  ``set_all``, ``ipm_solve``, ``sol_get_all`` and status), its solution and the inequalities it
  breaks, in one call (:meth:`~solvers.hpipm_shortcut.ActiveSetGuess.solve`);
* :func:`guess_kkt`: a guessed solution in the QP's variables and rows, and the QP's
  optimality conditions at it (:func:`csc_kkt`).

Without Numba they run as Python (correct, slow): the backend then takes its NumPy routes
(:func:`load_block_numpy`, :func:`~solvers.hpipm_shortcut.kkt_residuals`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._compiled import AVAILABLE, njit

if AVAILABLE:
    from .native import call_void_pointers, load_int32

__all__ = [
    "csc_kkt",
    "free_solve",
    "guess_kkt",
    "inequality_values",
    "load_block",
    "load_block_numpy",
    "violated",
]

#: :func:`load_block`'s codes: the structure holds, or which check failed.
LOADED, P_OUTSIDE, A_OUTSIDE, NOT_IDENTITY = 0, 1, 2, 3
#: :func:`guess_step`'s routes: answered; inequalities broken (to hold, or too many); no guess
#: (the free solve failed or the check refused it: the interior point); the structure broken.
GUESSED, BROKEN_INEQUALITIES, NO_GUESS, BROKEN_STRUCTURE = 0, 1, 2, 3


@njit(cache=True)
def load_block(sources: Any, bases: Any, values: Any, gather: Any, sign: Any, block: Any, checks: Any) -> int:
    """``block = values[gather] * sign`` after copying the QP's arrays into ``values``; the structure's checks.

    Parameters
    ----------
    sources : tuple of 7 ndarray
        ``P``'s stored entries, ``A``'s, ``q``, ``l``, ``u``, ``lb``, ``ub``.
    bases : ndarray of int64
        Where each source starts in ``values`` (whose last entry is a 0.0 that no source reaches).
    values, block : ndarray
        The concatenated values and HPIPM's float block (written).
    gather, sign : ndarray
        Per entry of ``block``: its index in ``values`` and its sign (``-1.0`` for the negated
        dynamics coefficients).
    checks : tuple of 3 ndarray
        The entries of ``P`` and of ``A`` outside the structure (which must be 0) and ``A``'s
        coefficients of ``x_{k+1}`` in the dynamics (which must be 1).

    Returns
    -------
    int
        :data:`LOADED`, or :data:`P_OUTSIDE`, :data:`A_OUTSIDE`, :data:`NOT_IDENTITY` (``block``
        is then not written). A NaN fails every check.
    """
    P, A = sources[0], sources[1]
    P_outside, A_outside, identity = checks
    for i in range(P_outside.shape[0]):
        if P[P_outside[i]] != 0.0:
            return P_OUTSIDE
    for i in range(A_outside.shape[0]):
        if A[A_outside[i]] != 0.0:
            return A_OUTSIDE
    for i in range(identity.shape[0]):
        if not A[identity[i]] == 1.0:
            return NOT_IDENTITY
    _copy_into(values, bases[0], sources[0])  # unrolled: the sources' layouts may differ
    _copy_into(values, bases[1], sources[1])
    _copy_into(values, bases[2], sources[2])
    _copy_into(values, bases[3], sources[3])
    _copy_into(values, bases[4], sources[4])
    _copy_into(values, bases[5], sources[5])
    _copy_into(values, bases[6], sources[6])
    for i in range(gather.shape[0]):
        block[i] = values[gather[i]] * sign[i]
    return LOADED


def load_block_numpy(sources: Any, bases: Any, values: Any, gather: Any, sign: Any, block: Any, checks: Any) -> int:
    """:func:`load_block` in NumPy (without Numba)."""
    P, A = sources[0], sources[1]
    P_outside, A_outside, identity = checks
    if np.any(P[P_outside]):
        return P_OUTSIDE
    if np.any(A[A_outside]):
        return A_OUTSIDE
    if not np.all(A[identity] == 1.0):
        return NOT_IDENTITY
    for base, source in zip(bases, sources):
        values[base : base + source.size] = source
    np.take(values, gather, out=block)
    np.multiply(block, sign, out=block)
    return LOADED


@njit(cache=True, inline="always")
def _copy_into(values: Any, base: int, source: Any) -> None:
    for i in range(source.shape[0]):
        values[base + i] = source[i]


@njit(cache=True)
def inequality_values(ux: Any, bounds: Any, rows: Any, block: Any, c: Any) -> None:
    """Every inequality's value at a solution ``[u, x]``: the bounded components, then ``C_k x_k + D_k u_k``.

    Parameters
    ----------
    ux : ndarray
        The inputs and the states of a solution (HPIPM's ``sol_flat["u"]`` then ``["x"]``).
    bounds : tuple of 2 ndarray of int64
        Per bound, its place in ``c`` and its component's place in ``ux``.
    rows : ndarray of int64, shape (R, 8)
        Per stage with general rows: the place of its first row in ``c``, its number of rows
        ``ng``, where its ``u_k`` starts in ``ux`` and its size, the same for ``x_k``, and where
        its ``C_k`` and ``D_k`` start in ``block`` (column-major, ``ng`` rows).
    block : ndarray
        HPIPM's float block of the loaded QP.
    c : ndarray
        The values (written).
    """
    pos, src = bounds
    for i in range(pos.shape[0]):
        c[pos[i]] = ux[src[i]]
    for r in range(rows.shape[0]):
        first, ng, u0, nu, x0, nx, C0, D0 = rows[r]
        for i in range(ng):
            s = 0.0
            for j in range(nx):
                s += block[C0 + j * ng + i] * ux[x0 + j]
            for j in range(nu):
                s += block[D0 + j * ng + i] * ux[u0 + j]
            c[first + i] = s


@njit(cache=True)
def violated(c: Any, block: Any, sides: Any, masks: Any, tol: float, active: Any, upper: Any) -> int:
    """The inequalities that ``c`` breaks by more than ``tol``: how many, the first ones in ``active``.

    Parameters
    ----------
    c : ndarray
        The inequalities' values (:func:`inequality_values`).
    block : ndarray
        HPIPM's float block (the sides).
    sides : tuple of 2 ndarray of int64
        Per inequality, where its lower and its upper side are in ``block``.
    masks : tuple of 2 ndarray of bool
        Per inequality, whether its lower and its upper side are finite.
    tol : float
        The absolute tolerance.
    active, upper : ndarray
        Written: the broken inequalities (as many as fit) and whether each breaks its upper side.

    Returns
    -------
    int
        The number broken (it may exceed ``active``'s size). A NaN value breaks none (its
        comparisons are false): the check of the QP's optimality conditions refuses it.
    """
    lo, hi = sides
    lmask, umask = masks
    k = 0
    for i in range(c.shape[0]):
        above = umask[i] and c[i] > block[hi[i]] + tol
        if above or (lmask[i] and c[i] < block[lo[i]] - tol):
            if k < active.shape[0]:
                active[k] = i
                upper[k] = above
            k += 1
    return k


@njit(cache=True)
def free_solve(
    calls: Any, solution: Any, z: Any, inequalities: Any, block: Any, c: Any, tol: float, active: Any, upper: Any
) -> tuple[int, int]:
    """HPIPM's solve of the problem without inequalities (by address), its ``[u, x, pi]``, the inequalities it breaks.

    Parameters
    ----------
    calls : tuple
        The addresses of ``d_ocp_qp_set_all``, ``d_ocp_qp_ipm_solve``, ``d_ocp_qp_sol_get_all``
        and ``d_ocp_qp_ipm_get_status``, then each one's pointer arguments (tuples of int64;
        the status's second is an ``int`` that :func:`~solvers.native.load_int32` reads).
    solution : tuple of 3 ndarray
        The arrays that ``sol_get_all`` fills with ``u``, ``x`` and ``pi``.
    z : ndarray
        ``[u, x, pi]`` (written).
    inequalities : tuple
        ``(bounds, rows, sides, masks)`` of :func:`inequality_values` and :func:`violated`.
    block : ndarray
        The main problem's float block (its rows and sides).
    c, tol, active, upper
        As :func:`violated` (``c`` the values, written).

    Returns
    -------
    status, broken : int
        HPIPM's status (0: solved; nothing else is written otherwise) and the number of
        inequalities broken (:func:`violated`).
    """
    set_all, solve, get_all, get_status, set_all_args, solve_args, get_all_args, status_args = calls
    call_void_pointers(set_all, set_all_args)
    call_void_pointers(solve, solve_args)
    call_void_pointers(get_all, get_all_args)
    call_void_pointers(get_status, status_args)
    status = load_int32(status_args[1])
    if status != 0:
        return status, 0
    at = 0
    for part in solution:
        for i in range(part.shape[0]):
            z[at + i] = part[i]
        at += part.shape[0]
    bounds, rows, sides, masks = inequalities
    inequality_values(z, bounds, rows, block, c)  # z's [u, x] come first
    return 0, violated(c, block, sides, masks, tol, active, upper)


@njit(cache=True)
def guess_kkt(z: Any, lam: Any, maps: Any, qp: Any, out: Any) -> tuple[float, float, float, float]:
    """A guessed solution in the QP's terms, and the residuals of the QP's optimality conditions there.

    Parameters
    ----------
    z : ndarray
        ``[u, x, pi]`` of the guess in HPIPM's layout.
    lam : ndarray
        The signed multipliers ``lam_u - lam_l`` of HPIPM's bounds, then of its general rows.
    maps : tuple of 7 ndarray of int64
        ``x_from`` (per variable, its place in ``z``), the dynamics rows and their ``pi`` in
        ``z``, the general rows and their place in ``lam``, the bounded variables and theirs.
    qp : tuple
        ``(P_ptr, P_idx, P_val, A_ptr, A_idx, A_val, q, l, u, lb, ub)``: the QP's CSC matrices
        and vectors.
    out : tuple of 3 ndarray
        ``x``, ``y``, ``y_bounds`` (written).

    Returns
    -------
    dual, dual_scale, primal, primal_scale : float
        As :func:`csc_kkt`.
    """
    x_from, dyn_rows, dyn_src, gen_rows, gen_src, bnd_js, bnd_src = maps
    x, y, y_bounds = out
    for j in range(x.shape[0]):
        x[j] = z[x_from[j]]
    for i in range(y.shape[0]):  # loops, not slices: a slice's shape check compiles an error message's code
        y[i] = 0.0
    for i in range(dyn_rows.shape[0]):
        y[dyn_rows[i]] = -z[dyn_src[i]]  # HPIPM's pi multiplies A x + B u + b - x_{k+1}
    for i in range(gen_rows.shape[0]):
        y[gen_rows[i]] = lam[gen_src[i]]
    for j in range(y_bounds.shape[0]):
        y_bounds[j] = 0.0
    for i in range(bnd_js.shape[0]):
        y_bounds[bnd_js[i]] = lam[bnd_src[i]]
    P_ptr, P_idx, P_val, A_ptr, A_idx, A_val, q, l, u, lb, ub = qp
    return csc_kkt((P_ptr, P_idx, P_val), (A_ptr, A_idx, A_val), x, q, y, y_bounds, (l, u), (lb, ub))


@njit(cache=True)
def csc_kkt(
    P: Any, A: Any, x: Any, q: Any, y: Any, y_bounds: Any, rows: Any, bounds: Any
) -> tuple[float, float, float, float]:
    """The KKT residuals of ``(x, y, y_bounds)`` (see :func:`~solvers.hpipm_shortcut.kkt_residuals`).

    ``P``, ``A``: ``(indptr, indices, data)`` of CSC matrices; ``rows``: ``(l, u)``; ``bounds``:
    ``(lb, ub)``. One pass over each matrix: ``P`` is symmetric (the QP's convention), so
    ``(P x)_j`` is column ``j`` times ``x``, and ``A``'s column ``j`` gives ``(A'y)_j`` and its
    share of ``A x`` at once.
    """
    P_ptr, P_idx, P_val = P
    A_ptr, A_idx, A_val = A
    l, u = rows
    lb, ub = bounds
    n, m = x.shape[0], l.shape[0]
    Ax = np.zeros(m)
    dual, dual_scale, primal, primal_scale = 0.0, 1.0, 0.0, 1.0
    for j in range(n):
        xj = x[j]
        px = 0.0
        for k in range(P_ptr[j], P_ptr[j + 1]):
            px += P_val[k] * x[P_idx[k]]
        aty = 0.0
        for k in range(A_ptr[j], A_ptr[j + 1]):
            i = A_idx[k]
            aty += A_val[k] * y[i]
            Ax[i] += A_val[k] * xj
        r = abs(px + q[j] + aty + y_bounds[j])
        dual = max(dual, r if r == r else np.inf)  # NaN counts as the worst
        dual_scale = max(dual_scale, abs(q[j]), abs(px), abs(aty))
        primal = max(primal, _side_residual(xj, lb[j], ub[j], y_bounds[j]))
        primal_scale = max(primal_scale, abs(xj))
    for i in range(m):
        primal = max(primal, _side_residual(Ax[i], l[i], u[i], y[i]))
        primal_scale = max(primal_scale, abs(Ax[i]))
    return dual, dual_scale, primal, primal_scale


@njit(cache=True)
def _side_residual(value: float, lower: float, upper: float, multiplier: float) -> float:
    """How far ``lower <= value <= upper`` fails, and (complementarity) how far a side whose
    multiplier is nonzero (``> 0``: the upper one, ``< 0``: the lower one) is from holding tight."""
    if value != value or multiplier != multiplier:  # NaN: the worst
        return np.inf
    r = max(lower - value, value - upper, 0.0)
    if multiplier > 0.0:
        r = max(r, abs(upper - value))
    elif multiplier < 0.0:
        r = max(r, abs(value - lower))
    return r
