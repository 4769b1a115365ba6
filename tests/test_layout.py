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
    "lmpc_cvx.controller": {
        n: "lmpc_cvx.control.base" for n in ("Controller", "StepRecord", "SolverInfo", "STATUS_OK", "STATUS_FALLBACK")
    },
    "lmpc_cvx.horizon": {
        n: "lmpc_cvx.control.horizon" for n in ("RecedingHorizonController", "Outcome", "Plan", "PHASES", "Solved")
    },
    "lmpc_cvx.certify": {
        n: "lmpc_cvx.control.certify"
        for n in (
            "certify",
            "fallback_thrust",
            "FallbackReason",
            "CONTRACTION_RTOL",
            "BOUND_PROJECTION_RTOL",
            "REPAIR_RTOL",
        )
    },
    "lmpc_cvx.budget": {n: "lmpc_cvx.control.budget" for n in ("StepClock", "SolveWorker", "BudgetExceeded")},
    "lmpc_cvx.lmpc": {
        n: "lmpc_cvx.control.lmpc"
        for n in (
            "LMPC",
            "FORMS",
            "WARM_STARTS",
            "PREDICTION_SPEED_LIMIT",
            "STATUS_REASONS",
            "checked_answer",
            "make_backend",
            "accepts_time_limit",
        )
    },
    "lmpc_cvx.nmpc": {
        **{n: "lmpc_cvx.control.nmpc" for n in ("NMPC", "NLP_PHASES")},
        **{n: "lmpc_cvx.control.nlp" for n in ("METHODS", "STATUS_REASONS", "IPOPT_WARM_OPTIONS", "nlp_rejection")},
    },
    "lmpc_cvx.turns": {n: "lmpc_cvx.experiments.turns" for n in ("run_in_turns", "Loop")},
    "lmpc_cvx.formulation": {
        **{
            n: "lmpc_cvx.formulation.problem"
            for n in (
                "Weights",
                "Contraction",
                "Linearization",
                "stage_weights",
                "thrust_cost",
                "cost_scale",
                "normalized_contraction_row",
                "tracking_error",
                "horizon_cost",
                "UNSCALED_COST",
                "SCALED_COST",
            )
        },
        **{
            n: "lmpc_cvx.formulation.linearization"
            for n in ("rollout", "linearize", "prediction_matrix", "_rollout_numpy", "_rollout_compiled")
        },
        **{n: "lmpc_cvx.formulation.condensed" for n in ("CondensedQP", "condensed_qp")},
        **{n: "lmpc_cvx.formulation.sparse" for n in ("SparseQP", "sparse_qp")},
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
    from lmpc_cvx.reference import (  # noqa: F401 - the imports of control/lmpc.py, control/horizon.py, ...
        _MIN_SPEED2,
        MIN_REFERENCE_SPEED,
        AugmentedReference,
        Trajectory,
        as_trajectory,
        augmented_reference,
        inertia_force,
    )

    assert _MIN_SPEED2 == MIN_REFERENCE_SPEED**2


def test_the_old_modules_keep_their_public_names() -> None:
    """Every public name an old module defined is still there, the same object as in its new module."""
    import lmpc_cvx

    for old in ("lmpc_cvx.controller", "lmpc_cvx.horizon", "lmpc_cvx.certify", "lmpc_cvx.budget"):
        module = importlib.import_module(old)
        assert set(module.__all__) == {n for n in MOVED[old] if not n.startswith("_")}, old
    assert set(importlib.import_module("lmpc_cvx.formulation").__all__) == {
        n for n in MOVED["lmpc_cvx.formulation"] if not n.startswith("_")
    }
    for name in ("LMPC", "Controller", "StepRecord", "SolverInfo", "Plan"):  # the package's names, unchanged
        assert getattr(lmpc_cvx, name) is getattr(importlib.import_module(MOVED[f"lmpc_cvx.{_OLD[name]}"][name]), name)


#: the old module of each of the package's names that moved
_OLD = {
    "LMPC": "lmpc",
    "Controller": "controller",
    "StepRecord": "controller",
    "SolverInfo": "controller",
    "Plan": "horizon",
}
