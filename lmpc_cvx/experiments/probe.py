"""The solver-call timings of an LMPC run: its QPs solved again by the backend and by the bare solver.

:class:`SolverProbe` rebuilds the QPs of a run at the recorded states and solves them again,
so that every solver starts each timed QP from the state the closed loop started it from: for
a native backend the whole sequence in order, by the backend (``backend.solve``) and by the
bare native solver (:meth:`solvers.BackendBase.bare_calls`: the native update and solve
alone); for a cvxpy backend a sample of the steps, each right after the QP of the step before
it, by the backend and by the smallest cvxpy problem of the same size
(:func:`solvers.cvxpy_.floor_calls`, the cost of cvxpy's own parameter handling).
:func:`~lmpc_cvx.experiments.bench.bench` measures them in turns with the closed loops.
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.lmpc import LMPC
from ..errors import InvalidArgumentError
from ..sim import SimulationResult

#: how many of a run's steps have their QP solved again for a cvxpy backend's solver-call timings
#: (a native backend's are a replay of every step)
SOLVER_SAMPLES = 20
#: how many times each of those QPs is solved for them
SOLVER_REPEATS = 25


def _is_cvxpy(name: str | None) -> bool:
    return bool(name) and str(name).startswith("cvxpy-")


class SolverProbe:
    """The solver-call timings of one LMPC run, QP by QP: its backend, the bare native solver, the cvxpy floor.

    The QPs of the run are rebuilt at the recorded states (on the readable route, with the
    run's cost scale), once, when the probe is made, and solved again so that every solver
    starts each timed QP from the state the closed loop started it from (the previous working
    set of an active-set solver, the previous iterate and step size of a warm-started one):

    * native backends (:attr:`replayed`): the whole sequence, every step's QP in order (a step
      that fell back before solving, its warm start diverged or its QP not finite, solved
      none in the closed loop and none here either), by a
      new instance of the run's backend (``solve``, its in-place update path) and, alternating
      with it QP by QP, by the bare native solver (:meth:`solvers.BackendBase.bare_calls`:
      the native update and solve alone, the data converted beforehand), each step after the
      first timed once. Only a replay of the whole sequence reproduces a solver whose state
      carries over from solve to solve (OSQP's step size adapts over many solves: set up on a
      sampled pair instead, it took 1600 iterations on a supply-vessel QP that the closed
      loop's solver took 200 on);
    * cvxpy backends: ``samples`` steps spread over the run, each solved ``repeats`` times
      right after its predecessor (untimed), by the backend and by the smallest cvxpy problem
      of the same size (:func:`solvers.cvxpy_.floor_calls`, the predecessor on the same
      problem first), which stands for cvxpy's own parameter handling, not for the run's
      solver state.

    :meth:`measure` does one item of this work (a step of the replay, or a pair) and
    :meth:`summary` takes the medians. :func:`bench` measures the items while the rounds run
    (the whole replay in every round, or a share of the pairs), a few at a time in turns with
    the closed loops (:func:`~lmpc_cvx.experiments.turns.run_in_turns`), so that a bare call and the
    closed-loop steps it is compared with are timed in the same spells of the machine.

    Parameters
    ----------
    ctrl : LMPC
        The controller of the run (its backend's name and options are reused).
    result : SimulationResult
        The run.
    samples : int
        How many steps' QPs a cvxpy backend's probe solves again (a native one replays them all).
    repeats : int
        How many times each of those is solved.
    """

    def __init__(
        self, ctrl: LMPC, result: SimulationResult, *, samples: int = SOLVER_SAMPLES, repeats: int = SOLVER_REPEATS
    ) -> None:
        from ..control.lmpc import make_backend

        steps = result.steps
        self.repeats = repeats
        #: whether the whole QP sequence is replayed (native backends) rather than sampled pairs
        self.replayed = not _is_cvxpy(ctrl.backend)

        def problem(k: int) -> tuple[Any, Any] | None:
            """Step k's (QP, warm start); None for a step that solved none (a diverged warm start, a non-finite QP)."""
            t, x = float(result.t[k]), result.x[k]
            ref = ctrl.reference(t)
            contraction, h_sat = ctrl.contraction_at(x, t, ref)
            try:
                lin = ctrl.linearize(*ctrl.warm_start_trajectory(x, ref, None, h_sat), ref)
                return ctrl.build(x, lin, contraction), ctrl.builder.initial_point(lin)
            except (ArithmeticError, InvalidArgumentError):  # the closed loop fell back before solving
                return None

        #: the replay's (QP, warm start) of every step that solved one, in order (native backends)
        self.sequence: list[tuple[Any, Any]] = []
        #: the cvxpy backends' (predecessor, sampled) pairs of (QP, warm start): each sampled
        #: step k >= 1 with its predecessor, QP k timed right after QP k - 1 (untimed)
        self.pairs: list[tuple[tuple[Any, Any], tuple[Any, Any]]] = []
        if steps >= 2 and self.replayed:
            self.sequence = [item for item in map(problem, range(steps)) if item is not None]
        elif steps >= 2:
            picks = np.unique(np.linspace(1, max(steps - 1, 1), min(samples, max(steps - 1, 0))).astype(int))
            for k in picks:
                before, sampled = problem(int(k) - 1), problem(int(k))
                if before is not None and sampled is not None:
                    self.pairs.append((before, sampled))
        self.form = ctrl.form
        self.key = "cvxpy_floor" if _is_cvxpy(ctrl.backend) else "bare"
        self.timed: dict[str, list[float]] = {"backend_solve": [], self.key: []}
        #: the rounds (1-based) in which items were measured; 0 for a measurement after the runs
        self.rounds: list[int] = []
        shape = self.sequence[0][0] if self.sequence else self.pairs[0][1][0] if self.pairs else None
        self._size = (0, 0) if shape is None else (shape.n, shape.m)
        if self.sequence or self.pairs:
            # the bench builds its controllers with the backends' defaults
            self._fresh: Any = make_backend(str(ctrl.backend), None)
            self._other: Any = make_backend(str(ctrl.backend), None)  # the bare solver (or the floor's backend)
        #: the replay's bare calls of the current run of QPs of one structure (None: no bare call), from its first step
        self._bare: list[Callable[[], Any] | None] = []
        self._bare_from = 0

    @property
    def items(self) -> int:
        """int: The items :meth:`measure` takes: the replay's steps, or the pairs."""
        return len(self.sequence) if self.replayed else len(self.pairs)

    def measure(self, j: int, round_number: int = 0) -> None:
        """Item ``j``: step ``j`` of the replay (steps in order from 0 in each round), or pair ``j``.

        Parameters
        ----------
        j : int
            The step of the replay (native backends; step 0 starts a new replay and is not
            timed), or the index of the pair in :attr:`pairs` (cvxpy backends).
        round_number : int
            The round (1-based) running while it is timed, 0 after the runs (recorded).
        """
        with contextlib.redirect_stdout(io.StringIO()):  # a bare call may print (OSQP's polishing note)
            timed = self._replay(j) if self.replayed else self._pair(j)
        if timed and round_number not in self.rounds:
            self.rounds.append(round_number)

    def _replay(self, k: int) -> bool:
        """Step ``k`` of the replay on the backend and the bare solver, alternately; whether it was timed."""
        try:
            return self._replay_step(k)
        finally:
            if k == len(self.sequence) - 1:
                self._bare = []  # the replay is over: free its copies of the data

    def _replay_step(self, k: int) -> bool:
        import solvers.errors

        qp, ws = self.sequence[k]
        if k == 0:  # a new replay: both solvers start as the closed loop's did
            self._fresh.reset()
            self._bare, self._bare_from = [], 0
        i = k - self._bare_from
        if not 0 <= i < len(self._bare):
            # the bare calls of the QPs from k on that share k's structure, on a native solver set
            # up for QP k (as the backend sets a new one up when the structure changes)
            run = [qp]
            for later, _ in self.sequence[k + 1 :]:
                if later.structure != qp.structure or later.has_bounds != qp.has_bounds:
                    break
                run.append(later)
            calls: list[Callable[[], Any] | None]
            try:
                calls = list(self._other.bare_calls(run, [w for _, w in self.sequence[k : k + len(run)]]))
            except (AttributeError, NotImplementedError, solvers.errors.SolverError):
                calls = [None] * len(run)  # a backend without a bare native call, or a setup that failed
            self._bare, self._bare_from, i = calls, k, 0
            if k > 0:  # a structure change: both set a new solver up, untimed
                if calls[0] is not None:
                    calls[0]()
                self._fresh.solve(qp, warm_start=ws)
                return False
        backend, bare = _solving(self._fresh, qp, ws), self._bare[i]
        if k == 0:  # the first step sets the backend up (the bare solver was, by bare_calls)
            backend()
            if bare is not None:
                bare()
            return False
        if bare is None:
            self.timed["backend_solve"].append(_timed(backend))
        elif k % 2:  # neither always runs first
            self.timed["backend_solve"].append(_timed(backend))
            self.timed[self.key].append(_timed(bare))
        else:
            self.timed[self.key].append(_timed(bare))
            self.timed["backend_solve"].append(_timed(backend))
        return True

    def _pair(self, j: int) -> bool:
        """Pair ``j`` on the backend and on the cvxpy floor, alternately; True (it was timed)."""
        import solvers.cvxpy_

        before, (qp, ws) = self.pairs[j]
        solve_before, solve = _solving(self._fresh, *before), _solving(self._fresh, qp, ws)
        self.timed["backend_solve"].append(_median_time_after(solve_before, solve, self.repeats))
        first, second = solvers.cvxpy_.floor_calls(self._other, [before[0], qp], [before[1], ws])
        self.timed[self.key].append(_median_time_after(first, second, self.repeats))
        return True

    def summary(self) -> dict[str, Any]:
        """The timings measured so far.

        Returns
        -------
        dict
            ``{"samples", "replayed", "form", "n", "m", "backend_solve", "bare", "cvxpy_floor",
            "rounds"}``: the medians of one call in seconds (``None`` where it does not apply)
            over the ``samples`` QPs timed (steps of the replays, or pairs), in the ``rounds``
            listed (1-based; ``[0]``: after the runs).
        """
        out: dict[str, Any] = {
            "samples": len(self.timed["backend_solve"]),
            "replayed": self.replayed,
            "form": self.form,
            "n": self._size[0],
            "m": self._size[1],
            "backend_solve": None,
            "bare": None,
            "cvxpy_floor": None,
            "rounds": sorted(self.rounds),
        }
        for name, values in self.timed.items():
            out[name] = float(np.median(values)) if values else None
        return out


def solver_calls(
    ctrl: LMPC, result: SimulationResult, *, samples: int = SOLVER_SAMPLES, repeats: int = SOLVER_REPEATS
) -> dict[str, Any]:
    """The solver-call timings of one LMPC run, measured after it (:class:`SolverProbe`: one replay, or every pair).

    Parameters
    ----------
    ctrl : LMPC
        The controller of the run (its backend's name and options are reused).
    result : SimulationResult
        The run.
    samples, repeats : int
        As :class:`SolverProbe`.

    Returns
    -------
    dict
        :meth:`SolverProbe.summary`.
    """
    probe = SolverProbe(ctrl, result, samples=samples, repeats=repeats)
    for j in range(probe.items):
        probe.measure(j)
    return probe.summary()


def _solving(backend: Any, qp: Any, ws: Any) -> Callable[[], Any]:
    return lambda: backend.solve(qp, warm_start=ws)


def _timed(fn: Callable[[], Any]) -> float:
    """The wall time of one call of ``fn``."""
    tic = time.perf_counter()
    fn()
    return time.perf_counter() - tic


def _median_time_after(before: Callable[[], Any], fn: Callable[[], Any], repeats: int) -> float:
    """The median wall time of ``fn()`` over ``repeats`` calls, each right after an untimed ``before()``."""
    before()
    fn()
    times = np.empty(repeats)
    for i in range(repeats):
        before()
        tic = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - tic
    return float(np.median(times))
