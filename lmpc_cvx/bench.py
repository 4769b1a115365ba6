"""Side-by-side benchmark: backstepping, the LMPC on every backend, the nonlinear reference.

All contenders run the same closed loop in one process, one after the other; each
step's controller time comes from its :class:`~lmpc_cvx.controller.StepRecord`. The
report gives per-step time in the steady state (median, p95, max over every step after the
first) and the first step's time apart (it includes JIT compilation or the loading of the
compiled cache, and the solvers' first setup), the median of each phase, solver iterations,
fallbacks and the MSE, with ratios to the IPOPT reference and to the backstepping step, and the
peak resident memory of the process. The JSON layout is :data:`BENCH_SCHEMA`.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ._validation import as_count
from .errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError
from .factory import run_scenario
from .scenarios import scenario
from .simulation import MAX_STEPS, SimulationResult

BENCH_SCHEMA = "lmpc-cvx/bench/2"

#: the speed and accuracy targets, as ratios measured in one run
TARGET_NATIVE_VS_IPOPT = 30.0
TARGET_NATIVE_VS_BACKSTEPPING = 10.0
TARGET_CVXPY_VS_IPOPT = 2.0
TARGET_MSE_VS_NMPC = 1.05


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
    """``steps`` checked: ``None`` (the scenario's) or an integer from 1 to :data:`~lmpc_cvx.simulation.MAX_STEPS`.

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


def summarize(result: SimulationResult, *, label: str | None = None, method: str | None = None) -> dict[str, Any]:
    """One contender's entry of the benchmark JSON.

    Parameters
    ----------
    result : SimulationResult
        The contender's run.
    label : str or None
        The entry's controller name (default: the result's).
    method : str or None
        The NLP method of the nonlinear reference.

    Returns
    -------
    dict
        Step times, phases, iterations, fallbacks, MSE.
    """
    records = result.records
    phases: dict[str, float] = {}
    for key in records[0].phases_s if records else ():
        phases[key] = float(np.median([r.phases_s.get(key, 0.0) for r in records]))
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
        "step_time_s": _percentiles(result.step_times()),
        "phases_s": phases,
        "iterations": {"median": float(np.median(iterations)), "max": int(np.max(iterations))} if iterations else None,
        "fallbacks": int(sum(result.fallbacks.values())),
        "fallback_reasons": result.fallbacks,
        "mse": dict(result.mse),
        "max_abs_thrust": result.max_abs_thrust,
    }


def _is_cvxpy(name: str | None) -> bool:
    return bool(name) and str(name).startswith("cvxpy-")


def evaluate_targets(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The speed and accuracy targets, evaluated on the measured ratios.

    Parameters
    ----------
    entries : list of dict
        The entries of :func:`summarize`.

    Returns
    -------
    list of dict
        One ``{"target", "ratio", "required", "met"}`` per target.
    """
    by_key = {(e["controller"], e["backend"]): e for e in entries}
    ipopt = by_key.get(("nmpc", None))
    bs = by_key.get(("backstepping", None))
    lmpcs = [e for e in entries if e["controller"] == "lmpc"]
    natives = [e for e in lmpcs if not _is_cvxpy(e["backend"])]
    targets: list[dict[str, Any]] = []

    def median(e: dict[str, Any]) -> float:
        return float(e["step_time_s"]["median"])

    if natives:
        fastest = min(natives, key=median)
        if ipopt is not None:
            ratio = median(ipopt) / median(fastest)
            targets.append(
                {
                    "target": f"fastest native LMPC ({fastest['backend']}) vs IPOPT step",
                    "ratio": ratio,
                    "required": f">= {TARGET_NATIVE_VS_IPOPT:g}",
                    "met": ratio >= TARGET_NATIVE_VS_IPOPT,
                }
            )
        if bs is not None:
            ratio = median(fastest) / median(bs)
            targets.append(
                {
                    "target": f"fastest native LMPC ({fastest['backend']}) vs backstepping step",
                    "ratio": ratio,
                    "required": f"<= {TARGET_NATIVE_VS_BACKSTEPPING:g}",
                    "met": ratio <= TARGET_NATIVE_VS_BACKSTEPPING,
                }
            )
    if ipopt is not None:
        for e in lmpcs:
            if _is_cvxpy(e["backend"]):
                ratio = median(ipopt) / median(e)
                targets.append(
                    {
                        "target": f"LMPC {e['backend']} vs IPOPT step",
                        "ratio": ratio,
                        "required": f">= {TARGET_CVXPY_VS_IPOPT:g}",
                        "met": ratio >= TARGET_CVXPY_VS_IPOPT,
                    }
                )
        for e in lmpcs:
            worst = max(e["mse"][a] / ipopt["mse"][a] for a in ("x", "y", "psi"))
            targets.append(
                {
                    "target": f"LMPC {e['backend']} MSE vs nonlinear reference (worst axis)",
                    "ratio": worst,
                    "required": f"<= {TARGET_MSE_VS_NMPC:g}",
                    "met": worst <= TARGET_MSE_VS_NMPC,
                }
            )
    return targets


def bench(
    scenario_name: str = "paper-case1-disturbed",
    *,
    backends: Sequence[str] | None = None,
    nmpc: bool = True,
    sqp: bool = True,
    steps: int | None = None,
    progress: Callable[[str, int], Callable[[Iterable[int]], Iterable[int]] | None] | None = None,
) -> dict[str, Any]:
    """Run the contenders on one scenario and return the benchmark object.

    Every argument is checked before the first run.

    Parameters
    ----------
    scenario_name : str
        A scenario (see :func:`~lmpc_cvx.scenarios.scenario_names`).
    backends : sequence of str or None
        The LMPC's QP backends (default: every installed one); see :func:`check_backends`.
    nmpc : bool
        Include the nonlinear reference (IPOPT).
    sqp : bool
        With ``nmpc``, include CasADi's sqpmethod too.
    steps : int or None
        Number of steps (default: the scenario's).
    progress : callable or None
        ``(description, total) -> iterator wrapper or None``, for progress bars.

    Returns
    -------
    dict
        The object of schema :data:`BENCH_SCHEMA`.
    """
    import solvers

    sc = scenario(scenario_name)
    steps = check_steps(steps)
    n = sc.steps if steps is None else steps
    names = list(solvers.available_backends()) if backends is None else check_backends(backends)
    if nmpc:
        check_nmpc_available()
    contenders: list[tuple[str, str | None, dict[str, Any]]] = [("backstepping", None, {})]
    contenders += [("lmpc", name, {"backend": name}) for name in names]
    if nmpc:
        contenders.append(("nmpc", "ipopt", {"method": "ipopt"}))
        if sqp:
            contenders.append(("nmpc", "sqpmethod", {"method": "sqpmethod"}))
    entries: list[dict[str, Any]] = []
    for controller, tag, options in contenders:
        desc = controller + (f" [{tag}]" if tag else "")
        bar = progress(desc, n) if progress is not None else None
        result = run_scenario(sc, controller, steps=n, progress=bar, **options)
        label = "nmpc-sqp" if controller == "nmpc" and tag == "sqpmethod" else controller
        entries.append(summarize(result, label=label, method=tag if controller == "nmpc" else None))
    ipopt = next((e for e in entries if e["controller"] == "nmpc"), None)
    bs = entries[0]
    for e in entries:
        med = e["step_time_s"]["median"]
        e["speedup_vs_nmpc"] = ipopt["step_time_s"]["median"] / med if ipopt else None
        e["ratio_to_backstepping"] = med / bs["step_time_s"]["median"]
    return {
        "schema": BENCH_SCHEMA,
        "scenario": sc.name,
        "steps": n,
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "versions": {k: v for k, v in solvers.backend_versions().items() if v},
        },
        "controllers": entries,
        "targets": evaluate_targets(entries),
        "peak_rss_mb": peak_rss_mb(),
    }


def format_bench(data: dict[str, Any]) -> str:
    """The benchmark as a table for the screen.

    Parameters
    ----------
    data : dict
        The object of :func:`bench`.

    Returns
    -------
    str
        The table.
    """
    head = (
        f"{'controller':13s} {'backend':15s} {'median':>9s} {'p95':>9s} {'max':>9s} {'first':>9s} {'x NMPC':>8s} "
        f"{'x BSC':>7s} {'warm+lin':>9s} {'build':>8s} {'solve':>8s} {'iters':>6s} {'fallb':>5s} "
        f"{'MSE x':>8s} {'MSE y':>8s} {'MSE psi':>8s}"
    )
    lines = [f"benchmark on {data['scenario']} ({data['steps']} steps); times per step in microseconds", head]
    for e in data["controllers"]:
        st, ph = e["step_time_s"], e["phases_s"]
        warm = ph.get("warm_start", 0.0) + ph.get("linearize", 0.0) + ph.get("law", 0.0)
        it = e["iterations"]["median"] if e["iterations"] else float("nan")
        speed = e["speedup_vs_nmpc"]
        lines.append(
            f"{e['controller']:13s} {e['backend'] or e['method'] or '-'!s:15s} {st['median'] * 1e6:9.0f} "
            f"{st['p95'] * 1e6:9.0f} {st['max'] * 1e6:9.0f} {st['first'] * 1e6:9.0f} "
            f"{speed if speed else float('nan'):8.1f} "
            f"{e['ratio_to_backstepping']:7.1f} {warm * 1e6:9.0f} {ph.get('build', 0.0) * 1e6:8.0f} "
            f"{ph.get('solve', 0.0) * 1e6:8.0f} {it:6.1f} {e['fallbacks']:5d} "
            f"{e['mse']['x']:8.4f} {e['mse']['y']:8.4f} {e['mse']['psi']:8.4f}"
        )
    lines.append(
        "median, p95, max: steps after the first; 'first': the first step (compilation, cache load, solver setup); "
        "'x NMPC': speed-up over the IPOPT reference; 'x BSC': step time over the backstepping step"
    )
    lines.append(f"peak resident memory of the process: {data.get('peak_rss_mb', float('nan')):.0f} MB")
    for t in data["targets"]:
        mark = "met" if t["met"] else "MISSED"
        lines.append(f"  [{mark}] {t['target']}: {t['ratio']:.2f} (required {t['required']})")
    return "\n".join(lines)
