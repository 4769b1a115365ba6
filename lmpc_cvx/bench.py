"""The benchmark under its historical module: the names of :mod:`lmpc_cvx.experiments.bench`.

The benchmark is :mod:`lmpc_cvx.experiments.bench`, its measurements
:mod:`~lmpc_cvx.experiments.summary` and :mod:`~lmpc_cvx.experiments.probe`, its targets
:mod:`~lmpc_cvx.experiments.targets` and the checks of its arguments
:mod:`~lmpc_cvx.experiments.checks`; this module re-exports their names so that
``from lmpc_cvx.bench import bench, SolverProbe, BENCH_SCHEMA`` keeps working.
"""

from __future__ import annotations

from .experiments.bench import (
    BENCH_SCHEMA,
    READABLE_SCHEMAS,
    ROUNDS,
    SUITE,
    TURN_STEPS,
    bench,
    check_scenarios,
)
from .experiments.checks import (
    check_backends,
    check_nmpc_available,
    check_steps,
)
from .experiments.probe import (
    SOLVER_REPEATS,
    SOLVER_SAMPLES,
    SolverProbe,
    solver_calls,
)
from .experiments.summary import (
    peak_rss_mb,
    summarize,
)
from .experiments.targets import (
    TARGET_CVXPY_VS_FLOOR,
    TARGET_MSE_VS_NMPC,
    TARGET_NATIVE_VS_BACKSTEPPING,
    TARGET_NATIVE_VS_IPOPT,
    TARGET_SOLVE_VS_BARE,
    TARGET_STEP_VS_BARE,
    evaluate_targets,
)

__all__ = [
    "BENCH_SCHEMA",
    "READABLE_SCHEMAS",
    "ROUNDS",
    "SOLVER_REPEATS",
    "SOLVER_SAMPLES",
    "SUITE",
    "TARGET_CVXPY_VS_FLOOR",
    "TARGET_MSE_VS_NMPC",
    "TARGET_NATIVE_VS_BACKSTEPPING",
    "TARGET_NATIVE_VS_IPOPT",
    "TARGET_SOLVE_VS_BARE",
    "TARGET_STEP_VS_BARE",
    "TURN_STEPS",
    "SolverProbe",
    "bench",
    "check_backends",
    "check_nmpc_available",
    "check_scenarios",
    "check_steps",
    "evaluate_targets",
    "peak_rss_mb",
    "solver_calls",
    "summarize",
]
