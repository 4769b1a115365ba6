"""Side-by-side benchmark: backstepping, the LMPC on every backend, the nonlinear reference.

All contenders run the same closed loop in one process, one after the other, on one or more
scenarios; each step's controller time comes from its :class:`~lmpc_cvx.controller.StepRecord`.
The report gives per-step time in the steady state (median, p95, max over every step after the
first) and the first step's time apart (it includes JIT compilation or the loading of the
compiled cache, and the solvers' first setup), the median of each phase, solver iterations,
fallbacks and the MSE, with ratios to the IPOPT reference and to the backstepping step, and the
peak resident memory of the process.

For every LMPC backend the QPs of a preliminary run (the closed loop is deterministic: they are
the QPs of every round) are rebuilt and solved again (:class:`SolverProbe`): for a native
backend the whole sequence in order, by the backend (``backend.solve``) and by the bare native
solver (:meth:`solvers.BackendBase.bare_calls`: the native update and solve alone), so that
each starts every QP from the state the closed loop started it from; for a cvxpy backend a
sample of the steps, each right after the QP of the step before it, by the backend and by the
smallest cvxpy problem of the same size (:func:`solvers.cvxpy_.floor_calls`, the cost of
cvxpy's own parameter handling). They
are timed during the rounds, a few QPs per turn in turns with the closed loops, so that a
machine whose speed drifts by the second (the 2-core machines this was measured on alternate
between spells about 1.8x apart) slows the bare calls and the closed-loop steps they are compared
with alike. The targets compare the closed-loop
step and solve phase with these. The JSON layout is :data:`BENCH_SCHEMA`;
:mod:`lmpc_cvx.benchtable` prints it.
"""

from __future__ import annotations

import contextlib
import io
import os
import platform
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ._validation import as_count
from .errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError
from .factory import _with_scenario_options, make_controller, run_scenario
from .lmpc import LMPC
from .scenarios import scenario
from .sim import MAX_STEPS, SimulationResult
from .turns import run_in_turns

BENCH_SCHEMA = "lmpc-cvx/bench/7"
#: the schemas whose files ``lmpc-cvx bench-table`` reads (bench/4 added the rounds; bench/5 times
#: each sampled QP right after its predecessor, the layout unchanged; bench/6 times them during
#: the rounds and adds ``solver_calls.rounds``; bench/7 replays a native backend's whole QP
#: sequence and adds ``solver_calls.replayed``)
READABLE_SCHEMAS = ("lmpc-cvx/bench/3", "lmpc-cvx/bench/4", "lmpc-cvx/bench/5", "lmpc-cvx/bench/6", BENCH_SCHEMA)

#: the speed and accuracy targets, as ratios measured in one run
TARGET_NATIVE_VS_IPOPT = 30.0
TARGET_NATIVE_VS_BACKSTEPPING = 10.0
TARGET_STEP_VS_BARE = 3.0
TARGET_SOLVE_VS_BARE = 2.0
TARGET_CVXPY_VS_FLOOR = 1.3
TARGET_CVXPY_VS_IPOPT = 2.0
TARGET_MSE_VS_NMPC = 1.05
#: the scenarios of ``lmpc-cvx bench --scenario all``: both paper cases and the presets' vehicles
SUITE = ("paper-case1-disturbed", "paper-case2-disturbed", "bluerov2-sine-disturbed", "supply-vessel-sine-disturbed")
#: how many of a run's steps have their QP solved again for a cvxpy backend's solver-call timings
#: (a native backend's are a replay of every step)
SOLVER_SAMPLES = 20
#: how many times each of those QPs is solved for them
SOLVER_REPEATS = 25
#: how many runs of every contender a scenario gets (their step times pooled)
ROUNDS = 3
#: the contenders of a round advance together, this many steps each in turn (lmpc_cvx.turns),
#: so that a slow spell of a shared machine falls on all of them rather than on one
TURN_STEPS = 50


def check_backends(names: Sequence[str]) -> list[str]:
    """Check that every name is a known and installed QP backend, before any run.

    Parameters
    ----------
    names : sequence of str
        Backend names (see :func:`solvers.all_backends`).

    Returns
    -------
    list of str
        The names, in order.

    Raises
    ------
    InvalidArgumentError
        If ``names`` is a string, is empty or holds an empty or non-string name.
    UnknownBackendError
        If a name is not a known backend; the message lists the known ones.
    BackendUnavailableError
        If a backend's package is not installed; the message names the pip extra.
    """
    import solvers

    if isinstance(names, str):
        raise InvalidArgumentError(f"backends must be a sequence of names, not the string {names!r}")
    out = list(names)
    if not out:
        raise InvalidArgumentError("backends must name at least one backend, got none")
    known = solvers.all_backends()
    available = set(solvers.available_backends())
    for name in out:
        if not isinstance(name, str) or not name.strip():
            raise InvalidArgumentError(f"backends: invalid backend name {name!r}")
        if name not in known:
            raise UnknownBackendError(f"unknown backend {name!r}; known backends: {', '.join(known)}")
        if name not in available:
            try:
                solvers.get_backend(name)
            except ImportError as exc:
                raise BackendUnavailableError(str(exc)) from None
    return out


def check_steps(steps: int | None) -> int | None:
    """``steps`` checked: ``None`` (the scenario's) or an integer from 1 to :data:`~lmpc_cvx.sim.loop.MAX_STEPS`.

    Parameters
    ----------
    steps : int or None
        The number of steps.

    Returns
    -------
    int or None
        ``steps``.

    Raises
    ------
    InvalidArgumentError
        If ``steps`` is anything else.
    """
    if steps is None:
        return None
    n = as_count("steps", steps, minimum=1)
    if n > MAX_STEPS:
        raise InvalidArgumentError(f"steps must be an integer from 1 to {MAX_STEPS}, got {n}")
    return n


def check_nmpc_available() -> None:
    """Raise before any run if the nonlinear reference cannot be built (CasADi missing).

    Raises
    ------
    BackendUnavailableError
        If CasADi is not installed; the message names the pip extra.
    """
    import importlib.util

    if importlib.util.find_spec("casadi") is None:
        raise BackendUnavailableError(
            "the nonlinear MPC reference needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]' (or leave it out)"
        )


def _percentiles(values: np.ndarray) -> dict[str, float]:
    """Steady-state statistics (every step after the first) and the first step apart."""
    nan = float("nan")
    first = float(values[0]) if values.size else nan
    steady = values[1:] if values.size > 1 else values
    if steady.size == 0:
        return {"median": nan, "p95": nan, "max": nan, "first": first}
    return {
        "median": float(np.median(steady)),
        "p95": float(np.percentile(steady, 95)),
        "max": float(np.max(steady)),
        "first": first,
    }


def peak_rss_mb() -> float:
    """The peak resident memory of this process so far [MB] (``getrusage``; NaN where unavailable).

    Returns
    -------
    float
        Megabytes (10^6 bytes).
    """
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return float("nan")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak * (1.0 if sys.platform == "darwin" else 1024.0) / 1e6


def summarize(
    result: SimulationResult,
    *,
    label: str | None = None,
    method: str | None = None,
    repeats: Sequence[SimulationResult] = (),
) -> dict[str, Any]:
    """One contender's entry of the benchmark JSON.

    Parameters
    ----------
    result : SimulationResult
        The contender's run.
    label : str or None
        The entry's controller name (default: the result's).
    method : str or None
        The NLP method of the nonlinear reference.
    repeats : sequence of SimulationResult
        Further runs of the same contender (the later rounds): their steps after the first
        join the step-time and phase statistics; the rest is the first run's.

    Returns
    -------
    dict
        Step times, phases, iterations, fallbacks, MSE.
    """
    records = result.records
    timed = list(records) + [r for run in repeats for r in run.records[1:]]
    phases: dict[str, float] = {}
    for key in records[0].phases_s if records else ():
        phases[key] = float(np.median([r.phases_s.get(key, 0.0) for r in timed]))
    times = np.array([r.time_s for r in timed])
    iterations: list[float] = []
    for r in records:
        value = None if r.solver is None else r.solver.iterations
        if value is not None:
            iterations.append(float(value))
    return {
        "controller": result.controller if label is None else label,
        "backend": result.backend,
        "method": method,
        "steps": result.steps,
        "step_time_s": _percentiles(times),
        "rounds": 1 + len(repeats),
        "phases_s": phases,
        "iterations": {"median": float(np.median(iterations)), "max": int(np.max(iterations))} if iterations else None,
        "fallbacks": int(sum(result.fallbacks.values())),
        "fallback_reasons": result.fallbacks,
        "mse": dict(result.mse),
        "max_abs_thrust": result.max_abs_thrust,
    }


def _is_cvxpy(name: str | None) -> bool:
    return bool(name) and str(name).startswith("cvxpy-")


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    """The median wall time of ``fn()`` over ``repeats`` calls, after one untimed call."""
    fn()
    times = np.empty(repeats)
    for i in range(repeats):
        tic = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - tic
    return float(np.median(times))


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
    the closed loops (:func:`~lmpc_cvx.turns.run_in_turns`), so that a bare call and the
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
        from .lmpc import make_backend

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


def _cpu_model() -> str:
    """The processor's name (``model name`` of /proc/cpuinfo on Linux), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _target(scenario_name: str, target: str, ratio: float, op: str, bound: float) -> dict[str, Any]:
    met = ratio >= bound if op == ">=" else ratio <= bound
    return {"scenario": scenario_name, "target": target, "ratio": ratio, "required": f"{op} {bound:g}", "met": met}


def evaluate_targets(entries: list[dict[str, Any]], scenario_name: str = "") -> list[dict[str, Any]]:
    """The speed and accuracy targets, evaluated on the measured ratios of one scenario.

    Parameters
    ----------
    entries : list of dict
        The entries of :func:`summarize` (with ``solver_calls`` for the LMPC entries).
    scenario_name : str
        The scenario, recorded with each target.

    Returns
    -------
    list of dict
        One ``{"scenario", "target", "ratio", "required", "met"}`` per target.
    """
    by_key = {(e["controller"], e["backend"]): e for e in entries}
    ipopt = by_key.get(("nmpc", None))
    bs = by_key.get(("backstepping", None))
    lmpcs = [e for e in entries if e["controller"] == "lmpc"]
    natives = [e for e in lmpcs if not _is_cvxpy(e["backend"])]
    targets: list[dict[str, Any]] = []
    sc = scenario_name

    def median(e: dict[str, Any]) -> float:
        return float(e["step_time_s"]["median"])

    def solve_phase(e: dict[str, Any]) -> float:
        return float(e["phases_s"].get("solve", 0.0))

    if natives:
        fastest = min(natives, key=median)
        name = fastest["backend"]
        if ipopt is not None:
            targets.append(
                _target(
                    sc,
                    f"fastest native LMPC ({name}) vs IPOPT step",
                    median(ipopt) / median(fastest),
                    ">=",
                    TARGET_NATIVE_VS_IPOPT,
                )
            )
        if bs is not None:
            ratio = median(fastest) / median(bs)
            targets.append(
                _target(
                    sc, f"fastest native LMPC ({name}) vs backstepping step", ratio, "<=", TARGET_NATIVE_VS_BACKSTEPPING
                )
            )
    for e in natives:
        bare = (e.get("solver_calls") or {}).get("bare")
        if bare:
            targets.append(
                _target(
                    sc, f"LMPC {e['backend']} step vs bare solver call", median(e) / bare, "<=", TARGET_STEP_VS_BARE
                )
            )
            targets.append(
                _target(
                    sc,
                    f"LMPC {e['backend']} solve phase vs bare solver call",
                    solve_phase(e) / bare,
                    "<=",
                    TARGET_SOLVE_VS_BARE,
                )
            )
    for e in lmpcs:
        if not _is_cvxpy(e["backend"]):
            continue
        floor = (e.get("solver_calls") or {}).get("cvxpy_floor")
        native = by_key.get(("lmpc", str(e["backend"]).removeprefix("cvxpy-")))
        if native is None and natives:
            native = min(natives, key=median)
        if floor and native is not None:
            rest = median(native) - solve_phase(native)
            ratio = median(e) / (floor + rest)
            targets.append(
                _target(
                    sc,
                    f"LMPC {e['backend']} step vs cvxpy floor + native non-solve",
                    ratio,
                    "<=",
                    TARGET_CVXPY_VS_FLOOR,
                )
            )
        if ipopt is not None:
            targets.append(
                _target(
                    sc, f"LMPC {e['backend']} vs IPOPT step", median(ipopt) / median(e), ">=", TARGET_CVXPY_VS_IPOPT
                )
            )
    if ipopt is not None:
        for e in lmpcs:
            worst = max(e["mse"][a] / ipopt["mse"][a] for a in ("x", "y", "psi"))
            targets.append(
                _target(
                    sc, f"LMPC {e['backend']} MSE vs nonlinear reference (worst axis)", worst, "<=", TARGET_MSE_VS_NMPC
                )
            )
    return targets


def check_scenarios(names: str | Sequence[str]) -> list[str]:
    """The scenarios of a benchmark: a name, ``"all"`` (:data:`SUITE`) or a sequence of names.

    Parameters
    ----------
    names : str or sequence of str
        A scenario name, ``"all"``, or names.

    Returns
    -------
    list of str
        The names, each a known scenario.

    Raises
    ------
    UnknownNameError
        For an unknown scenario.
    InvalidArgumentError
        For an empty list.
    """
    out = list(SUITE) if names == "all" else [names] if isinstance(names, str) else list(names)
    if not out:
        raise InvalidArgumentError("the benchmark needs at least one scenario, got none")
    for name in out:
        scenario(name)  # raises for an unknown one
    return out


def bench(
    scenario_name: str | Sequence[str] = "paper-case1-disturbed",
    *,
    backends: Sequence[str] | None = None,
    nmpc: bool = True,
    sqp: bool = True,
    steps: int | None = None,
    solver_samples: int = SOLVER_SAMPLES,
    rounds: int = ROUNDS,
    progress: Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None] | None = None,
) -> dict[str, Any]:
    """Run the contenders on one or more scenarios and return the benchmark object.

    Every argument is checked before the first run.

    Parameters
    ----------
    scenario_name : str or sequence of str
        A scenario (see :func:`~lmpc_cvx.scenarios.scenario_names`), ``"all"`` for :data:`SUITE`,
        or a sequence of names.
    backends : sequence of str or None
        The LMPC's QP backends (default: every installed one); see :func:`check_backends`.
    nmpc : bool
        Include the nonlinear reference (IPOPT).
    sqp : bool
        With ``nmpc``, include CasADi's sqpmethod too.
    steps : int or None
        Number of steps (default: each scenario's).
    solver_samples : int
        How many steps' QPs the probe of a cvxpy backend solves again per LMPC run (a native
        backend's replays every step); 0: no solver calls timed.
    rounds : int
        How many times every contender runs each scenario, the contenders taking turns (round
        ``r`` runs all of them before round ``r + 1``); the step times of all rounds are
        pooled (each run's first step apart), the rest comes from the first round; the solver
        calls are timed during the rounds, a share in each.
    progress : callable or None
        ``(description, total) -> iterator wrapper or None``, for progress bars.

    Returns
    -------
    dict
        The object of schema :data:`BENCH_SCHEMA`.
    """
    import solvers

    names_sc = check_scenarios(scenario_name)
    steps = check_steps(steps)
    samples = as_count("solver_samples", solver_samples, minimum=0)
    rounds = as_count("rounds", rounds, minimum=1)
    names = list(solvers.available_backends()) if backends is None else check_backends(backends)
    if nmpc:
        check_nmpc_available()
    runs = [_bench_scenario(name, names, nmpc, sqp, steps, samples, rounds, progress) for name in names_sc]
    return {
        "schema": BENCH_SCHEMA,
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "processor": _cpu_model(),
            "cpus": os.cpu_count(),
            "versions": {k: v for k, v in solvers.backend_versions().items() if v},
        },
        "rounds": rounds,
        "scenarios": runs,
        "targets": [t for run in runs for t in run["targets"]],
        "peak_rss_mb": peak_rss_mb(),
    }


def _bench_scenario(
    name: str,
    backends: list[str],
    nmpc: bool,
    sqp: bool,
    steps: int | None,
    samples: int,
    rounds: int,
    progress: Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None] | None,
) -> dict[str, Any]:
    """One scenario's entries and targets (``rounds`` runs of every contender, in turns)."""
    sc = scenario(name)
    n = sc.steps if steps is None else steps
    contenders: list[tuple[str, str | None, dict[str, Any]]] = [("backstepping", None, {})]
    contenders += [("lmpc", b, {"backend": b}) for b in backends]
    if nmpc:
        contenders.append(("nmpc", "ipopt", {"method": "ipopt"}))
        if sqp:
            contenders.append(("nmpc", "sqpmethod", {"method": "sqpmethod"}))
    results: list[list[SimulationResult]] = [[] for _ in contenders]
    first_controllers: list[Any] = []
    #: per LMPC contender (by index), the probe of its solver calls, on the QPs of a preliminary run
    probes: dict[int, SolverProbe] = {}
    if samples:
        lmpcs = [i for i, (controller, _, _) in enumerate(contenders) if controller == "lmpc"]
        bar = progress(f"{sc.name} (the QPs of the solver calls)", n * len(lmpcs)) if progress and lmpcs else None
        pending = iter(bar(range(n * len(lmpcs)))) if bar is not None else None

        def ticking(steps: Iterable[int]) -> Iterable[int]:
            for k in steps:
                if pending is not None:
                    next(pending, None)
                yield k

        for i in lmpcs:
            controller, _, options = contenders[i]
            first: Any = make_controller(
                controller, sc.model, sc.trajectory, **_with_scenario_options(sc, controller, options)
            )
            # the closed loop is deterministic: this run's QPs are those of every round
            probes[i] = SolverProbe(first, run_scenario(sc, first, steps=n, progress=ticking), samples=samples)
            _close(first)
        if pending is not None:
            for _ in pending:  # close the bar
                pass
    for r in range(rounds):
        controllers = [
            make_controller(controller, sc.model, sc.trajectory, **_with_scenario_options(sc, controller, options))
            for controller, _, options in contenders
        ]
        # the probes time their QPs in turns with the loops: the whole replay, or a share of the pairs, every round
        shares = {i: list(range(p.items)) if p.replayed else _share(p.items, r, rounds) for i, p in probes.items()}
        total = n * len(contenders) + sum(len(js) for js in shares.values())
        bar = progress(f"{sc.name} (round {r + 1} of {rounds})", total) if progress else None
        ticks = iter(bar(range(total))) if bar is not None else None

        def loop(ctrl: Any) -> Callable[[Callable[[Iterable[int]], Iterable[int]]], SimulationResult]:
            return lambda wrap: run_scenario(sc, ctrl, steps=n, progress=wrap)

        def probing(
            probe: SolverProbe, js: list[int], number: int
        ) -> Callable[[Callable[[Iterable[int]], Iterable[int]]], None]:
            def measured(wrap: Callable[[Iterable[int]], Iterable[int]]) -> None:
                for j in wrap(js):
                    probe.measure(j, number)

            return measured

        turns = -(-n // TURN_STEPS)  # the turns of a loop in this round
        loops: list[Any] = []
        chunks: list[int] = []
        places: list[int] = []  # the contender of each loop (-1: a probe)
        for i in _turn_order(contenders):
            loops.append(loop(controllers[i]))
            chunks.append(TURN_STEPS)
            places.append(i)
            if i in shares:  # its solver calls right after it, in every turn
                loops.append(probing(probes[i], shares[i], r + 1))
                chunks.append(max(1, -(-len(shares[i]) // turns)))  # spread over the round's turns
                places.append(-1)
        # the contenders advance together, TURN_STEPS steps each in turn (lmpc_cvx.turns)
        tick = None if ticks is None else (lambda: next(ticks, None))  # noqa: B023 - used within the round
        for i, run in zip(places, run_in_turns(loops, chunks, tick)):
            if i >= 0:
                results[i].append(run)
        if ticks is not None:
            for _ in ticks:  # close the bar
                pass
        if r == 0:
            first_controllers = controllers
        else:
            for ctrl in controllers:
                _close(ctrl)
    entries: list[dict[str, Any]] = []
    for i, ((controller, tag, _), runs, ctrl) in enumerate(zip(contenders, results, first_controllers)):
        label = "nmpc-sqp" if controller == "nmpc" and tag == "sqpmethod" else controller
        entry = summarize(runs[0], label=label, method=tag if controller == "nmpc" else None, repeats=runs[1:])
        if i in probes:
            entry["solver_calls"] = probes[i].summary()
        _close(ctrl)
        entries.append(entry)
    ipopt = next((e for e in entries if e["controller"] == "nmpc"), None)
    bs = entries[0]
    for e in entries:
        med = e["step_time_s"]["median"]
        e["speedup_vs_nmpc"] = ipopt["step_time_s"]["median"] / med if ipopt else None
        e["ratio_to_backstepping"] = med / bs["step_time_s"]["median"]
    return {"scenario": sc.name, "steps": n, "controllers": entries, "targets": evaluate_targets(entries, sc.name)}


def _turn_order(contenders: Sequence[tuple[str, str | None, dict[str, Any]]]) -> list[int]:
    """The order in which the contenders take their turns: the backstepping, the NMPC, then the LMPCs.

    Each turn's ratio compares loops that ran close in time: the backstepping, the IPOPT NMPC and
    the LMPCs (the fastest first, as listed) are adjacent, and each LMPC's solver calls follow it
    (:func:`bench`), so that a spell of the machine between them is short.
    """
    first = [i for i, (controller, _, _) in enumerate(contenders) if controller != "lmpc"]
    return first + [i for i, (controller, _, _) in enumerate(contenders) if controller == "lmpc"]


def _share(pairs: int, r: int, rounds: int) -> list[int]:
    """The pairs a probe measures in round ``r`` (0-based): every ``rounds``-th from the ``r``-th."""
    return list(range(r, pairs, rounds))


def _close(ctrl: Any) -> None:
    close = getattr(ctrl, "close", None)
    if callable(close):
        close()
