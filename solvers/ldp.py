"""A dense QP as the least-distance problem that DAQP solves, formed by compiled kernels (Numba).

DAQP solves ``min 0.5 x'Px + q'x  s.t.  l <= C x <= u`` by factoring ``P = R'R`` (``R``
upper triangular) and solving, in ``y = R x + R^{-T} q``, the least-distance problem
``min ||y||^2  s.t.  l' <= C R^{-1} y <= u'``. It forms ``R`` and ``R^{-1}`` with loops over
packed storage, which for a dense ``P`` of 60 variables take most of an update
(:class:`~solvers.daqp_.DAQPBackend`'s ``factorization`` option, measured in
``docs/performance.md``). :func:`least_distance` forms the same change of variables with
kernels that vectorize: the Cholesky factor by dot products over rows (:func:`factor`) and
``U = R^{-1}`` by dot products of ``U``'s rows with the factor's. DAQP is then given the
problem in ``y = R x``:

``min 0.5 y'y + (U'q)'y  s.t.  l <= [U; A U] y <= u``

(the simple bounds become the rows of ``U``), whose Hessian is the identity: DAQP's update
then has nothing to factor. The answer is ``x = U y`` (:func:`primal`); the multipliers of
the rows and the objective are those of the QP.

Sums run in the order that the compiler's reassociation (``fastmath``) chooses, so the
kernels agree with LAPACK's ``dpotrf``/``dtrtri`` to rounding (the tests compare them), and
every route that forms the problem (the backend's update and a compiled step) calls these
same kernels, so their numbers are the same bits.
"""

from __future__ import annotations

from typing import Any

from ._compiled import AVAILABLE, njit

__all__ = ["AVAILABLE", "COND_LIMIT", "factor", "least_distance", "primal"]

#: The largest ``cond(P)`` estimate for which the least-distance problem is formed: DAQP's
#: ``DAQP_REFINE_COND`` (constants.h), above which DAQP refines its answers for an
#: ill-conditioned ``P`` (the backend then leaves ``P`` to DAQP).
COND_LIMIT = 1e6

#: The floating-point flags of the kernels: reassociation lets the dot products vectorize.
_FAST = {"contract", "reassoc", "nsz", "arcp"}
#: The kernels' options: cached, those flags, and no C callback wrapper (not a first-class function).
_OPTIONS: dict[str, Any] = {"cache": True, "fastmath": _FAST, "boundscheck": False, "no_cfunc_wrapper": True}


@njit(**_OPTIONS)
def factor(P: Any, L: Any, U: Any) -> bool:
    """``P = L L'`` (``L`` lower) and ``U = L^{-T}`` (upper), both row-major; False if ``P`` is not usable.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Symmetric (its lower triangle is read).
    L, U : ndarray, shape (n, n)
        Out: the Cholesky factor (lower triangle; the strict upper triangle is left as it
        was) and the inverse of its transpose (the strict lower triangle zeroed).

    Returns
    -------
    bool
        False if a pivot is not positive and finite, or if the estimate
        ``max_i (P^{-1})_ii * max_i P_ii`` (a lower bound of ``cond(P)``, the one DAQP uses)
        exceeds :data:`COND_LIMIT`: ``L`` and ``U`` are then not complete.
    """
    n = P.shape[0]
    for j in range(n):  # column j of L: L[i, j] = (P[i, j] - L[i, :j] . L[j, :j]) / L[j, j]
        Lj = L[j]
        s = P[j, j]
        for k in range(j):
            s -= Lj[k] * Lj[k]
        if not (s > 0.0 and s < 1e300):  # NaN fails too
            return False
        d = s**0.5
        Lj[j] = d
        inv = 1.0 / d
        i = j + 1
        while i + 4 <= n:  # four rows at a time, sharing the loads of L[j, :j]
            A0, A1, A2, A3 = L[i], L[i + 1], L[i + 2], L[i + 3]
            s0, s1, s2, s3 = P[i, j], P[i + 1, j], P[i + 2, j], P[i + 3, j]
            for k in range(j):
                c = Lj[k]
                s0 -= A0[k] * c
                s1 -= A1[k] * c
                s2 -= A2[k] * c
                s3 -= A3[k] * c
            A0[j], A1[j], A2[j], A3[j] = s0 * inv, s1 * inv, s2 * inv, s3 * inv
            i += 4
        while i < n:
            Ai = L[i]
            s = P[i, j]
            for k in range(j):
                s -= Ai[k] * Lj[k]
            Ai[j] = s * inv
            i += 1
    # U = L^{-T}: U[j, i] = -(U[j, j:i] . L[i, j:i]) / L[i, i] for j < i, column by column
    for i in range(n):
        Ui = U[i]
        for j in range(i):
            Ui[j] = 0.0
    for i in range(n):
        Li = L[i]
        d = -1.0 / Li[i]
        j = 0
        while j + 4 <= i:  # four rows of U at a time, sharing the loads of L[i] (U[r, k] = 0 for k < r)
            U0, U1, U2, U3 = U[j], U[j + 1], U[j + 2], U[j + 3]
            s0 = s1 = s2 = s3 = 0.0
            for k in range(j, i):
                c = Li[k]
                s0 += U0[k] * c
                s1 += U1[k] * c
                s2 += U2[k] * c
                s3 += U3[k] * c
            U0[i], U1[i], U2[i], U3[i] = s0 * d, s1 * d, s2 * d, s3 * d
            j += 4
        while j < i:
            Uj = U[j]
            s = 0.0
            for k in range(j, i):
                s += Uj[k] * Li[k]
            Uj[i] = s * d
            j += 1
        U[i, i] = 1.0 / Li[i]
    # cond(P) >= max (P^{-1})_ii * max P_ii, with (P^{-1})_ii = ||U[i, i:]||^2
    inverse_max = 0.0
    diagonal_max = 0.0
    for i in range(n):
        Ui = U[i]
        s = 0.0
        for k in range(i, n):
            s += Ui[k] * Ui[k]
        inverse_max = max(inverse_max, s)
        diagonal_max = max(diagonal_max, P[i, i])
    return inverse_max * diagonal_max <= COND_LIMIT


@njit(**_OPTIONS)
def least_distance(P: Any, q: Any, A: Any, bounds: bool, L: Any, U: Any, M: Any, g: Any) -> bool:
    """The QP's least-distance form: ``M = [U; A U]`` (``[A U]`` without bounds) and ``g = U'q``.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The QP's Hessian (dense, symmetric).
    q : ndarray, shape (n,)
        Its linear term.
    A : ndarray, shape (m, n)
        Its constraint rows.
    bounds : bool
        Whether the QP has simple bounds (the first ``n`` rows of ``M``).
    L, U : ndarray, shape (n, n)
        Scratch: :func:`factor`'s outputs.
    M : ndarray, shape (n + m, n) or (m, n)
        Out: the rows of the constraints in ``y``.
    g : ndarray, shape (n,)
        Out: the linear term in ``y``.

    Returns
    -------
    bool
        :func:`factor`'s answer (``M`` and ``g`` are formed only if True).
    """
    if not factor(P, L, U):
        return False
    n = P.shape[0]
    top = n if bounds else 0
    if bounds:
        for i in range(n):
            Mi, Ui = M[i], U[i]
            for k in range(n):
                Mi[k] = Ui[k]
    for r in range(A.shape[0]):
        _times_upper(A[r], U, M[top + r])
    _times_upper(q, U, g)  # g = U'q = (q'U)'
    return True


@njit(**_OPTIONS)
def _times_upper(a: Any, U: Any, out: Any) -> None:
    """``out = a'U`` for ``U`` upper triangular: ``out[k] = sum_{i <= k} a[i] U[i, k]``."""
    n = U.shape[0]
    for k in range(n):
        out[k] = 0.0
    for i in range(n):
        c = a[i]
        Ui = U[i]
        for k in range(i, n):
            out[k] += c * Ui[k]


@njit(**_OPTIONS)
def primal(U: Any, y: Any, x: Any) -> None:
    """``x = U y``: the QP's answer from the least-distance one (``U`` upper triangular).

    Parameters
    ----------
    U : ndarray, shape (n, n)
        :func:`factor`'s ``U``.
    y : ndarray, shape (n,)
        The answer in ``y``.
    x : ndarray, shape (n,)
        Out (not ``y`` itself).
    """
    n = U.shape[0]
    for i in range(n):
        Ui = U[i]
        s = 0.0
        for k in range(i, n):
            s += Ui[k] * y[k]
        x[i] = s
