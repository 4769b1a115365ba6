"""Backend for `HPIPM <https://github.com/giaf/hpipm>`_ (interior point, Riccati recursion on the stages).

HPIPM solves optimal-control QPs: stages ``k = 0 .. N`` of states ``x_k`` and inputs ``u_k``,
the dynamics ``x_{k+1} = A_k x_k + B_k u_k + b_k``, a cost that couples one stage's variables
only, box bounds and general rows ``lg <= C_k x_k + D_k u_k <= ug`` per stage, in time linear in
``N``. It is reached through its own C API (:mod:`solvers.hpipm_native`) in the library that
CasADi's wheels ship (the ``hpipm`` extra installs CasADi), not through CasADi's ``conic``
interface: no CasADi function is built or called.

A QP declares its stages with ``QP(..., stages=Stages(nx, nu, ng, variables, rows))``
(:mod:`solvers.stages`); the variables and rows may be in any order (the index arrays of
:class:`~solvers.hpipm_map.StageMap`, computed at setup, permute them). A QP without
stages is solved as one stage whose inputs are all its variables and whose general rows
are all its rows (:meth:`~solvers.stages.Stages.single`): HPIPM then factors one dense
block, which is correct for any QP but has none of the structure's speed. A QP whose
numbers break its declared structure (a cost or row entry across stages, a dynamics
coefficient of ``x_{k+1}`` other than 1) is refused: the solve returns
:attr:`~solvers.Status.SOLVER_ERROR` naming the entry.

Infinite sides are not replaced by large numbers: a component with no finite bound is left
out of HPIPM's ``idxbx``/``idxbu``, and an infinite side of a bound or row is switched off
by HPIPM's mask of that side. Equalities (``l = u``, fixed variables) are declared as such.
Update path: the numbers are gathered into HPIPM's stage arrays and packed by
``d_ocp_qp_set_all``; the solve is ``d_ocp_qp_ipm_solve`` and ``d_ocp_qp_sol_get_all``.
Interior point: a primal warm start is ignored. HPIPM has no infeasibility detection (an
infeasible QP ends at the iteration limit or at HPIPM's minimal step, both non-usable
statuses) and no time limit of its own: a ``time_limit`` caps the interior point's
iterations instead, at the time left over the time of one iteration (the last interior
point's, or before any the guess's one factorization), one iteration at least, and an
interior point stopped by that cap before it converged is :attr:`~solvers.Status.TIME_LIMIT`.
The guess is not limited (one factorization), nor the load of the QP before it.

Active-set guess (:mod:`solvers.hpipm_shortcut`, on by default for a QP with declared
stages whose only equalities are its dynamics): the QP is first solved without its
inequalities (one Riccati factorization) and, where that breaks at most three of them, with
those held at their sides (one back-substitution each); the answer is taken only when it
satisfies the QP's optimality conditions, checked on the QP's own numbers (every row and
bound, the multipliers' signs on tight sides, stationarity), else HPIPM's interior point
solves the QP as before. Such an answer reports 0 iterations, the
message ``"SUCCESS (active-set guess)"`` and ``guess_active`` (the number held) in its
extras. On the LMPC's sparse QPs at N = 100, 53 of 60 closed-loop QPs were answered so. A
caller compiled end to end (the LMPC's sparse step) makes the load and the guess itself, on the
backend's arrays (:mod:`solvers.hpipm_handles`).
:meth:`~solvers.timing.BareCalls.bare_call`: the stage arrays copied in and the solve (the
guess below, else ``set_all`` and the interior point); it returns HPIPM's status.

Settings: ``mode`` (HPIPM's default set: ``"speed_abs"``, ``"speed"``, ``"balance"``,
``"robust"``; default ``"speed"`` for a QP with declared stages, ``"robust"`` for one without:
in ``"speed"`` HPIPM ran to its iteration limit on test QPs with 30 equality rows among the
general rows, which is where the equalities of a QP without stages go; an interior point in that
default ``"robust"`` that fails, at its iteration limit or minimal step, runs once more with
``"balance"``'s settings, which solved a condensed QP on which robust stopped at its limit) and the names
of ``d_ocp_qp_ipm_arg_set_<name>``
(:data:`~solvers.hpipm_native.ARG_SETTINGS`: ``iter_max``, ``tol_stat``, ``mu0``, ...), and
``guess`` (``True``/``False``, the active-set guess above).
Extras: HPIPM's residuals (``res_stat``, ``res_eq``, ``res_ineq``, ``res_comp``), ``dual_gap``
and ``obj``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from ._compiled import AVAILABLE
from .answers import RawResult
from .backend import BackendBase
from .errors import InvalidOptionError, InvalidQPError, NativeSolverError
from .hpipm_cap import TIMED_OUT, IterationCap
from .hpipm_handles import GuessHandles
from .hpipm_kernels import A_OUTSIDE, NOT_IDENTITY, P_OUTSIDE, guess_kkt, load_block, load_block_numpy
from .hpipm_library import LIBRARY_DIR, description, named_folder
from .hpipm_map import StageMap
from .hpipm_native import ARG_SETTINGS, MODES, HPIPMProblem, library_path
from .hpipm_shortcut import ActiveSetGuess, GuessAnswer, kkt_residuals
from .qp import QP, Status

__all__ = ["HPIPMBackend"]

_NAMES = {0: "SUCCESS", 1: "MAX_ITER", 2: "MIN_STEP", 3: "NAN_SOL", 4: "INCONS_EQ", TIMED_OUT: "TIME_LIMIT"}
_BROKEN = {
    P_OUTSIDE: "hpipm: P couples variables of different stages (not the declared stage structure)",
    A_OUTSIDE: "hpipm: A has an entry outside the declared stage structure",
    NOT_IDENTITY: "hpipm: a dynamics row's coefficient of x_{k+1} is not 1",
}


class _Guessed(NamedTuple):
    """A verified active-set guess in the QP's terms: ``x``, ``y``, ``y_bounds`` and how many were held."""

    x: np.ndarray
    y: np.ndarray
    y_bounds: np.ndarray
    active: int


class HPIPMBackend(GuessHandles, IterationCap, BackendBase):
    """HPIPM.

    ``eps_abs`` maps to HPIPM's ``tol_stat``, ``tol_eq``, ``tol_ineq`` and ``tol_comp``
    (HPIPM's tolerances are absolute; ``eps_rel`` has no counterpart and is not used);
    ``max_iter`` to ``iter_max``.
    """

    name = "hpipm"
    fresh_results = True  # x, y and y_bounds are gathered into new arrays
    uses_warm_start = False  # an interior point from its own starting point
    _native_class = True  # guess handles for this class, not for its subclasses (GuessHandles)
    package = "casadi"
    extra = "hpipm"
    # HPIPM's absolute tolerances: at 1e-10 its stationarity stalls above the tolerance on
    # QPs with many equality rows among the general rows (observed 5e-3 after 100
    # iterations); at 1e-8 x was off by up to 2e-6 on the test QPs, at 1e-9 by 4.3e-8.
    default_eps_abs = 1e-9
    default_eps_rel = 1e-9
    default_max_iter = 100
    # HPIPM has no time limit of its own: a call's time limit caps its iterations instead, by the
    # time an iteration took (see _iteration_cap).
    supports_time_limit = True
    option_checks = MappingProxyType(
        {
            "tol_stat": "tolerance",
            "tol_eq": "tolerance",
            "tol_ineq": "tolerance",
            "tol_comp": "tolerance",
            "iter_max": "iterations",
        }
    )
    status_map = MappingProxyType(
        {
            "SUCCESS": Status.OPTIMAL,
            "MAX_ITER": Status.MAX_ITERATIONS,
            "MIN_STEP": Status.NUMERICAL_ERROR,
            "NAN_SOL": Status.NUMERICAL_ERROR,
            "INCONS_EQ": Status.PRIMAL_INFEASIBLE,
            "TIME_LIMIT": Status.TIME_LIMIT,
        }
    )

    @classmethod
    def missing_requirement(cls) -> tuple[str, str] | None:
        """``("casadi", "hpipm")`` when CasADi or the HPIPM library in it is missing, else ``None``."""
        missing = super().missing_requirement()
        if missing is None and library_path() is None:
            folder = named_folder()
            if folder:
                return (f"libhpipm in the folder named by {LIBRARY_DIR} ({folder!r})", cls.extra)
            return ("casadi (a build shipping libhpipm)", cls.extra)
        return missing

    @classmethod
    def version(cls) -> str | None:
        """CasADi's version, and the library where it is not CasADi's (``"3.8.2; BLASFEO X64_INTEL_HASWELL (...)"``).

        The library this process loaded, else the one it would load
        (:func:`solvers.hpipm_library.description`).
        """
        version = super().version()
        library = description() if version is not None else None
        return version if library is None else f"{version}; {library}"

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return frozenset(ARG_SETTINGS) | {"mode", "guess"}

    def _check_native_settings(self) -> None:
        values = self._values()
        mode = values.pop("mode")
        guess = values.pop("guess")
        if not isinstance(guess, (bool, np.bool_)):
            raise InvalidOptionError(
                f"setting 'guess' of backend 'hpipm' must be True or False, got {guess!r}",
                option="guess",
                backend=self.name,
            )
        if mode not in MODES:
            raise InvalidOptionError(
                f"setting 'mode' of backend 'hpipm' must be one of {sorted(MODES)}, got {mode!r}",
                option="mode",
                backend=self.name,
            )
        for key, value in values.items():
            kind = ARG_SETTINGS[key]
            integer = kind.__name__ == "c_int"
            ok = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float, np.floating))
            if not ok or isinstance(value, bool):
                raise InvalidOptionError(
                    f"setting {key!r} of backend 'hpipm' must be {'an integer' if integer else 'a number'}, "
                    f"got {value!r}",
                    option=key,
                    backend=self.name,
                )

    def _values(self, staged: bool = False) -> dict[str, Any]:
        values: dict[str, Any] = {"mode": "speed" if staged else "robust", "guess": True, "iter_max": self.max_iter}
        for key in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp"):
            values[key] = self.eps_abs
        values.update(self.settings)
        return values

    # ------------------------------------------------------------------ setup and update
    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
        self._problem = None
        smap = StageMap(qp)
        st = smap.stages
        values = self._values(qp.stages is not None)
        mode, guess = values.pop("mode"), values.pop("guess")
        self._problem = HPIPMProblem(st.nx, st.nu, st.ng, smap.idxbx, smap.idxbu, smap.idxe, smap.masks, mode, values)
        self._iter_max = self._loaded_cap = int(values["iter_max"])
        self._tolerances = {**values, "comp_res_exit": bool(values.get("comp_res_exit", mode != "speed_abs"))}
        self._per_iteration = 0.0  # seconds an interior-point iteration takes (0: not measured yet)
        # robust's interior point failed (MAX_ITER, 100 iterations) on a condensed LMPC QP of
        # cond(P) = 175 that balance solved in 40: a default robust mode gets a second try in balance
        self._retry = (mode, values) if mode == "robust" and "mode" not in self.settings else None
        self._map = smap
        self._guess = None
        if guess and qp.stages is not None:
            candidate = ActiveSetGuess(smap, self._problem, self.eps_abs)
            self._guess = candidate if candidate.applies else None
        self._n, self._m = qp.n, qp.m
        P: Any = qp.P
        self._P_indices = P.indices if sp.issparse(P) and P.format == "csc" else None
        self._gathers(qp)
        self._load(qp)

    def _gathers(self, qp: QP) -> None:
        """One index (and sign) per entry of HPIPM's float block into the QP's values, end to end.

        The values are ``P``'s entries, ``A``'s, ``q``, ``l``, ``u``, ``lb``, ``ub`` and a
        trailing 0.0 (taken by the entries no value reaches and by the masked-off infinite
        sides), copied into one array per load (:meth:`_load`).
        """
        smap, problem = self._map, self._problem
        lengths = [self._P_values(qp).size, qp.A_data().size, qp.n, qp.m, qp.m, qp.n, qp.n]
        base = dict(zip(("P", "A", "q", "l", "u", "lb", "ub"), np.cumsum([0, *lengths[:-1]])))
        zero = int(sum(lengths))
        block, start = problem.block, problem.start
        gather = np.full(block.size, zero, dtype=np.intp)
        sign = np.ones(block.size)
        for field, dst, src in smap.P_gathers:
            gather[start[field] + dst] = base["P"] + src
        for field, dst, src, negate in smap.A_gathers:
            gather[start[field] + dst] = base["A"] + src
            if negate:
                sign[start[field] + dst] = -1.0
        for field, dst, src in smap.q_gathers:
            gather[start[field] + dst] = base["q"] + src
        dst, src = smap.b
        gather[start["b"] + dst] = base["l"] + src
        for field, dst, src, side, off in (*smap.bounds, *smap.rows):
            gather[start[field] + dst] = base[side] + src
            gather[start[field] + off] = zero  # masked off: HPIPM reads a 0.0 it does not use
        self._values_buffer = np.zeros(zero + 1)
        self._bases = np.array(list(base.values()), dtype=np.int64)
        self._gather, self._sign = gather, sign
        self._checks = (smap.P_outside, smap.A_outside, smap.identity)
        self._maps = self._solution_maps()

    def _solution_maps(self) -> tuple[np.ndarray, ...]:
        """The maps of :func:`~solvers.hpipm_kernels.guess_kkt`: from a guess (``z``, multipliers) to the QP."""
        smap, guess = self._map, self._guess
        if guess is None:
            return ()
        x_from = np.empty(self._n, dtype=np.int64)
        for field, js, src in smap.x_parts:
            x_from[js] = src if field == "u" else guess._n_u + src
        n_lam_b = guess._n_lam[0]
        (dyn, dyn_src), (gen, gen_src), (jb, bnd_src) = smap.y_dyn, smap.y_gen, smap.y_bnd
        ints = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
        return tuple(ints(a) for a in (x_from, dyn, guess._n_ux + dyn_src, gen, n_lam_b + gen_src, jb, bnd_src))

    def _update(self, qp: QP) -> None:
        if self._preloaded is not None:  # loaded by a compiled caller (GuessHandles.guess_answer)
            return
        if self._same_P_pattern(qp):
            self._load(qp)
        else:  # another full pattern of the same upper triangle: set up anew
            self._setup(qp, None)

    def _load(self, qp: QP) -> None:
        """Gather the numbers of ``qp`` into HPIPM's stage arrays; pack them (``set_all``) unless the guess may answer.

        With the active-set guess the packing waits for the interior point (:meth:`_run`), which
        a verified guess does not need.
        """
        P = self._P_values(qp)
        A = qp.A_data()
        lb, ub = qp.bounds()
        problem = self._problem
        sources = (P, A, qp.q, qp.l, qp.u, lb, ub)
        block = problem.block
        load = load_block if AVAILABLE else load_block_numpy
        code = load(sources, self._bases, self._values_buffer, self._gather, self._sign, block, self._checks)
        if code:
            raise InvalidQPError(_BROKEN[code])
        if self._guess is None:
            problem.set_all()
        self._packed = self._guess is None

    def _P_values(self, qp: QP) -> np.ndarray:
        """The stored entries of ``P`` in the order of the map (C order for a dense ``P``)."""
        P = qp.P
        if isinstance(P, np.ndarray):
            return P.reshape(-1)
        csc = P if P.format == "csc" else sp.csc_matrix(P)
        return np.asarray(csc.data)

    def _same_P_pattern(self, qp: QP) -> bool:
        """Whether a sparse ``P`` has the full pattern of the setup (the structure fixes its upper triangle only)."""
        P, pattern = qp.P, self._map.P_pattern
        if pattern is None or isinstance(P, np.ndarray):
            return True
        csc = P if P.format == "csc" else sp.csc_matrix(P)
        if csc.indices is self._P_indices:
            return True
        same = csc.indices.tobytes() == pattern[1] and csc.indptr.tobytes() == pattern[0]
        if same:
            self._P_indices = csc.indices
        return same

    # ------------------------------------------------------------------ solve
    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        tic = time.perf_counter()
        problem = self._problem
        preloaded = self._preloaded  # a compiled caller's free solve: its solution and broken inequalities
        if self._guess is not None:
            if preloaded is None:
                answer = self._guess.solve()
            else:
                answer = None if preloaded[0] is None else self._guess.held(*preloaded)
            if answer is not None:
                guessed = self._stationary(qp, answer)
                if guessed is not None:
                    return guessed
            if not self._per_iteration and preloaded is None:  # one factorization and its checks: an iteration's time
                self._per_iteration = time.perf_counter() - tic
        if not self._packed:
            problem.set_all()
            self._packed = True
        cap = self._iteration_cap(tic)
        start = time.perf_counter()
        status, iterations = problem.solve()
        if iterations:
            self._per_iteration = (time.perf_counter() - start) / iterations
        if status == 1 and cap < self._iter_max:  # MAX_ITER under a cap of the time limit
            return self._capped(), iterations
        if status in (1, 2) and self._retry is not None:
            status, more = self._retried(tic)
            iterations += more
        return status, iterations

    def _stationary(self, qp: QP, answer: GuessAnswer) -> _Guessed | None:
        """The guess in the QP's variables and rows, if it satisfies the QP's KKT conditions, else ``None``.

        The guess checked the inequalities and the multipliers' signs on HPIPM's side; here all
        of the optimality conditions are checked again on the QP's own numbers
        (:func:`~solvers.hpipm_shortcut.kkt_residuals`: stationarity, every row and bound
        including the dynamics, every held side tight), each relative to its largest term. A
        factorization with a regularized zero pivot (a cost flat along a direction the dynamics
        leave free) puts 1e15-sized numbers into the guess, whose cancellation can break the
        dynamics while HPIPM's side of the checks still holds.
        """
        P: Any = qp.P
        A: Any = qp.A
        if not (AVAILABLE and sp.isspmatrix_csc(P) and sp.isspmatrix_csc(A)):
            return self._stationary_numpy(qp, answer)
        lb, ub = qp.bounds()
        x, y, y_bounds = np.empty(self._n), np.empty(self._m), np.empty(self._n)
        matrices = (P.indptr, P.indices, P.data, A.indptr, A.indices, A.data, qp.q, qp.l, qp.u, lb, ub)
        dual, dual_scale, primal, primal_scale = guess_kkt(answer.z, answer.lam, self._maps, matrices, (x, y, y_bounds))
        if not (dual <= self.eps_abs * dual_scale and primal <= self.eps_abs * primal_scale):
            return None
        return _Guessed(x, y, y_bounds, answer.active)

    def _stationary_numpy(self, qp: QP, answer: GuessAnswer) -> _Guessed | None:
        """:meth:`_stationary` in NumPy (for matrices other than CSC, or without Numba)."""
        x_from, dyn, dyn_src, gen, gen_src, jb, bnd_src = self._maps
        z, lam = answer.z, answer.lam
        x = z[x_from]
        y = np.zeros(self._m)
        y[dyn] = -z[dyn_src]  # HPIPM's pi multiplies A x + B u + b - x_{k+1}
        y[gen] = lam[gen_src]
        y_bounds = np.zeros(self._n)
        y_bounds[jb] = lam[bnd_src]
        dual, dual_scale, primal, primal_scale = kkt_residuals(qp, x, y, y_bounds)
        if not (dual <= self.eps_abs * dual_scale and primal <= self.eps_abs * primal_scale):
            return None
        return _Guessed(x, y, y_bounds, answer.active)

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        if type(handle) is _Guessed:
            return handle.x, "SUCCESS", "SUCCESS (active-set guess)", 0
        status, iterations = handle
        sol = self._problem.sol_flat
        x = np.empty(self._n)
        for field, js, src in self._map.x_parts:
            x[js] = sol[field][src]
        name = _NAMES.get(status, status)
        return x, name, name, iterations

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        if type(handle) is _Guessed:
            return self._guess_result(qp, handle)
        x, name, message, iterations = self._primal(qp, handle)
        smap, sol = self._map, self._problem.sol_flat
        y = np.zeros(self._m)
        rows, src = smap.y_dyn
        y[rows] = -sol["pi"][src]  # HPIPM's pi multiplies A x + B u + b - x_{k+1}
        rows, src = smap.y_gen
        y[rows] = sol["lam_ug"][src] - sol["lam_lg"][src]
        y_bounds = np.zeros(self._n)
        js, src = smap.y_bnd
        y_bounds[js] = sol["lam_ub"][src] - sol["lam_lb"][src]
        extras = self._problem.residuals()
        return RawResult._make(
            (x, y, y_bounds if qp.has_bounds else None, name, message, iterations, None, None, extras)
        )

    def _guess_result(self, qp: QP, handle: _Guessed) -> RawResult:
        """The whole answer of a verified guess, its measures computed as HPIPM's are named."""
        x, name, message, iterations = self._primal(qp, handle)
        y, yb = handle.y, (handle.y_bounds if qp.has_bounds else None)
        extras = {
            "res_stat": qp.dual_residual(x, y, yb),
            "res_eq": qp.primal_residual(x),
            "res_ineq": qp.primal_residual(x),  # HPIPM's two measures; the QP has one for both
            "res_comp": 0.0,
            "dual_gap": qp.duality_gap(x, y, yb),
            "obj": qp.objective(x),
            "guess_active": handle.active,
        }
        return RawResult._make((x, y, yb, name, message, iterations, None, None, extras))

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """The stage arrays copied in and :meth:`_run` (the guess, else ``set_all`` and the IPM); HPIPM's status."""
        problem = self._problem
        if problem is None:
            raise NativeSolverError("hpipm: no problem is set up")
        saved = [(flat, flat.copy()) for flat in problem.flat.values()]
        run = self._run

        def bare() -> Any:
            for flat, values in saved:
                np.copyto(flat, values)
            self._packed = False  # the guess's call packs its own problem, the IPM's set_all this one
            answer = run(qp, None)
            return 0 if type(answer) is _Guessed else answer[0]

        return bare

    def _reset(self) -> None:
        self._problem = None

    def settings_used(self) -> Mapping[str, Any]:
        """The values given to HPIPM's IPM argument (derived options and ``settings``).

        Returns
        -------
        mapping
            ``mode`` and the ``d_ocp_qp_ipm_arg_set_<name>`` values.
        """
        return MappingProxyType(self._values())
