"""HPIPM's Riccati recursion on a guessed active set, verified by the QP's optimality conditions.

An interior-point method pays several Riccati factorizations a QP (4-5 on the LMPC's sparse
QPs), whatever the answer. Many QPs of a receding horizon have few active inequalities, and
HPIPM solves a QP *without* inequalities in one factorization (its ``nc = 0`` branch of
``d_ocp_qp_ipm_solve``). :class:`ActiveSetGuess` uses that:

1. Solve the QP without its bounds and general rows (the dynamics only): ``z_0``. If ``z_0``
   satisfies every inequality it is the QP's solution (KKT with all inequality multipliers 0).
2. Otherwise take the violated inequalities ``V`` (at most :data:`MAX_ACTIVE`) as the guessed
   active set. For each ``v`` in ``V``, the direction ``z_v``: the solution of the same problem
   with the cost's linear term ``a_v`` (the constraint's row, or the unit vector of a bound)
   and no constant terms, which HPIPM's forward sensitivity gives by a back-substitution with
   the factorization of step 1 (``d_ocp_qp_ipm_sens_frw``, a third of a factorization's
   time). By linearity the QP with ``V`` held at the violated sides is
   ``z = z_0 + sum_v s_v z_v``, and ``s`` solves ``a_w' z = target_w`` (``w`` in ``V``), a
   ``|V| x |V|`` system.
3. Accept ``z`` only if it satisfies every inequality and every ``s_v`` has the sign of its
   side (``s_v >= 0`` at an upper side, ``<= 0`` at a lower one), and (checked again by the
   backend in the QP's own terms, :func:`kkt_residuals`: the numbers of a factorization with a
   regularized zero pivot can cancel badly) ``P x + q + A'y + y_bounds = 0``, every row and
   bound, and every held side tight, each to the tolerance relative to its largest term: then
   ``z`` with the multipliers ``s`` (and the dynamics' ``pi`` combined the same way) satisfies
   the QP's KKT conditions, and it is the optimum of the convex QP. Anything else (more violated
   inequalities, a wrong sign, a new violation, a failed factorization) returns ``None`` and
   the backend runs HPIPM's interior-point method as usual.

The guess is exact where it is accepted (to the rounding of the factorizations), not an
approximation: the feasibility and sign checks are the QP's optimality conditions, with
HPIPM's absolute tolerance ``eps_abs`` on the inequalities and on the signs. It needs the
QP's equalities to be its dynamics only (no fixed variable, no equality among the general
rows: :attr:`ActiveSetGuess.applies`). Where the cost is not strictly convex on the dynamics'
null space, HPIPM's factorization regularizes the zero pivot and its numbers are meaningless;
the check in the QP's own terms refuses them and the interior point takes over.
"""

from __future__ import annotations

import ctypes
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from ._compiled import AVAILABLE
from .hpipm_held import SEED_Q, SEED_R
from .hpipm_held import held as held_kernel
from .hpipm_kernels import csc_kkt, free_solve, inequality_values, violated
from .hpipm_map import StageMap
from .hpipm_native import HPIPMProblem
from .native_address import address

__all__ = ["MAX_ACTIVE", "ActiveSetGuess", "GuessAnswer", "kkt_residuals"]

#: The most violated inequalities the guess holds active; with more, each costing one more
#: factorization, the interior point (4-5 factorizations and their residuals) is no slower.
MAX_ACTIVE = 3

_VOID = ctypes.c_void_p
#: the fields of the dynamics and the cost: the same sizes in the problem without inequalities
_DATA = ("A", "B", "b", "Q", "S", "R", "q", "r")


class GuessAnswer(NamedTuple):
    """A verified answer of the guess, in HPIPM's solution layout.

    ``z`` is ``[u, x, pi]`` (the flat ``sol_flat`` arrays of the inputs, the states and the
    dynamics' multipliers, one after the other); ``lam`` the signed multipliers ``lam_u -
    lam_l`` in the layout of ``lam_lb`` then ``lam_lg`` (zero off the active set), of which
    ``y_bounds`` and ``y_rows`` are the two parts; ``active`` the number of inequalities held.
    """

    z: np.ndarray
    lam: np.ndarray
    y_bounds: np.ndarray
    y_rows: np.ndarray
    active: int


class ActiveSetGuess:
    """The problem without inequalities beside an HPIPM problem, and the checks of the guess.

    Parameters
    ----------
    smap : StageMap
        The map of the QP's structure.
    problem : HPIPMProblem
        The backend's problem (its stage arrays hold the loaded QP's numbers).
    tol : float
        The absolute tolerance of the inequalities and of the multipliers' signs.
    """

    def __init__(self, smap: StageMap, problem: HPIPMProblem, tol: float) -> None:
        st = smap.stages
        N = st.N
        none = [np.zeros(0, dtype=np.int32)] * (N + 1)
        self.tol = float(tol)
        self.main = problem
        self.free = HPIPMProblem(
            st.nx, st.nu, [0] * (N + 1), none, none, none, [(np.zeros(0), np.zeros(0))] * (N + 1), "speed", {}
        )
        self.free.set_argument("comp_res_exit", 0)  # its one factorization: no residuals wanted
        self.free.read(problem, _DATA)  # its dynamics and cost: the loaded QP's, packed from the main arrays
        self._seed, self._sens = self._sensitivity_structs()
        self._constraints(smap, problem)
        self._calls = self._free_calls() if AVAILABLE else None
        self._held = self._held_arguments(st) if AVAILABLE else None

    @property
    def z_size(self) -> int:
        """int: The size of ``[u, x, pi]``, a solution of the free problem."""
        sol = self.free.sol_flat
        return int(sol["u"].size + sol["x"].size + sol["pi"].size)

    def free_arguments(self, z: np.ndarray) -> tuple[Any, ...]:
        """:func:`~solvers.hpipm_kernels.free_solve`'s arguments but the block, its solution into ``z``.

        Returns
        -------
        tuple
            ``(calls, solution, z, inequalities, c, tol, active, upper)`` (compiled: ``calls`` is
            ``None`` without Numba).
        """
        sol = self.free.sol_flat
        inequalities = (self._bounds, self._table, self._sides, self._side_masks)
        solution = (sol["u"], sol["x"], sol["pi"])
        return (self._calls, solution, z, inequalities, self._c, self.tol, self._broken, self._above)

    def _held_arguments(self, st: Any) -> tuple[Any, ...]:
        """:func:`~solvers.hpipm_held.held`'s ``guess``: HPIPM's sensitivity calls, the seeds' tables, scratch."""
        free, lib = self.free, self.free._lib
        pointer = lambda a: int(a.value or 0)  # noqa: E731
        names = ("d_ocp_qp_seed_set_zero", "d_ocp_qp_seed_set_seed_r", "d_ocp_qp_seed_set_seed_q")
        calls = (
            *(address(lib, name) for name in names),
            address(lib, "d_ocp_qp_ipm_sens_frw"),
            address(lib, "d_ocp_qp_sol_get_all"),
            pointer(self._seed),
            tuple(pointer(a) for a in (free.qp, self._seed, self._sens, free.arg, free.ws)),
            tuple(pointer(a) for a in self._sens_get_all),
        )
        count = self._count
        bound = np.zeros((4, count), dtype=np.int64)  # per bound: its stage, field, stage size, component
        for i, (k, field, size, component) in self._bound_seed.items():
            bound[:, i] = (k, SEED_R if field == "r" else SEED_Q, size, component)
        row_stage = np.array([row[0] for row in self._rows], dtype=np.int64)
        scratch = np.empty(max(1, *st.nx, *st.nu))
        seeds = (np.array(self._kind, dtype=np.int64), *bound, self._table, row_stage, scratch)
        sol = free.sol_flat
        inequalities = (self._bounds, self._table, self._sides, self._side_masks)
        work = (
            np.empty((MAX_ACTIVE, self.z_size)),
            np.empty((MAX_ACTIVE, count)),
            np.empty((MAX_ACTIVE, MAX_ACTIVE)),
            np.empty(MAX_ACTIVE),
            np.empty(MAX_ACTIVE),
            np.empty(count),
        )
        broken = (self._broken, self._above, self._c, self._lam)
        return (calls, seeds, (sol["u"], sol["x"], sol["pi"]), inequalities, work, broken)

    def _free_calls(self) -> tuple[Any, ...]:
        """The free problem's solve as :func:`~solvers.hpipm_kernels.free_solve` takes it: addresses, pointers."""
        free, lib = self.free, self.free._lib
        self._status = np.zeros(1, dtype=np.int32)  # d_ocp_qp_ipm_get_status writes it
        pointers = lambda args: tuple(int(a.value or 0) for a in args)  # noqa: E731
        names = ("d_ocp_qp_set_all", "d_ocp_qp_ipm_solve", "d_ocp_qp_sol_get_all", "d_ocp_qp_ipm_get_status")
        return (
            *(address(lib, name) for name in names),
            pointers(free._set_all_args),
            pointers((free.qp, free.qp_sol, free.arg, free.ws)),
            pointers(free._get_all_args),
            (int(free.ws.value or 0), int(self._status.ctypes.data)),
        )

    def _sensitivity_structs(self) -> tuple[_VOID, _VOID]:
        """HPIPM's seed struct and a solution struct for the sensitivities, in memory kept here."""
        free, lib = self.free, self.free._lib
        lib.d_ocp_qp_seed_strsize.restype = lib.d_ocp_qp_seed_memsize.restype = ctypes.c_size_t
        seed = free._struct(lib.d_ocp_qp_seed_strsize(), lib.d_ocp_qp_seed_memsize(free.dim))
        lib.d_ocp_qp_seed_create(free.dim, _VOID(seed[0]), _VOID(seed[1]))
        sens = free._struct(lib.d_ocp_qp_sol_strsize(), lib.d_ocp_qp_sol_memsize(free.dim))
        lib.d_ocp_qp_sol_create(free.dim, _VOID(sens[0]), _VOID(sens[1]))
        self._sens_get_all = [_VOID(sens[0]), *free._get_all_args[1:]]  # into free's solution arrays
        return _VOID(seed[0]), _VOID(sens[0])

    @property
    def applies(self) -> bool:
        """bool: Whether the QP's only equalities are its dynamics (the guess's requirement)."""
        return self._applies

    def _constraints(self, smap: StageMap, problem: HPIPMProblem) -> None:
        """Index arrays of every inequality, stage by stage (the bounds of ``u_k``, of ``x_k``, the rows).

        For each: where its value is in ``[u, x]`` of a solution (a bound) or its stage's rows,
        where its sides are in the main block, and where its direction's cost entry goes.
        """
        st, start = smap.stages, problem.start
        sizes = {f: [v.size for v in problem.data[f]] for f in problem.data}
        off = {f: np.concatenate(([0], np.cumsum(n))).astype(np.int64) for f, n in sizes.items()}
        n_u = problem.sol_flat["u"].size
        sol_u = np.concatenate(([0], np.cumsum([v.size for v in problem.sol["u"]])))
        sol_x = np.concatenate(([0], np.cumsum([v.size for v in problem.sol["x"]])))
        pos, src, lo, hi, lam = [], [], [], [], []
        self._kind: list[int] = []  # per constraint: >= 0 a bound (see _bound_seed), -1 - j row block j
        self._bound_seed: dict[int, tuple[int, str, int, int]] = {}
        lam_b = np.concatenate(([0], np.cumsum([v.size for v in problem.sol["lam_lb"]])))
        lam_g = np.concatenate(([0], np.cumsum([v.size for v in problem.sol["lam_lg"]])))
        n_lam_b = int(lam_b[-1])
        self._rows: list[tuple[int, int, slice, slice, np.ndarray, np.ndarray]] = []
        table: list[tuple[int, ...]] = []  # the rows for the kernels (hpipm_kernels.inequality_values)
        count = 0
        for k in range(st.N + 1):
            local = 0  # the place in the stage's [bu, bx] of HPIPM's lam_lb
            for idx, base, lo_f, hi_f, q_f, size in (
                (smap.idxbu[k], sol_u[k], "lbu", "ubu", "r", st.nu[k]),
                (smap.idxbx[k], n_u + sol_x[k], "lbx", "ubx", "q", st.nx[k]),
            ):
                idx = np.asarray(idx, dtype=np.int64)
                lam.append(lam_b[k] + local + np.arange(idx.size))
                local += idx.size
                pos.append(count + np.arange(idx.size))
                src.append(base + idx)
                lo.append(start[lo_f] + off[lo_f][k] + np.arange(idx.size))
                hi.append(start[hi_f] + off[hi_f][k] + np.arange(idx.size))
                for j, component in enumerate(idx):
                    self._bound_seed[count + j] = (k, q_f, int(size), int(component))
                    self._kind.append(count + j)
                count += idx.size
            ng = st.ng[k]
            if ng:
                lo.append(start["lg"] + off["lg"][k] + np.arange(ng))
                hi.append(start["ug"] + off["ug"][k] + np.arange(ng))
                self._kind.extend([-1 - len(self._rows)] * ng)
                lam.append(n_lam_b + lam_g[k] + np.arange(ng))
                C = problem.data["C"][k].reshape(st.nx[k], ng).T  # views: the loaded QP's numbers
                D = problem.data["D"][k].reshape(st.nu[k], ng).T
                u_k = slice(int(sol_u[k]), int(sol_u[k + 1]))
                x_k = slice(int(n_u + sol_x[k]), int(n_u + sol_x[k + 1]))
                self._rows.append((k, count, u_k, x_k, C, D))
                table.append(
                    (
                        count,
                        ng,
                        u_k.start,
                        st.nu[k],
                        x_k.start,
                        st.nx[k],
                        start["C"] + off["C"][k],
                        start["D"] + off["D"][k],
                    )
                )
                count += ng
        ints = lambda parts: np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)  # noqa: E731
        self._pos, self._src = ints(pos), ints(src)
        self._lo, self._hi = ints(lo), ints(hi)
        self._lmask = np.concatenate([m[0] for m in smap.masks]).astype(bool)
        self._umask = np.concatenate([m[1] for m in smap.masks]).astype(bool)
        self._count = count
        self._bounds, self._sides, self._side_masks = (
            (self._pos, self._src),
            (self._lo, self._hi),
            (self._lmask, self._umask),
        )
        self._table = np.array(table, dtype=np.int64).reshape(-1, 8)
        self._c = np.empty(count)
        self._broken, self._above = np.zeros(MAX_ACTIVE + 1, np.int64), np.zeros(MAX_ACTIVE + 1, np.bool_)
        self._lam = ints(lam)  # into [lam_lb, lam_lg] flat
        self._n_lam = (n_lam_b, int(lam_g[-1]))
        self._n_u, self._n_ux = n_u, n_u + problem.sol_flat["x"].size
        self._applies = not any(len(e) for e in smap.idxe)

    def _values(self, ux: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Every inequality's value at a solution ``[u, x, ...]``: the bounded components, ``C_k x_k + D_k u_k``."""
        c = np.empty(self._count) if c is None else c
        inequality_values(ux, self._bounds, self._table, self.main.block, c)
        return c

    def _direction(self, i: int) -> None:
        """Seed constraint ``i``'s row (or a bound's unit vector) as the cost's linear term; back-solve.

        HPIPM's forward sensitivity (``d_ocp_qp_ipm_sens_frw``) reuses the factorization of the
        last solve: the solution's derivative with respect to the cost's linear term along the
        seed, which for the problem without inequalities is the direction ``z_i`` itself. The
        result is read into the free problem's solution arrays.
        """
        lib, seed, free = self.free._lib, self._seed, self.free
        lib.d_ocp_qp_seed_set_zero(seed)
        for k, field, vector in self._seeds(i):
            getattr(lib, f"d_ocp_qp_seed_set_seed_{field}")(k, _VOID(vector.ctypes.data), seed)
        lib.d_ocp_qp_ipm_sens_frw(free.qp, seed, self._sens, free.arg, free.ws)
        lib.d_ocp_qp_sol_get_all(*self._sens_get_all)

    def _seeds(self, i: int) -> list[tuple[int, str, np.ndarray]]:
        """The stage vectors of constraint ``i``'s seed: ``(stage, "r" or "q", vector)``."""
        kind = self._kind[i]
        if kind >= 0:  # a bound: the unit vector of its component
            k, field, size, j = self._bound_seed[i]
            unit = np.zeros(size)
            unit[j] = 1.0
            return [(k, field, unit)]
        k, first, _, _, C, D = self._rows[-kind - 1]
        out = [(k, "r", np.ascontiguousarray(D[i - first]))] if D.shape[1] else []
        return out + ([(k, "q", np.ascontiguousarray(C[i - first]))] if C.shape[1] else [])

    def _solution(self) -> np.ndarray:
        """``[u, x, pi]`` of the free problem's last solve (one copy)."""
        sol = self.free.sol_flat
        return np.concatenate((sol["u"], sol["x"], sol["pi"]))

    def solve(self) -> GuessAnswer | None:
        """The QP's solution by the guess, or ``None`` when the guess is not verified.

        Reads the numbers loaded in the main problem's stage arrays (its ``set_all`` is not needed).

        Returns
        -------
        GuessAnswer or None
            The verified solution, or ``None``: the caller runs the interior point.
        """
        main, free = self.main, self.free
        block, tol = main.block, self.tol
        c0 = self._c
        if self._calls is not None:  # compiled: the C calls by address and the checks, one call
            z0 = np.empty(self.z_size)
            args = self.free_arguments(z0)
            kernel: Any = free_solve  # a Numba dispatcher (its type hides the signature)
            status, k = kernel(*args[:4], block, *args[4:])
            if status != 0:
                return None
        else:
            free.set_all()
            if free.solve()[0] != 0:
                return None
            z0 = self._solution()
            self._values(z0, c0)
            k = violated(c0, block, self._sides, self._side_masks, tol, self._broken, self._above)
        return self.held(z0, k)

    def held(self, z0: np.ndarray, k: int) -> GuessAnswer | None:
        """:meth:`solve` after the free problem's solve: ``z0`` its ``[u, x, pi]``, ``k`` the inequalities it breaks.

        The values at ``z0`` and the first broken inequalities are the ones the free solve left
        in this guess's arrays (``_c``, ``_broken``, ``_above``), as :meth:`solve` or
        :func:`~solvers.hpipm_held.guess_step` writes them.

        Returns
        -------
        GuessAnswer or None
            As :meth:`solve`'s.
        """
        block, tol, c0 = self.main.block, self.tol, self._c
        if k == 0:
            return self._answer(z0, self._broken[:0], np.zeros(0))
        if k > MAX_ACTIVE:
            return None
        if self._held is not None:  # compiled (the compiled caller's numbers: hpipm_held.guess_step)
            z, lam = np.empty(z0.size), np.empty(sum(self._n_lam))
            kernel: Any = held_kernel
            if not kernel(self._held, z0, k, block, tol, z, lam):
                return None
            n_b = self._n_lam[0]
            return GuessAnswer(z, lam, lam[:n_b], lam[n_b:], k)
        active, upper = self._broken[:k].copy(), self._above[:k].copy()
        n_ux = self._n_ux
        Z = np.empty((z0.size, k), order="F")  # its columns contiguous, as the kernels read them
        for j in range(k):
            self._direction(int(active[j]))
            Z[:, j] = self._solution()
        C = np.empty((self._count, k))  # the inequalities' values along each direction
        for j in range(k):
            C[:, j] = self._values(Z[:n_ux, j])
        S = C[active]
        if not (np.diag(S) < 0.0).all():  # a_i' z_i = -a_i' M a_i < 0 unless M a_i = 0
            return None
        rhs = np.where(upper, block[self._hi[active]], block[self._lo[active]]) - c0[active]
        if k == 1:
            s = rhs / S[0]
        else:
            try:
                s = np.linalg.solve(S, rhs)
            except np.linalg.LinAlgError:
                return None
        if np.where(upper, s < -tol, s > tol).any():
            return None
        c = c0 + C @ s
        if violated(c, block, self._sides, self._side_masks, tol, self._broken, self._above):
            return None
        return self._answer(z0 + Z @ s, active, s)

    def _answer(self, z: np.ndarray, active: np.ndarray, s: np.ndarray) -> GuessAnswer:
        y = np.zeros(sum(self._n_lam))
        y[self._lam[active]] = s
        return GuessAnswer(z, y, y[: self._n_lam[0]], y[self._n_lam[0] :], int(active.size))


def kkt_residuals(qp: Any, x: np.ndarray, y: np.ndarray, y_bounds: np.ndarray) -> tuple[float, float, float, float]:
    """The optimality conditions of a QP at a primal-dual point, as residuals and their scales.

    ``dual``: stationarity ``max|P x + q + A'y + y_bounds|``, scaled by ``max(1, |q|, |P x|,
    |A'y|)``; ``primal``: the largest violation of ``l <= A x <= u`` and ``lb <= x <= ub``,
    together with complementarity (a nonzero multiplier's side, ``> 0`` the upper one and ``< 0``
    the lower one, must hold tight: an infinite side with a nonzero multiplier is an infinite
    residual), scaled by ``max(1, |A x|, |x|)``. A NaN anywhere is an infinite residual.

    Parameters
    ----------
    qp : QP
        The problem (its full symmetric ``P``, ``A``, ``q``, ``l``, ``u`` and bounds).
    x, y, y_bounds : ndarray
        The point and its multipliers (the QP's convention, ``y = lam_u - lam_l``).

    Returns
    -------
    dual, dual_scale, primal, primal_scale : float
        Compiled for CSC matrices (one pass over their entries), NumPy otherwise.
    """
    lb, ub = qp.bounds()
    P, A = qp.P, qp.A
    if AVAILABLE and sp.isspmatrix_csc(P) and sp.isspmatrix_csc(A):
        csc = (P.indptr, P.indices, P.data), (A.indptr, A.indices, A.data)
        return csc_kkt(*csc, x, qp.q, y, y_bounds, (qp.l, qp.u), (lb, ub))
    Px, Ax, Aty = P @ x, A @ x, A.T @ y
    stationary = np.abs(Px + qp.q + Aty + y_bounds)
    sides = [
        np.maximum.reduce([low - v, v - high, np.zeros_like(v)]) for v, low, high in ((Ax, qp.l, qp.u), (x, lb, ub))
    ]
    tight = [
        np.where(mult > 0, np.abs(high - v), np.where(mult < 0, np.abs(v - low), 0.0))
        for v, low, high, mult in ((Ax, qp.l, qp.u, y), (x, lb, ub, y_bounds))
    ]
    primal_parts = np.concatenate([np.maximum(a, b) for a, b in zip(sides, tight)])

    def worst(v: np.ndarray) -> float:
        return float(np.inf if np.isnan(v).any() else v.max(initial=0.0))

    def largest(*vs: np.ndarray) -> float:
        return max(1.0, *(float(np.abs(v).max(initial=0.0)) for v in vs))

    return worst(stationary), largest(qp.q, Px, Aty), worst(primal_parts), largest(Ax, x)
