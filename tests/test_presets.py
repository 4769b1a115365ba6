"""The vehicles beyond the Falcon in closed loop: every preset, every backend, random vehicles.

What the general model must give for any vehicle (issue: any 3-DOF vehicle):

* backstepping tracks each preset's scenario;
* the LMPC on every installed backend keeps the thrust box exactly and (12e) at every step,
  with a tracking MSE no worse than the admissible backstepping law's;
* over random vehicles (SPD inertia, damping, 3 to 8 thrusters, asymmetric bounds, scales
  from 1 to 1e6), the QP at the warm start is feasible and the applied thrust is certified.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import lmpc_cvx
import solvers
from lmpc_cvx import LMPC, Backstepping, VehicleModel, VehicleParameters, run_scenario, scenario, simulate
from lmpc_cvx.control.certify import CONTRACTION_RTOL
from lmpc_cvx.scenarios import VEHICLE_SCENARIOS, falcon_equivalent_R
from lmpc_cvx.sim import SimulationResult
from lmpc_cvx.thrust import ThrustBox
from lmpc_cvx.trajectory import Trajectory

NOMINAL = [names[0] for names in VEHICLE_SCENARIOS.values()]
DISTURBED = [names[1] for names in VEHICLE_SCENARIOS.values()]

#: the feasibility tolerance of a warm start in normalized thrusts: it is the clipped h_sat
#: (exactly inside the box) and satisfies (12e) with equality, up to the rounding of g (c + r w)
WARM_START_RTOL = 1e-9


def _in_box(thrust: np.ndarray, plant: object) -> bool:
    lower, upper = plant.thrust_lower, plant.thrust_upper  # type: ignore[attr-defined]
    return bool(np.all((thrust >= lower) & (thrust <= upper)))


def _contraction_violations(sc: lmpc_cvx.Scenario, result: SimulationResult, settings: dict) -> int:
    """Steps whose applied thrust violates (12e) against ``h_sat``, recomputed from the law itself."""
    law = Backstepping(sc.model, sc.trajectory, Kp=settings.get("Kp", 1.0), Kd=settings.get("Kd", 1.0))
    box = ThrustBox.of_model(sc.model)
    bad = 0
    for k, u in enumerate(result.thrust):
        h, g = law.auxiliary(result.x[k], float(result.t[k]))
        tol = CONTRACTION_RTOL * float(np.abs(g) @ box.reach)
        bad += int(g @ (u - box.clip(h)) > tol)
    return bad


@pytest.mark.parametrize("name", NOMINAL + DISTURBED)
def test_backstepping_tracks_each_presets_scenario(name: str) -> None:
    """The saturated law (admissible thrust) brings the position error down to a few % of the offset."""
    sc = scenario(name)
    result = run_scenario(sc, "backstepping-sat")
    assert _in_box(result.thrust, sc.plant)
    error = np.hypot(*(result.x[:, :2] - result.reference[:, :2]).T)
    last = error[-len(error) // 4 :]
    # the last quarter of the run: nominal within 10 % of the initial offset (measured 1.8 % and
    # 2.8 %); a constant disturbance leaves backstepping an offset (no integral action, the
    # paper's point), measured 30 % (BlueROV2) and 1 % (vessel), so 50 % there
    bound = 0.5 if name.endswith("-disturbed") else 0.1
    assert np.max(last) < bound * error[0], (error[0], np.max(last))
    assert np.max(error) <= error[0] * (1.0 + 1e-9)


@pytest.mark.parametrize("backend", solvers.available_backends())
@pytest.mark.parametrize("name", DISTURBED)
def test_lmpc_keeps_the_box_and_the_contraction_on_every_backend(name: str, backend: str) -> None:
    """Every step: lower <= u <= upper exactly, (12e) recomputed from the law, no fallback."""
    sc = scenario(name)
    result = run_scenario(sc, "lmpc", backend=backend, steps=40)
    assert _in_box(result.thrust, sc.plant)
    assert all(r.solver is not None and r.solver.contraction_satisfied for r in result.records)
    assert _contraction_violations(sc, result, sc.settings) == 0
    assert result.fallbacks == {}, [(r.t, r.fallback_reason, r.solver.message) for r in result.records if r.solver]


@pytest.mark.parametrize("name", NOMINAL + DISTURBED)
def test_lmpc_tracks_no_worse_than_backstepping(name: str) -> None:
    """Whole runs: the LMPC's MSE is at most the admissible backstepping law's, on every axis.

    The admissible law is ``h_sat`` (the unsaturated ``h`` when it stays inside the box, as it
    does for the BlueROV2; for the vessel ``h`` asks up to 17 times the thrust it has).
    """
    sc = scenario(name)
    lmpc = run_scenario(sc, "lmpc", backend="daqp")
    bsc = run_scenario(sc, "backstepping-sat")
    assert _in_box(lmpc.thrust, sc.plant) and lmpc.fallbacks == {}
    for axis in ("x", "y", "psi"):
        assert lmpc.mse[axis] <= bsc.mse[axis], (axis, lmpc.mse, bsc.mse)


def test_results_of_a_six_thruster_vessel_round_trip_through_json(tmp_path: object) -> None:
    sc = scenario("supply-vessel-sine")
    result = run_scenario(sc, "lmpc", backend="daqp", steps=8)
    assert result.thrust.shape == (8, 6)
    path = result.to_json(tmp_path / "vessel.json")  # type: ignore[operator]
    assert len(json.loads(path.read_text())["thrust"][0]) == 6
    back = SimulationResult.from_json(path)
    np.testing.assert_array_equal(back.thrust, result.thrust)
    np.testing.assert_array_equal(back.x, result.x)


def test_a_controller_for_another_vehicle_is_refused_by_simulate() -> None:
    sc = scenario("supply-vessel-sine")
    falcon = scenario("paper-case1")
    ctrl = LMPC(falcon.model, sc.trajectory, "daqp")
    with pytest.raises(lmpc_cvx.InvalidArgumentError, match="commands 4 thrusters but the plant"):
        simulate(sc.plant, ctrl, sc.trajectory, sc.x0, 3, dt=1.0)


# --- random vehicles ------------------------------------------------------------------------------
def wide_random_vehicle(rng: np.random.Generator) -> VehicleParameters:
    """SPD coupled inertia, damping with a positive-definite symmetric part, n in 3..8, asymmetric bounds.

    The inertia scale runs from 1 to 1e6 kg and the thrust scale independently from 1 N to 1e6 N.
    """
    n = int(rng.integers(3, 9))
    mass = 10.0 ** rng.uniform(0, 6)
    A = rng.normal(size=(3, 3))
    M_rigid = mass * (A @ A.T + 2.0 * np.eye(3))
    C = rng.normal(size=(3, 3))
    M_added = 0.5 * mass * (C @ C.T)
    D_linear = mass * rng.uniform(0.05, 1.0) * (np.eye(3) + 0.2 * rng.normal(size=(3, 3)))
    while np.linalg.matrix_rank(B := rng.normal(size=(3, n))) < 3:
        pass
    thrust = 10.0 ** rng.uniform(0, 6)
    upper = thrust * rng.uniform(0.5, 2.0, n)
    return VehicleParameters(
        name="random",
        M_rigid=M_rigid,
        M_added=M_added,
        D_linear=D_linear,
        D_quadratic=mass * rng.uniform(0.0, 1.0, 3),
        B=B,
        thrust_lower=-upper * rng.uniform(0.3, 1.0, n),
        thrust_upper=upper,
        coriolis=bool(rng.integers(0, 2)),
    )


@pytest.mark.parametrize("seed", range(24))
def test_random_vehicles_warm_start_is_feasible_and_thrust_is_certified(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    model = VehicleModel(wide_random_vehicle(rng))
    trajectory = Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5)
    form = ("condensed", "sparse")[seed % 2]
    backend = ("daqp" if form == "condensed" else "piqp", "clarabel", "osqp")[seed % 3]  # DAQP: condensed only
    ctrl = LMPC(model, trajectory, backend, form=form, R=falcon_equivalent_R(model), horizon=int(rng.integers(1, 9)))
    box = ctrl.box
    for step in range(4):
        t = float(rng.uniform(0.0, 20.0))
        x = np.concatenate((trajectory.p(t) + rng.normal(0, 0.5, 2), [rng.normal(0, 0.5)], rng.normal(0, 0.3, 3)))
        ref = ctrl.reference(t)
        contraction, h_sat = ctrl.contraction_at(x, t, ref)
        lin = ctrl.linearization(x, ref)
        qp = ctrl.build(x, lin, contraction)
        z0 = ctrl.builder.initial_point(lin)
        # the warm start is a feasible point of the QP: inside the box and on the (12e) half-space
        scale = max(1.0, float(np.max(np.abs(qp.A.toarray() if hasattr(qp.A, "toarray") else qp.A))))
        assert qp.primal_residual(z0) <= WARM_START_RTOL * scale * max(1.0, float(np.max(np.abs(z0)))), step
        thrust, record = ctrl.control(t, x)
        assert box.contains(thrust), (thrust, box)
        assert record.solver is not None and record.solver.contraction_satisfied
        assert contraction.violation(thrust) <= CONTRACTION_RTOL * contraction.scale(box)
        assert np.array_equal(h_sat, box.clip(h_sat))


@pytest.mark.parametrize(
    "script, figure", [("custom_vehicle.py", "thrusts.png"), ("quickstart.py", "position_error.png")]
)
def test_examples_run_end_to_end(script: str, figure: str, tmp_path: Path) -> None:
    """The examples are complete programs: they run in a fresh interpreter and exit 0, and
    write their figure into ``<name>-figures/`` of the working directory, saying where."""
    import subprocess
    import sys

    pytest.importorskip("matplotlib", reason="the examples draw figures (pip install 'lmpc-cvx[plots]')")
    path = Path(__file__).resolve().parents[1] / "examples" / script
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run(
        [sys.executable, str(path)], capture_output=True, text=True, timeout=600, cwd=tmp_path, env=env
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "MSE" in done.stdout
    written = Path(f"{Path(script).stem}-figures") / figure
    assert (tmp_path / written).stat().st_size > 10_000
    assert f"wrote {written}" in done.stdout


def test_reproduce_runs_a_presets_scenario_with_its_own_figures(tmp_path: object) -> None:
    """A scenario the paper has no figure of gets figures named after it, one panel per thruster."""
    pytest.importorskip("matplotlib", reason="the figures need matplotlib (pip install 'lmpc-cvx[plots]')")
    from lmpc_cvx.experiments.reproduce import reproduce

    reproduce(tmp_path, scenarios=["supply-vessel-sine"], steps=5, progress=False, echo=lambda _: None)
    names = sorted(p.name for p in tmp_path.iterdir())  # type: ignore[attr-defined]
    assert "supply-vessel-sine_thrusts.png" in names and "supply-vessel-sine-lmpc.json" in names
    run = SimulationResult.from_json(tmp_path / "supply-vessel-sine-lmpc.json")  # type: ignore[operator]
    assert run.thrust.shape == (5, 6)
