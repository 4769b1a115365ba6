"""Closed-loop simulation, scenarios, results in JSON and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lmpc_cvx
from lmpc_cvx import (
    Backstepping,
    Controller,
    FalconModel,
    InertialForce,
    InvalidArgumentError,
    SimulationError,
    SimulationResult,
    StepRecord,
    Trajectory,
    UnknownNameError,
    run_scenario,
    scenario,
    scenario_names,
    simulate,
)
from lmpc_cvx.cli import main

TOP_LEVEL_KEYS = {
    "scenario",
    "controller",
    "backend",
    "dt",
    "t",
    "x",
    "thrust",
    "reference",
    "mse",
    "max_abs_thrust",
    "steps",
}


def test_scenarios_have_the_documented_attributes() -> None:
    paper = ["paper-case1", "paper-case2", "paper-case1-disturbed", "paper-case2-disturbed"]
    assert scenario_names()[:4] == paper
    # every preset has a nominal and a disturbed scenario
    vehicles = {scenario(n).vehicle for n in scenario_names()}
    assert vehicles == set(lmpc_cvx.vehicles())
    for name in scenario_names():
        sc = scenario(name)
        for attr in ("plant", "trajectory", "x0", "steps", "dt", "disturbance", "settings"):
            assert hasattr(sc, attr)
        if name in paper:
            assert sc.dt == 0.1 and sc.steps in (195, 295) and sc.settings == {} and sc.vehicle == "falcon"
        assert sc.settings.get("dt", 0.1) == sc.dt  # the controllers predict with the plant's period
        assert (sc.disturbance is not None) == name.endswith("disturbed")
        assert sc.plant.hydro_error == (0.3 if name.endswith("disturbed") else 0.0)
        assert sc.model.hydro_error == 0.0


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(UnknownNameError, match="known scenarios: paper-case1, paper-case2"):
        scenario("case3")


def test_result_shapes_and_mse_definition() -> None:
    sc = scenario("paper-case1")
    res = run_scenario(sc, "backstepping", steps=30)
    assert res.t.shape == (31,) and res.x.shape == (31, 6) and res.thrust.shape == (30, 4)
    assert res.reference.shape == (31, 3) and len(res.records) == 30
    err = res.x[:30, :3] - res.reference[:30]
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert res.mse["x"] == pytest.approx(np.mean(err[:, 0] ** 2), rel=1e-12)
    assert res.mse["psi"] == pytest.approx(np.mean(err[:, 2] ** 2), rel=1e-12)
    assert res.max_abs_thrust == pytest.approx(np.abs(res.thrust).max())
    np.testing.assert_array_equal(res.x[0], sc.x0)


def test_json_round_trip(tmp_path) -> None:
    res = run_scenario("paper-case2-disturbed", "backstepping", steps=12)
    path = res.to_json(tmp_path / "out" / "run.json")
    data = json.loads(path.read_text())
    assert TOP_LEVEL_KEYS <= set(data)
    assert set(data["mse"]) == {"x", "y", "psi"}
    assert data["backend"] is None and data["controller"] == "backstepping"
    back = SimulationResult.from_json(path)
    np.testing.assert_array_equal(back.x, res.x)
    np.testing.assert_array_equal(back.thrust, res.thrust)
    assert (
        back.mse == res.mse
        and back.records[3].info == res.records[3].info
        and back.records[3].solver == res.records[3].solver
    )
    assert not list(path.parent.glob("*.tmp"))


def test_inertial_force_is_rotated_into_the_body_frame() -> None:
    f = InertialForce([100.0, 0.0, 0.0])
    np.testing.assert_allclose(f(0.0, np.array([0, 0, np.pi / 2, 0, 0, 0])), [0.0, -100.0, 0.0], atol=1e-12)


def test_constant_and_callable_disturbances_agree(model: FalconModel) -> None:
    traj = Trajectory.sine()
    law = Backstepping(model, traj)
    d = np.array([100.0, 100.0, 0.0])
    a = simulate(model, law, traj, [0.5, 0, 0, 0, 0, 0], 20, disturbance=d)
    b = simulate(model, law, traj, [0.5, 0, 0, 0, 0, 0], 20, disturbance=lambda t, x: d)
    np.testing.assert_array_equal(a.x, b.x)


class _Exploding(Controller):
    name = "exploding"

    def control(self, t: float, x: np.ndarray) -> tuple[np.ndarray, StepRecord]:
        return np.full(4, 1e200 if t > 0.25 else 10.0), StepRecord(t=t)


class _Raising(Controller):
    name = "raising"

    def control(self, t: float, x: np.ndarray) -> tuple[np.ndarray, StepRecord]:
        if t > 0.35:
            raise RuntimeError("bug in a user controller")
        return np.zeros(4), StepRecord(t=t)


def test_controller_exception_stops_with_partial_result(model: FalconModel, tmp_path) -> None:
    with pytest.raises(SimulationError, match="raised at t = 0.4 s: RuntimeError") as info:
        simulate(model, _Raising(), Trajectory.sine(), np.zeros(6), 20)
    partial = info.value.result
    assert partial.steps == 4 and isinstance(info.value.__cause__, RuntimeError)
    back = SimulationResult.from_json(partial.to_json(tmp_path / "partial.json"))
    assert back.steps == 4


def test_empty_partial_result_round_trips_through_json(model: FalconModel, tmp_path) -> None:
    """A run that fails at its first step has NaN MSE, written as "NaN" and read back as NaN."""

    class _Immediately(_Raising):
        def control(self, t, x):
            raise RuntimeError("at once")

    with pytest.raises(SimulationError) as info:
        simulate(model, _Immediately(), Trajectory.sine(), np.zeros(6), 5)
    path = info.value.result.to_json(tmp_path / "empty.json")
    assert json.loads(path.read_text())["mse"]["x"] == "NaN"
    back = SimulationResult.from_json(path)
    assert back.steps == 0 and np.isnan(back.mse["x"])


def test_non_finite_plant_state_stops_with_partial_result(model: FalconModel) -> None:
    with pytest.raises(SimulationError, match="non-finite") as info:
        simulate(model, _Exploding(), Trajectory.sine(), np.zeros(6), 50)
    partial = info.value.result
    assert isinstance(partial, SimulationResult)
    assert 1 <= partial.steps < 50 and np.all(np.isfinite(partial.x))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"x0": np.zeros(5)}, r"x0 must have shape \(6,\)"),
        ({"x0": [0, 0, float("nan"), 0, 0, 0]}, "x0 must be finite"),
        ({"steps": 0}, "steps must be an integer >= 1"),
        ({"dt": -0.1}, "dt must be > 0 and at most MAX_DT = 60 s, got -0.1"),
        ({"integrator": "heun"}, "integrator must be one of"),
        ({"disturbance": [1.0, 2.0]}, r"disturbance must have shape \(3,\)"),
    ],
)
def test_simulate_rejects_bad_input(model: FalconModel, kwargs: dict, match: str) -> None:
    args = {"x0": np.zeros(6), "steps": 5, "dt": 0.1}
    args.update(kwargs)
    traj = Trajectory.sine()
    with pytest.raises(InvalidArgumentError, match=match):
        simulate(model, Backstepping(model, traj), traj, **args)


def test_cli_simulate_writes_json(tmp_path, capsys) -> None:
    path = tmp_path / "bs.json"
    code = main(
        [
            "simulate",
            "--scenario",
            "paper-case1-disturbed",
            "--controller",
            "backstepping",
            "--steps",
            "15",
            "--json",
            str(path),
            "--quiet",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "MSE" in out and "wrote" in out
    assert TOP_LEVEL_KEYS <= set(json.loads(path.read_text()))


@pytest.mark.parametrize(
    "argv, match",
    [
        (["simulate", "--scenario", "nope"], "unknown scenario 'nope'"),
        (["simulate", "--scenario", "paper-case1", "--controller", "pid"], "unknown controller 'pid'"),
        (["simulate", "--scenario", "paper-case1", "--steps", "0"], "argument --steps: must be an integer from 1 to"),
        (["simulate", "--scenario", "paper-case1", "--steps", "many"], "invalid int value: 'many'"),
        (
            ["simulate", "--scenario", "paper-case1", "--controller", "lmpc", "--backend", "gurobi"],
            "unknown backend 'gurobi'",
        ),
        (
            ["simulate", "--scenario", "paper-case1", "--controller", "lmpc", "--horizon", "0"],
            "horizon must be an integer >= 1",
        ),
        (["simulate", "--scenario", "paper-case1", "--backend", "osqp"], "--backend applies to --controller lmpc"),
        (["simulate", "--scenario", "paper-case1", "--horizon", "3"], "--horizon applies to --controller lmpc or nmpc"),
        (["simulate"], "the following arguments are required: --scenario"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(argv: list[str], match: str, capsys) -> None:
    try:
        code = main([*argv, "--quiet"] if argv and argv[0] == "simulate" else argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err


def test_interrupted_write_leaves_the_previous_file_intact(tmp_path) -> None:
    from lmpc_cvx.io import write_json_atomic

    path = tmp_path / "result.json"
    write_json_atomic(path, {"ok": [1, 2, 3]})
    with pytest.raises(TypeError):
        write_json_atomic(path, {"a": list(range(1000)), "z": object()})  # fails halfway through the dump
    assert json.loads(path.read_text()) == {"ok": [1, 2, 3]}
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


# --- failures of the reference and of the disturbance keep the partial result ------------------------
class _Zero(Controller):
    """A controller that does not use the trajectory: failures come from simulate's own evaluations."""

    name = "zero"

    def control(self, t: float, x: np.ndarray) -> tuple[np.ndarray, StepRecord]:
        return np.full(4, 5.0), StepRecord(t=t)


def _sine_until(t_bad: float, fail) -> Trajectory:
    """The sine reference whose position ``fail(t)`` replaces from ``t_bad`` on (scalar evaluation)."""
    base = Trajectory.sine()

    def p(t):
        t = float(t)
        return fail(t) if t >= t_bad - 1e-12 else base.p(t)

    return Trajectory.from_callables(
        p, lambda t: base.dp(float(t)), lambda t: base.ddp(float(t)), lambda t: base.dddp(float(t)), name="breaking"
    )


def _raise(t):
    raise RuntimeError(f"no reference beyond t = {t}")


def _check_partial(info, steps: int, cause: type) -> SimulationResult:
    partial = info.value.result
    assert isinstance(partial, SimulationResult) and partial.steps == steps
    assert partial.x.shape == (steps + 1, 6) and partial.reference.shape == (steps + 1, 3)
    assert len(partial.records) == steps and partial.t.shape == (steps + 1,)
    assert np.all(np.isfinite(partial.x)) and np.all(np.isfinite(partial.reference[:steps]))
    assert isinstance(info.value.__cause__, cause)
    return partial


@pytest.mark.parametrize(
    "fail, cause, match",
    [
        (_raise, RuntimeError, "RuntimeError: no reference beyond"),
        (lambda t: np.array([np.nan, 0.0]), InvalidArgumentError, "non-finite"),
        (lambda t: np.array([1.0, 2.0, 3.0]), InvalidArgumentError, "shape"),
        (lambda t: "here", InvalidArgumentError, "numbers"),
    ],
)
def test_reference_failing_mid_run_keeps_the_steps_before_it(model, fail, cause, match, tmp_path) -> None:
    traj = _sine_until(0.4, fail)
    with pytest.raises(
        SimulationError, match=f"trajectory 'breaking' could not be evaluated at t = 0.4 s.*{match}"
    ) as info:
        simulate(model, _Zero(), traj, np.zeros(6), 20)
    partial = _check_partial(info, 4, cause)
    assert np.all(np.isnan(partial.reference[4]))  # the failed evaluation
    ok = simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 4)
    np.testing.assert_allclose(partial.reference, np.vstack([ok.reference[:4], np.full(3, np.nan)]), rtol=1e-14)
    np.testing.assert_array_equal(partial.x, ok.x)
    assert partial.mse == ok.mse
    back = SimulationResult.from_json(partial.to_json(tmp_path / "partial.json"))
    np.testing.assert_array_equal(back.reference, partial.reference)


def test_reference_failing_only_at_the_final_time_keeps_every_step(model) -> None:
    traj = _sine_until(2.0, _raise)
    with pytest.raises(SimulationError, match="at t = 2 s") as info:
        simulate(model, _Zero(), traj, np.zeros(6), 20)
    partial = _check_partial(info, 20, RuntimeError)
    assert np.all(np.isnan(partial.reference[20])) and np.isfinite(partial.mse["x"])


def test_reference_failing_at_the_start(model) -> None:
    traj = Trajectory.from_callables(_raise, _raise, _raise, _raise, name="never")
    with pytest.raises(SimulationError, match="at t = 0 s") as info:
        simulate(model, _Zero(), traj, np.zeros(6), 5)
    partial = _check_partial(info, 0, RuntimeError)
    assert np.isnan(partial.mse["x"])


def test_fused_reference_returning_nan_late_is_caught(model) -> None:
    """A trajectory whose fused evaluation skips the checks: simulate checks the reference itself."""
    base = Trajectory.sine()

    def fused(t):
        out = base.derivatives(t).copy()
        out[0][np.asarray(t) >= 0.7 - 1e-12] = np.nan  # the position only: the speed stays valid
        return out

    traj = Trajectory(base.p, base.dp, base.ddp, base.dddp, name="fused-nan", fused=fused)
    with pytest.raises(SimulationError, match="could not be evaluated at t = 0.7 s.*not finite") as info:
        simulate(model, _Zero(), traj, np.zeros(6), 20)
    _check_partial(info, 7, InvalidArgumentError)


@pytest.mark.parametrize(
    "disturbance, cause, match",
    [
        (lambda t, x: _raise(t) if t > 0.35 else np.zeros(3), RuntimeError, "RuntimeError: no reference beyond"),
        (lambda t, x: np.array([np.nan, 0, 0]) if t > 0.35 else np.zeros(3), InvalidArgumentError, "finite"),
        (lambda t, x: np.array([np.inf, 0, 0]) if t > 0.35 else np.zeros(3), InvalidArgumentError, "finite"),
        (lambda t, x: np.zeros(4) if t > 0.35 else np.zeros(3), InvalidArgumentError, r"shape \(3,\)"),
        (lambda t, x: None if t > 0.35 else np.zeros(3), InvalidArgumentError, "disturbance"),
    ],
)
def test_disturbance_failing_keeps_the_steps_before_it(model, disturbance, cause, match) -> None:
    with pytest.raises(SimulationError, match=f"the disturbance failed at t = 0.4 s.*{match}") as info:
        simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 20, disturbance=disturbance)
    _check_partial(info, 4, cause)


def test_disturbance_cannot_change_the_recorded_state(model) -> None:
    def meddling(t, x):
        x[:] = 1e6
        return np.zeros(3)

    a = simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 5, disturbance=meddling)
    b = simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 5)
    np.testing.assert_array_equal(a.x, b.x)


def test_controller_returning_something_else_than_a_record(model) -> None:
    class _NoRecord(Controller):
        name = "norecord"

        def control(self, t, x):
            return np.zeros(4), {"t": t}

    with pytest.raises(SimulationError, match="dict instead of a StepRecord") as info:
        simulate(model, _NoRecord(), Trajectory.sine(), np.zeros(6), 5)
    assert info.value.result.steps == 0


@pytest.mark.parametrize("trajectory", [None, "sine", Trajectory.sine, 3.0])
def test_trajectory_must_be_a_trajectory(model, trajectory) -> None:
    with pytest.raises(InvalidArgumentError, match="trajectory must be a Trajectory"):
        simulate(model, _Zero(), trajectory, np.zeros(6), 5)


def test_steps_above_the_bound_are_refused(model) -> None:
    from lmpc_cvx.sim import MAX_STEPS

    with pytest.raises(InvalidArgumentError, match=f"steps must be an integer from 1 to {MAX_STEPS}"):
        simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 10**12)


def test_steps_whose_arrays_cannot_be_allocated_are_refused(model, monkeypatch) -> None:
    import lmpc_cvx.sim.loop as loop

    monkeypatch.setattr(loop, "MAX_STEPS", 10**18)
    with pytest.raises(InvalidArgumentError, match="steps = 100000000000000000 is too large") as info:
        simulate(model, _Zero(), Trajectory.sine(), np.zeros(6), 10**17)
    assert isinstance(info.value.__cause__, MemoryError)


def test_a_stop_between_samples_is_an_assumption_error_before_the_first_step() -> None:
    """Two equal waypoints: the spline reverses along a line and stops between sampling times."""
    from lmpc_cvx import LMPC, AssumptionViolationError, InvalidArgumentError, scenario

    sc = scenario("paper-case1")
    waypoints = [[0, 0], [1, 0], [2, 0], [2, 0], [3, 0], [4, 0], [5, 0], [6, 0]]
    wp = Trajectory.from_waypoints(np.arange(8) * 5.0, waypoints)
    for k in range(101):  # invisible at the sampling times themselves
        assert np.linalg.norm(wp.dp(0.1 * k)) > 1e-6
    law = Backstepping(sc.model, wp)
    with pytest.raises(AssumptionViolationError, match="vanishes at t = "):
        simulate(sc.plant, law, wp, np.zeros(6), 100)
    # the look-ahead counts: an LMPC whose horizon runs past the last waypoint is refused up front
    moving = Trajectory.from_waypoints(np.arange(8) * 5.0, [[k, 0.1 * k * k] for k in range(8)])
    simulate(sc.plant, Backstepping(sc.model, moving), moving, np.zeros(6), 350)
    with pytest.raises(InvalidArgumentError, match="outside the time span"):
        simulate(sc.plant, LMPC(sc.model, moving, "daqp"), moving, np.zeros(6), 350)


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("fallbacks", "garbage", "fallbacks: does not match the step records"),
        ("fallbacks", {"infeasible": 99}, "fallbacks: does not match the step records"),
        ("dt", -1.0, "dt: expected a finite number > 0"),
        ("dt", "NaN", "dt: expected a finite number > 0"),
        ("integrator", "foo", "integrator: expected one of"),
        ("mse", {"x": 0.1, "y": 0.1, "psi": 0.1, "z": 0.1}, r"mse: unknown keys \['z'\]"),
    ],
)
def test_inconsistent_result_files_are_refused(key: str, value, match: str) -> None:
    from lmpc_cvx import ResultFileError, SimulationResult, run_scenario

    data = run_scenario("paper-case1", "backstepping", steps=3).to_dict()
    SimulationResult.from_dict(dict(data))  # the untouched document is accepted
    data[key] = value
    with pytest.raises(ResultFileError, match=match):
        SimulationResult.from_dict(data)
