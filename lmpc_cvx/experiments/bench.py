"""Side-by-side benchmark: backstepping, the LMPC on every backend, the nonlinear reference.

All contenders run the same closed loop in one process, one after the other, on one or more
scenarios; each step's controller time comes from its :class:`~lmpc_cvx.StepRecord`.
The report gives per-step time in the steady state (median, mean, p95, p99, max over every step after the
first) and the first step's time apart (it includes JIT compilation or the loading of the
compiled cache, and the solvers' first setup), the median of each phase, solver iterations,
fallbacks and the MSE, with ratios to the IPOPT reference and to the backstepping step, and the
peak resident memory of the process. With ``horizons`` every contender runs each scenario at
each of them (one entry per scenario and horizon, the horizons one after the other, the
contenders of a horizon in turns), and with ``forms`` each LMPC backend in each QP form it takes
(by default the form ``form="auto"`` gives it, :mod:`lmpc_cvx.control.route`);
:mod:`~lmpc_cvx.experiments.benchplot` draws the step time against N.

For every LMPC backend the QPs of a preliminary run (the closed loop is deterministic: they are
the QPs of every round) are rebuilt and solved again (:class:`~lmpc_cvx.experiments.probe.SolverProbe`): for a native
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
:mod:`lmpc_cvx.experiments.benchtable` prints it. The
measurements are :mod:`~lmpc_cvx.experiments.summary` and :mod:`~lmpc_cvx.experiments.probe`,
the targets :mod:`~lmpc_cvx.experiments.targets`.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from .._validation import as_count
from ..errors import InvalidArgumentError
from ..factory import _with_scenario_options, make_controller, run_scenario
from ..scenarios import Scenario, scenario
from ..sim import SimulationResult
from .checks import check_backends, check_methods, check_nmpc_available, check_steps, default_methods
from .probe import SOLVER_SAMPLES, SolverProbe
from .summary import _cpu_model, fastest_nmpc, ipopt_entry, peak_rss_mb, summarize
from .targets import evaluate_targets, horizon_targets
from .turns import run_in_turns

BENCH_SCHEMA = "lmpc-cvx/bench/10"
#: the schemas whose files ``lmpc-cvx bench-table`` reads (bench/4 added the rounds; bench/5 times
#: each sampled QP right after its predecessor, the layout unchanged; bench/6 times them during
#: the rounds and adds ``solver_calls.rounds``; bench/7 replays a native backend's whole QP
#: sequence and adds ``solver_calls.replayed``; bench/8 adds the LMPC's SQP, ``lmpc-sqp``, and
#: ``subproblems`` to every entry with a solver; bench/9 runs every scenario at each of several
#: horizons: ``horizons`` at the top, ``horizon`` in every scenario entry and target, ``form`` in
#: every contender's entry; bench/10 adds ``mean`` and ``p99`` to every ``step_time_s``)
READABLE_SCHEMAS = (
    "lmpc-cvx/bench/3",
    "lmpc-cvx/bench/4",
    "lmpc-cvx/bench/5",
    "lmpc-cvx/bench/6",
    "lmpc-cvx/bench/7",
    "lmpc-cvx/bench/8",
    "lmpc-cvx/bench/9",
    BENCH_SCHEMA,
)
#: the scenarios of ``lmpc-cvx bench --scenario all``: both paper cases and the presets' vehicles
#: the SQP iterations of the LMPC's SQP contender (``lmpc-sqp``)
SQP_ITERATIONS = 10
SUITE = ("paper-case1-disturbed", "paper-case2-disturbed", "bluerov2-sine-disturbed", "supply-vessel-sine-disturbed")
#: how many runs of every contender a scenario gets (their step times pooled)
ROUNDS = 3
#: the most rounds a benchmark takes (each round runs every contender on every scenario)
MAX_ROUNDS = 100
#: the contenders of a round advance together, this many steps each in turn (lmpc_cvx.experiments.turns),
#: so that a slow spell of a shared machine falls on all of them rather than on one
TURN_STEPS = 50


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
    methods: Sequence[str] | None = None,
    steps: int | None = None,
    solver_samples: int = SOLVER_SAMPLES,
    rounds: int = ROUNDS,
    horizons: Sequence[int] | None = None,
    forms: Sequence[str] | None = None,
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
        Include the nonlinear reference, one contender per method of ``methods``.
    sqp : bool
        With ``nmpc``, include CasADi's sqpmethod too, and the LMPC's own SQP
        (``lmpc-sqp``: the first backend, ``max_iterations`` = :data:`SQP_ITERATIONS`).
    methods : sequence of str or None
        The NMPC's NLP methods, each a contender (``"controller": "nmpc"`` with its ``"method"``;
        sqpmethod's is ``nmpc-sqp``); default :func:`~lmpc_cvx.experiments.checks.default_methods`,
        IPOPT and fatrop. The ratios to IPOPT need ``"ipopt"`` among them.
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
    horizons : sequence of int or None
        The horizons ``N`` at which every contender runs each scenario (one entry of
        ``scenarios`` per scenario and horizon, the horizons one after the other); ``None``:
        each scenario's own (:attr:`~lmpc_cvx.scenarios.Scenario.horizon`).
    forms : sequence of str or None
        The LMPC's QP forms, ``"condensed"`` and/or ``"sparse"``: every backend in each form it
        takes (a dense-only backend, DAQP or ProxQP, in the condensed one only); ``None``: each
        backend in the form ``form="auto"`` gives it at the horizon (:mod:`lmpc_cvx.control.route`).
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
    if rounds > MAX_ROUNDS:
        raise InvalidArgumentError(f"rounds must be an integer from 1 to {MAX_ROUNDS}, got {rounds}")
    names = list(solvers.available_backends()) if backends is None else check_backends(backends)
    hs = check_horizons(horizons)
    fs = check_forms(forms)
    nlp = (check_methods(methods) if methods is not None else default_methods()) if nmpc else []
    if nmpc:
        check_nmpc_available(nlp + (["sqpmethod"] if sqp else []))
    runs = []
    for name in names_sc:
        sc = scenario(name)
        for h in [sc.horizon] if hs is None else hs:
            contenders = _contenders(None if hs is None else h, names, fs, (nlp, sqp))
            runs.append(_bench_scenario(sc, h, contenders, steps, samples, rounds, progress))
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
        "horizons": hs,
        "forms": fs,
        "scenarios": runs,
        "targets": [t for run in runs for t in run["targets"]] + horizon_targets(runs),
        "peak_rss_mb": peak_rss_mb(),
    }


#: a maker of progress bars: ``(description, total) -> iterator wrapper or None``
Progress = Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None] | None
#: a contender: the controller's name, its backend or NLP method (None for backstepping), its options
Contender = tuple[str, str | None, dict[str, Any]]


def check_horizons(horizons: Sequence[int] | None) -> list[int] | None:
    """The horizons of a benchmark: ``None`` (each scenario's own) or distinct integers from 1 to the longest.

    Parameters
    ----------
    horizons : sequence of int or None
        The horizons ``N``.

    Returns
    -------
    list of int or None
        The horizons, in the order given.

    Raises
    ------
    InvalidArgumentError
        For a string, an empty sequence, a repeated horizon or one that is not an integer from 1
        to :data:`~lmpc_cvx.settings.MAX_HORIZON`.
    """
    from ..settings import MAX_HORIZON

    if horizons is None:
        return None
    if isinstance(horizons, str):
        raise InvalidArgumentError(f"horizons must be a sequence of integers, not the string {horizons!r}")
    out = list(horizons)
    if not out:
        raise InvalidArgumentError("horizons must name at least one horizon, got none")
    for h in out:
        if isinstance(h, bool) or not isinstance(h, int) or not 1 <= h <= MAX_HORIZON:
            raise InvalidArgumentError(f"horizons: each must be an integer from 1 to {MAX_HORIZON}, got {h!r}")
    repeated = sorted({h for h in out if out.count(h) > 1})
    if repeated:
        raise InvalidArgumentError(f"horizons: {repeated[0]} is given more than once in {out}")
    return out


def check_forms(forms: Sequence[str] | None) -> list[str] | None:
    """The LMPC's forms of a benchmark: ``None`` (``form="auto"``) or some of ``"condensed"``, ``"sparse"``.

    Parameters
    ----------
    forms : sequence of str or None
        The forms.

    Returns
    -------
    list of str or None
        The forms, in order, without repeats.

    Raises
    ------
    InvalidArgumentError
        For a string or an empty sequence.
    UnknownNameError
        For a name that is not a form.
    """
    from ..control.route import FORMS
    from ..settings import check_name

    if forms is None:
        return None
    if isinstance(forms, str):
        raise InvalidArgumentError(f"forms must be a sequence of names, not the string {forms!r}")
    out = list(dict.fromkeys(forms))
    if not out:
        raise InvalidArgumentError("forms must name at least one form, got none")
    for form in out:
        check_name("forms", form, FORMS)
    return out


def _contenders(
    given: int | None, backends: list[str], forms: list[str] | None, nlp: tuple[list[str], bool]
) -> list[Contender]:
    """The contenders at one horizon (``given``: the horizon to pass them, None for the scenario's).

    ``nlp`` is ``(methods, sqp)``: the NMPC's methods (none: no NMPC) and whether sqpmethod and
    the LMPC's own SQP join them. Each LMPC backend runs in each of ``forms`` it takes, or (None)
    in the form ``form="auto"`` gives it.
    """
    from ..control.route import is_dense_only

    n: dict[str, Any] = {} if given is None else {"horizon": given}
    methods, sqp = nlp
    contenders: list[Contender] = [("backstepping", None, {})]
    for b in backends:
        for f in [None] if forms is None else [f for f in forms if f == "condensed" or not is_dense_only(b)]:
            contenders.append(("lmpc", b, {"backend": b, **n, **({} if f is None else {"form": f})}))
    contenders += [("nmpc", m, {"method": m, **n}) for m in methods]
    if methods and sqp:
        if "sqpmethod" not in methods:
            contenders.append(("nmpc", "sqpmethod", {"method": "sqpmethod", **n}))
        if backends:  # the LMPC's own SQP on the first (fastest) backend, next to the NMPC's
            contenders.append(("lmpc", "sqp", {"backend": backends[0], "max_iterations": SQP_ITERATIONS, **n}))
    return contenders


def _bench_scenario(
    sc: Scenario,
    horizon: int,
    contenders: list[Contender],
    steps: int | None,
    samples: int,
    rounds: int,
    progress: Progress,
) -> dict[str, Any]:
    """One scenario's entries and targets at one horizon (``rounds`` runs of every contender, in turns)."""
    n = sc.steps if steps is None else steps
    results: list[list[SimulationResult]] = [[] for _ in contenders]
    first_controllers: list[Any] = []
    #: per LMPC contender (by index), the probe of its solver calls, on the QPs of a preliminary run
    where = f"{sc.name}, N = {horizon}"
    probes: dict[int, SolverProbe] = _probes((sc, where), n, contenders, samples, progress) if samples else {}
    for r in range(rounds):
        controllers = [
            make_controller(controller, sc.model, sc.trajectory, **_with_scenario_options(sc, controller, options))
            for controller, _, options in contenders
        ]
        for i, run in _round((sc, where), n, (r, rounds), contenders, controllers, probes, progress):
            results[i].append(run)
        if r == 0:
            first_controllers = controllers
        else:
            for ctrl in controllers:
                _close(ctrl)
    entries = _entries(contenders, results, first_controllers, probes)
    targets = evaluate_targets(entries, sc.name, horizon=horizon, own=horizon == sc.horizon, full=n == sc.steps)
    return {"scenario": sc.name, "horizon": horizon, "steps": n, "controllers": entries, "targets": targets}


def _probes(
    at: tuple[Scenario, str], n: int, contenders: list[Contender], samples: int, progress: Progress
) -> dict[int, SolverProbe]:
    """The probe of each LMPC contender's solver calls (by index), on the QPs of a preliminary run.

    ``at`` is the scenario and the name of the run in the progress bars.
    """
    sc, where = at
    probes: dict[int, SolverProbe] = {}
    lmpcs = [i for i, (controller, tag, _) in enumerate(contenders) if controller == "lmpc" and tag != "sqp"]
    bar = progress(f"{where} (the QPs of the solver calls)", n * len(lmpcs)) if progress and lmpcs else None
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
    return probes


def _round(
    at: tuple[Scenario, str],
    n: int,
    number: tuple[int, int],
    contenders: list[Contender],
    controllers: list[Any],
    probes: dict[int, SolverProbe],
    progress: Progress,
) -> list[tuple[int, SimulationResult]]:
    """Round ``r`` of ``rounds`` (``number``): each contender's run ``(contender, result)``, in turns with probes.

    ``at`` is the scenario and the name of the run in the progress bar.
    """
    sc, where = at
    r, rounds = number
    # the probes time their QPs in turns with the loops: the whole replay, or a share of the pairs, every round
    shares = {i: list(range(p.items)) if p.replayed else _share(p.items, r, rounds) for i, p in probes.items()}
    total = n * len(contenders) + sum(len(js) for js in shares.values())
    bar = progress(f"{where} (round {r + 1} of {rounds})", total) if progress else None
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
    # the contenders advance together, TURN_STEPS steps each in turn (lmpc_cvx.experiments.turns)
    tick = None if ticks is None else (lambda: next(ticks, None))
    runs = [(i, run) for i, run in zip(places, run_in_turns(loops, chunks, tick)) if i >= 0]
    if ticks is not None:
        for _ in ticks:  # close the bar
            pass
    return runs


def _entries(
    contenders: list[Contender],
    results: list[list[SimulationResult]],
    controllers: list[Any],
    probes: dict[int, SolverProbe],
) -> list[dict[str, Any]]:
    """Every contender's entry (its first round's controllers closed), with its ratios to the NMPC and the law."""
    entries: list[dict[str, Any]] = []
    for i, ((controller, tag, _), runs, ctrl) in enumerate(zip(contenders, results, controllers)):
        labels: dict[tuple[str, str | None], str] = {("nmpc", "sqpmethod"): "nmpc-sqp", ("lmpc", "sqp"): "lmpc-sqp"}
        label = labels.get((controller, tag), controller)
        form = getattr(ctrl, "form", None) if controller == "lmpc" else None
        entry = summarize(
            runs[0], label=label, method=tag if controller == "nmpc" else None, form=form, repeats=runs[1:]
        )
        if i in probes:
            entry["solver_calls"] = probes[i].summary()
        _close(ctrl)
        entries.append(entry)
    ipopt, fastest = ipopt_entry(entries), fastest_nmpc(entries)
    bs = entries[0]
    for e in entries:
        med = e["step_time_s"]["median"]
        e["speedup_vs_nmpc"] = ipopt["step_time_s"]["median"] / med if ipopt else None
        e["speedup_vs_fastest_nmpc"] = fastest["step_time_s"]["median"] / med if fastest else None
        e["ratio_to_backstepping"] = med / bs["step_time_s"]["median"]
    return entries


def _turn_order(contenders: Sequence[Contender]) -> list[int]:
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
