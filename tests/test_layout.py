"""The modules that moved keep their old import paths: each old module re-exports the same objects."""

from __future__ import annotations

import importlib

import pytest

#: old module -> {name: the module that defines it now}
MOVED = {
    "lmpc_cvx.simulation": {
        "simulate": "lmpc_cvx.sim.loop",
        "InertialForce": "lmpc_cvx.sim.loop",
        "MAX_STEPS": "lmpc_cvx.sim.loop",
        "DisturbanceFunction": "lmpc_cvx.sim.loop",
        "SimulationResult": "lmpc_cvx.sim.result",
        "tracking_mse": "lmpc_cvx.sim.result",
        "RESULT_SCHEMA": "lmpc_cvx.sim.result",
        "RESULT_SCHEMA_V1": "lmpc_cvx.sim.result",
        "RESULT_SCHEMA_V2": "lmpc_cvx.sim.result",
        "write_json_atomic": "lmpc_cvx.io",
    },
    "lmpc_cvx.reference": {
        "Trajectory": "lmpc_cvx.trajectory",
        "as_trajectory": "lmpc_cvx.trajectory",
        "MIN_REFERENCE_SPEED": "lmpc_cvx.trajectory",
        "_MIN_SPEED2": "lmpc_cvx.trajectory",
        "_speed_error": "lmpc_cvx.trajectory",
        "_CHUNK": "lmpc_cvx.trajectory",
        "_ORDERS": "lmpc_cvx.trajectory",
        "PathFunction": "lmpc_cvx.paths",
    },
    "lmpc_cvx.campaign.spec": {
        name: "lmpc_cvx.campaign.design"
        for name in (
            "PLANT_PARAMETERS",
            "CONTROLLER_PARAMETERS",
            "PARAMETERS",
            "LAW_PARAMETERS",
            "DISTRIBUTIONS",
            "CampaignSpecError",
            "ControllerSpec",
            "Distribution",
            "RunSpec",
            "scenario_fingerprint",
        )
    },
    "lmpc_cvx.bench": {
        **{n: "lmpc_cvx.experiments.bench" for n in ("bench", "check_scenarios", "BENCH_SCHEMA", "READABLE_SCHEMAS")},
        **{n: "lmpc_cvx.experiments.bench" for n in ("SUITE", "ROUNDS", "TURN_STEPS")},
        **{n: "lmpc_cvx.experiments.checks" for n in ("check_backends", "check_steps", "check_nmpc_available")},
        **{
            n: "lmpc_cvx.experiments.probe" for n in ("SolverProbe", "solver_calls", "SOLVER_SAMPLES", "SOLVER_REPEATS")
        },
        **{n: "lmpc_cvx.experiments.summary" for n in ("summarize", "peak_rss_mb")},
        **{n: "lmpc_cvx.experiments.targets" for n in ("evaluate_targets", "TARGET_MSE_VS_NMPC")},
    },
    "lmpc_cvx.benchtable": {
        n: "lmpc_cvx.experiments.benchtable" for n in ("format_bench", "speed_table", "update_readme", "START", "END")
    },
    "lmpc_cvx.compare": {
        n: "lmpc_cvx.experiments.compare" for n in ("compare", "format_compare", "COMPARE_SCHEMA", "REFERENCE_BACKEND")
    },
    "lmpc_cvx.reproduce": {
        n: "lmpc_cvx.experiments.reproduce"
        for n in (
            "reproduce",
            "progress_factory",
            "run_all",
            "tables",
            "format_tables",
            "write_figures",
            "TABLES_SCHEMA",
        )
    },
}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_module_re_exports_the_objects_of_the_new_one(old: str) -> None:
    module = importlib.import_module(old)
    for name, new in MOVED[old].items():
        assert getattr(module, name) is getattr(importlib.import_module(new), name), f"{old}.{name}"
    for name in getattr(module, "__all__", ()):
        assert hasattr(module, name), f"{old}.__all__ names {name}, which it lacks"


def test_the_reference_keeps_every_name_the_controllers_import() -> None:
    from lmpc_cvx.reference import (  # noqa: F401 - the imports of lmpc.py, horizon.py, steppath.py, ...
        _MIN_SPEED2,
        MIN_REFERENCE_SPEED,
        AugmentedReference,
        Trajectory,
        as_trajectory,
        augmented_reference,
        inertia_force,
    )

    assert _MIN_SPEED2 == MIN_REFERENCE_SPEED**2
