"""One contender's entry of the benchmark: step-time statistics, phases, iterations, MSE; the machine.

:func:`summarize` turns the runs of a contender (the rounds of
:func:`~lmpc_cvx.experiments.bench.bench`) into its entry of the benchmark JSON: the step
time in the steady state (median, mean, p95, p99, max over every step after the first) and the first
step's time apart, the median of each phase, the solver iterations, the fallbacks and the
MSE. :func:`peak_rss_mb` and the processor's name describe the machine.
"""

from __future__ import annotations

import platform
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..sim import SimulationResult


def _percentiles(values: np.ndarray) -> dict[str, float]:
    """Steady-state statistics (every step after the first: median, mean, p95, p99, max) and the first step apart."""
    nan = float("nan")
    first = float(values[0]) if values.size else nan
    steady = values[1:] if values.size > 1 else values
    if steady.size == 0:
        return {"median": nan, "p95": nan, "max": nan, "first": first, "mean": nan, "p99": nan}
    return {
        "median": float(np.median(steady)),
        "p95": float(np.percentile(steady, 95)),
        "max": float(np.max(steady)),
        "first": first,
        "mean": float(np.mean(steady)),
        "p99": float(np.percentile(steady, 99)),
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
    form: str | None = None,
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
    form : str or None
        The LMPC's QP form (``"condensed"``, ``"sparse"``).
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
    subproblems: list[int] = []
    for r in records:
        if r.solver is not None:
            iterations.append(float(r.solver.iterations))
            subproblems.append(int(r.solver.subproblems))
    return {
        "controller": result.controller if label is None else label,
        "backend": result.backend,
        "method": method,
        "form": form,
        "steps": result.steps,
        "step_time_s": _percentiles(times),
        "rounds": 1 + len(repeats),
        "phases_s": phases,
        "iterations": {"median": float(np.median(iterations)), "max": int(np.max(iterations))} if iterations else None,
        "subproblems": {"mean": float(np.mean(subproblems)), "max": int(np.max(subproblems))} if subproblems else None,
        "fallbacks": int(sum(result.fallbacks.values())),
        "fallback_reasons": result.fallbacks,
        "mse": dict(result.mse),
        "max_abs_thrust": result.max_abs_thrust,
    }


def ipopt_entry(entries: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The IPOPT NMPC's entry of a scenario (``"controller": "nmpc"``, ``"method": "ipopt"``), or ``None``.

    Parameters
    ----------
    entries : sequence of dict
        A scenario's ``controllers`` (of any readable schema: an entry without ``method`` is IPOPT's).

    Returns
    -------
    dict or None
        The entry.
    """
    return next((e for e in entries if e["controller"] == "nmpc" and e.get("method") in (None, "ipopt")), None)


def fastest_nmpc(entries: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The NMPC entry with the smallest median step, whatever its method (sqpmethod's ``nmpc-sqp`` too).

    Parameters
    ----------
    entries : sequence of dict
        A scenario's ``controllers``.

    Returns
    -------
    dict or None
        The entry, ``None`` without an NMPC.
    """
    nlps = [e for e in entries if e["controller"] in ("nmpc", "nmpc-sqp")]
    return min(nlps, key=lambda e: e["step_time_s"]["median"]) if nlps else None


def backend_label(e: dict[str, Any], entries: Sequence[dict[str, Any]]) -> str:
    """An entry's backend (or method) as the tables and targets name it: with its form when it needs one.

    Parameters
    ----------
    e : dict
        A contender's entry.
    entries : sequence of dict
        The scenario's entries.

    Returns
    -------
    str
        The backend (``"osqp"``), followed by its form (``"osqp sparse"``) when the same
        controller runs on the same backend in another form among ``entries``; the NMPC's
        method; ``"-"`` for neither.
    """
    name = str(e.get("backend") or e.get("method") or "-")
    form = e.get("form")
    if form is None or e.get("backend") is None:
        return name
    others = {x.get("form") for x in entries if x["controller"] == e["controller"] and x.get("backend") == e["backend"]}
    return f"{name} {form}" if len(others) > 1 else name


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
