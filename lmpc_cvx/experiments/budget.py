"""How far a step runs past its time budget: the worst step of a short closed loop, per backend, N and budget.

:func:`budget_bound` runs the LMPC with ``time_budget`` on a scenario for a few steps and
records, for each backend (in its form), horizon and budget, the longest step
(``record.time_s``, the controller's time of the step, certification and fallback included),
its ratio to the budget, whether it is within ``1.5 budget + 1 ms`` (the bound the step
clock aims for, :mod:`lmpc_cvx.control.budget`) and how many steps were not, the same for
the CPU time of the steps' thread (a step over the bound in wall time but not in CPU time
was preempted by another process), how many steps fell back for the budget and
how long the construction took (with a budget it warms and measures the step's phases). The
times are wall times on the machine that runs it: a benchmark, not a test.

Run it as ``python -m lmpc_cvx.experiments.budget [--steps 10] [--backends daqp,osqp]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

#: The horizons, budgets [s] and backends measured by default.
HORIZONS = (5, 20, 50, 100, 150, 300)
BUDGETS = (0.001, 0.005, 0.020)
BACKENDS = ("daqp", "proxqp", "osqp", "piqp", "clarabel", "highs", "hpipm", "cvxpy-osqp", "cvxpy-daqp")
#: The form each backend is measured in (the condensed form unless named here); ``"osqp/sparse"``
#: in a backend list measures a backend in the other form.
FORMS = {"hpipm": "sparse"}
#: The bound on a step: ``BOUND_FACTOR * budget + BOUND_SLACK`` [s].
BOUND_FACTOR, BOUND_SLACK = 1.5, 0.001


@dataclass(frozen=True)
class BudgetRow:
    """One backend, form, horizon and budget: the worst step against the bound.

    Parameters
    ----------
    backend, form : str
        The backend and the QP's form.
    horizon : int
        ``N``.
    budget_s : float
        The time budget [s].
    worst_s : float
        The longest step's ``record.time_s`` [s].
    within : bool
        Whether every step's time was within ``1.5 budget + 1 ms``.
    over : int
        The steps over that bound.
    worst_cpu_s : float
        The largest CPU time of the stepping thread during a step [s].
    over_cpu : int
        The steps whose CPU time is over the bound (the others over it were preempted).
    fallbacks : int
        The steps that fell back for the budget.
    steps : int
        The steps run.
    construction_s : float
        The controller's construction, its calibration included [s].
    note : str
        The fallbacks' messages, shortened (or why the run did not take place).
    """

    backend: str
    form: str
    horizon: int
    budget_s: float
    worst_s: float
    within: bool
    over: int
    worst_cpu_s: float
    over_cpu: int
    fallbacks: int
    steps: int
    construction_s: float
    note: str

    @property
    def ratio(self) -> float:
        """float: The worst step over the budget."""
        return self.worst_s / self.budget_s


def _cpu_times(ctrl: Any) -> list[float]:
    """The calling thread's CPU time of each of ``ctrl``'s steps, appended to the list returned (wraps ``control``).

    A step whose wall time is over the bound but whose CPU time is not was preempted: the
    operating system ran another process meanwhile. The thread's, not the process's: a BLAS
    library's threads spinning after a large product would count otherwise (a solve in the
    worker thread, for a backend that is not the library's, is not counted).
    """
    times: list[float] = []
    control = ctrl.control

    def timed(t: float, x: Any) -> Any:
        tic = time.thread_time()
        answer = control(t, x)
        times.append(time.thread_time() - tic)
        return answer

    ctrl.control = timed
    return times


def _backend_form(entry: str) -> tuple[str, str]:
    name, _, form = entry.partition("/")
    return name, form or FORMS.get(name, "condensed")


def budget_bound(
    backends: Sequence[str] = BACKENDS,
    horizons: Sequence[int] = HORIZONS,
    budgets: Sequence[float] = BUDGETS,
    steps: int = 10,
    scenario: str = "paper-case1-disturbed",
    report: Callable[[BudgetRow], None] | None = None,
) -> list[BudgetRow]:
    """The worst step of ``steps`` closed-loop steps for every backend, horizon and budget.

    Parameters
    ----------
    backends : sequence of str
        Backend names, each optionally ``name/form``.
    horizons : sequence of int
        The horizons ``N``.
    budgets : sequence of float
        The time budgets [s].
    steps : int
        Closed-loop steps per run.
    scenario : str
        The scenario.
    report : callable, optional
        Called with each row as soon as it is measured.

    Returns
    -------
    list of BudgetRow
        One row per run (a backend that is not installed, or that fails to build, has a row with
        its note and NaN times).
    """
    import solvers

    from ..control.lmpc import LMPC
    from ..factory import run_scenario
    from ..scenarios import scenario as named

    sc = named(scenario)
    options = {**sc.controller_options("lmpc")}
    installed = set(solvers.available_backends())
    rows = []
    for entry in backends:
        name, form = _backend_form(entry)
        for horizon in horizons:
            for budget in budgets:
                nan = float("nan")
                if name not in installed:
                    rows.append(
                        BudgetRow(name, form, horizon, budget, nan, False, 0, nan, 0, 0, 0, nan, "not installed")
                    )
                    continue
                tic = time.perf_counter()
                try:
                    options.update(form=form, time_budget=budget, horizon=horizon)
                    ctrl = LMPC(sc.model, sc.trajectory, name, **options)
                except Exception as exc:  # a backend that cannot take this problem: say so, go on
                    rows.append(
                        BudgetRow(name, form, horizon, budget, nan, False, 0, nan, 0, 0, 0, nan, type(exc).__name__)
                    )
                    continue
                built = time.perf_counter() - tic
                cpu = _cpu_times(ctrl)
                with ctrl:
                    result = run_scenario(sc, ctrl, steps=steps)
                times = [r.time_s for r in result.records]
                late = sum(r.fallback_reason == "time-budget" for r in result.records)
                bound = BOUND_FACTOR * budget + BOUND_SLACK
                over = sum(s > bound for s in times)
                over_cpu = sum(s > bound for s in cpu)
                messages = {r.solver.message for r in result.records if r.fallback_reason and r.solver is not None}
                note = "; ".join(sorted(m for m in messages if m))[:120]
                rows.append(
                    BudgetRow(
                        name, form, horizon, budget, max(times), over == 0, over, max(cpu), over_cpu, late, steps,
                        built, note,
                    )
                )  # fmt: skip
                if report is not None:
                    report(rows[-1])
    return rows


def format_rows(rows: Sequence[BudgetRow]) -> str:
    """The rows as a Markdown table.

    Parameters
    ----------
    rows : sequence of BudgetRow
        :func:`budget_bound`'s rows.

    Returns
    -------
    str
        The table.
    """
    return "\n".join([HEADER, *map(format_row, rows)])


#: The header of :func:`format_rows`' table.
HEADER = (
    "| backend | form | N | budget [ms] | worst step [ms] | worst / budget | within 1.5x + 1 ms"
    " | steps over | worst CPU [ms] | steps over in CPU time | budget fallbacks | construction [s] |"
    "\n|---|---|---:|---:|---:|---:|:---:|---:|---:|---:|---:|---:|"
)


def format_row(r: BudgetRow) -> str:
    """One row of :func:`format_rows`' table.

    Parameters
    ----------
    r : BudgetRow
        A row.

    Returns
    -------
    str
        The Markdown line.
    """
    return (
        f"| {r.backend} | {r.form} | {r.horizon} | {r.budget_s * 1e3:g} | {r.worst_s * 1e3:.2f} | {r.ratio:.2f}"
        f" | {'yes' if r.within else 'NO'} | {r.over}/{r.steps} | {r.worst_cpu_s * 1e3:.2f} | {r.over_cpu}/{r.steps}"
        f" | {r.fallbacks}/{r.steps} | {r.construction_s:.2f} |"
    )


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m lmpc_cvx.experiments.budget``: print the table (and the rows as JSON with ``--json``).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: the command line's).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--horizons", default=",".join(map(str, HORIZONS)))
    parser.add_argument("--budgets-ms", default=",".join(f"{b * 1e3:g}" for b in BUDGETS))
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--scenario", default="paper-case1-disturbed")
    parser.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    print(HEADER, flush=True)
    rows = budget_bound(
        [b for b in args.backends.split(",") if b],
        [int(n) for n in args.horizons.split(",")],
        [float(b) / 1e3 for b in args.budgets_ms.split(",")],
        args.steps,
        args.scenario,
        lambda row: print(format_row(row), flush=True),
    )
    if args.json:
        import json

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump([asdict(r) for r in rows], fh, indent=1)


if __name__ == "__main__":
    main()
