"""The nonlinear MPC reference (problem (12) solved by IPOPT / CasADi's SQP)."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

casadi = pytest.importorskip(
    "casadi", reason="the nonlinear MPC reference needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]'"
)

import solvers  # noqa: E402
from lmpc_cvx import (  # noqa: E402
    Backstepping,
    FalconModel,
    InvalidArgumentError,
    SimulationResult,
    Trajectory,
    UnknownNameError,
    VehicleModel,
    make_controller,
    run_scenario,
    scenario,
    simulate,
    vehicle,
)
from lmpc_cvx.control.base import STATUS_FALLBACK, STATUS_OK  # noqa: E402
from lmpc_cvx.control.certify import CONTRACTION_RTOL, FallbackReason, certify  # noqa: E402
from lmpc_cvx.control.lmpc import LMPC  # noqa: E402
from lmpc_cvx.control.nmpc import METHODS, NMPC  # noqa: E402
from lmpc_cvx.formulation import stage_weights, tracking_error  # noqa: E402
from lmpc_cvx.thrust import ThrustBox  # noqa: E402
from tests.test_theory import random_vehicle  # noqa: E402

DISTURBED = ["paper-case1-disturbed", "paper-case2-disturbed"]
QP_BACKENDS = [b for b in ("clarabel", "osqp") if b in solvers.available_backends()]
#: states along the closed loop where the solvers are compared: the saturated start, the
#: transient and the steady tracking
PROBE_STEPS = (0, 1, 3, 10, 40, 150)

#: IPOPT and sqpmethod solve the same NLP to a KKT tolerance of 1e-8 (IPOPT: on its
#: gradient-scaled problem; sqpmethod: on the unscaled one, converging quadratically). At
#: the probe states the first thrusts then agree to <= 6.2e-4 N (measured; IPOPT against
#: IPOPT at tol 1e-12: <= 6.2e-4 N, sqpmethod against it: <= 5e-8 N). 5e-3 N keeps an 8x
#: margin and is 1e-5 of u_max, while the LMPC's first thrust differs from the NLP's by up
#: to 60 N at the same states: a formulation difference (another local optimum, a wrong
#: weight or model term) would show.
THRUST_ATOL = 5e-3
#: relative agreement of the two solvers' optimal objectives (measured <= 2e-9)
OBJECTIVE_RTOL = 1e-7


@cache
def nmpc_run(name: str) -> SimulationResult:
    sc = scenario(name)
    return run_scenario(name, NMPC(sc.model, sc.trajectory))


@cache
def lmpc_run(name: str) -> SimulationResult:
    if not QP_BACKENDS:
        pytest.skip("the LMPC comparison needs the clarabel or osqp QP backend")
    sc = scenario(name)
    return run_scenario(name, LMPC(sc.model, sc.trajectory, backend=QP_BACKENDS[0]))


def nonlinear_cost(model: FalconModel, x0: np.ndarray, x_ref: np.ndarray, thrusts: np.ndarray, ctrl) -> float:
    """(12a) of a thrust sequence, rolled on the nonlinear model (heading error wrapped)."""
    W = stage_weights(ctrl.weights, len(thrusts))
    x, J = np.asarray(x0, dtype=float), 0.0
    for k, u in enumerate(thrusts):
        x = model.step(x, u, ctrl.dt, integrator=ctrl.integrator)
        e = tracking_error(x, x_ref[k + 1])
        J += float(e @ W[k] @ e + u @ ctrl.weights.R @ u)
    return J


# --- closed loop: certified, no fallbacks, at least as good as the LMPC -------------------------------
@pytest.mark.parametrize("name", DISTURBED)
def test_closed_loop_is_certified_and_never_falls_back(name: str) -> None:
    result = nmpc_run(name)
    sc = scenario(name)
    assert result.steps == sc.steps and result.controller == "nmpc" and result.backend is None
    assert result.fallbacks == {}
    assert np.all(np.abs(result.thrust) <= 500.0)
    # (12e) recomputed independently of the records, at every recorded state
    law = Backstepping(sc.model, sc.trajectory)
    for k, thrust in enumerate(result.thrust):
        h, g = law.auxiliary(result.x[k], result.t[k])
        h_sat = np.clip(h, -500.0, 500.0)
        tol = CONTRACTION_RTOL * np.abs(g).sum() * 500.0
        assert g @ (thrust - h_sat) <= tol, (k, g @ (thrust - h_sat), tol)
    for record in result.records:
        assert record.status == STATUS_OK and record.fallback_reason is None
        assert record.solver.solver == "ipopt" and record.solver.status == "Solve_Succeeded"
        assert set(record.phases_s) == {"warm_start", "build", "solve", "certify"}
    # every step after the first reuses the previous multipliers
    assert [r.solver.warm_started for r in result.records] == [False] + [True] * (sc.steps - 1)


@pytest.mark.parametrize("name", DISTURBED)
def test_mse_is_within_5_percent_of_the_lmpc_or_better(name: str) -> None:
    nmpc, lmpc = nmpc_run(name), lmpc_run(name)
    for axis in ("x", "y", "psi"):
        assert nmpc.mse[axis] <= 1.05 * lmpc.mse[axis], (axis, nmpc.mse[axis], lmpc.mse[axis])


# --- the NLP itself -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", DISTURBED)
def test_ipopt_and_sqpmethod_agree_on_the_first_thrust(name: str) -> None:
    sc, run = scenario(name), nmpc_run(name)
    ipopt = NMPC(sc.model, sc.trajectory, method="ipopt")
    sqp = NMPC(sc.model, sc.trajectory, method="sqpmethod")
    assert sqp.method == "sqpmethod" and sqp.backend is None
    for k in PROBE_STEPS:
        ipopt.reset()
        u_i, rec_i = ipopt.control(run.t[k], run.x[k])
        u_s, rec_s = sqp.control(run.t[k], run.x[k])
        assert rec_i.status == STATUS_OK and rec_s.status == STATUS_OK, (k, rec_i.info, rec_s.info)
        assert rec_s.solver.solver == "sqpmethod" and rec_s.solver.status == "Solve_Succeeded"
        np.testing.assert_allclose(u_i, u_s, rtol=0, atol=THRUST_ATOL, err_msg=f"step {k}")
        assert rec_i.solver.objective == pytest.approx(rec_s.solver.objective, rel=OBJECTIVE_RTOL)


@pytest.mark.parametrize("name", DISTURBED)
def test_nlp_optimum_is_no_worse_than_the_lmpc_plan_on_the_nonlinear_model(name: str) -> None:
    if not QP_BACKENDS:
        pytest.skip("needs the clarabel or osqp QP backend")
    sc, run = scenario(name), nmpc_run(name)
    lmpc = LMPC(sc.model, sc.trajectory, backend=QP_BACKENDS[0])
    nmpc = NMPC(sc.model, sc.trajectory)
    for k in PROBE_STEPS:
        t, x = run.t[k], run.x[k]
        # the LMPC's QP plan at this state, made exactly feasible for (12): box, then (12e) on u_0
        ref = lmpc.reference(t)
        contraction, h_sat = lmpc.contraction_at(x, t, ref)
        lin = lmpc.linearization(x, ref)
        solution = lmpc.solver.solve(lmpc.build(x, lin, contraction))
        plan = np.clip(lmpc.builder.thrusts(solution.x), -500.0, 500.0)
        plan[0], _, _ = certify(plan[0], contraction, h_sat, lmpc.u_max)
        j_lmpc = nonlinear_cost(sc.model, x, ref.state, plan, lmpc)

        nmpc.reset()
        _, record = nmpc.control(t, x)
        assert record.status == STATUS_OK
        thrusts = nmpc.plan.thrusts
        j_nmpc = nonlinear_cost(sc.model, x, ref.state, thrusts, nmpc)
        # the NLP's objective is the cost of its plan on the nonlinear model (dynamics to 1e-9)
        assert record.solver.objective == pytest.approx(j_nmpc, rel=1e-8)
        # a feasible point cannot beat the optimum; the slack is IPOPT's tolerance (relative
        # accuracy of its optimum measured <= 1.2e-8), the measured gap is >= 3.6e-6 relative
        assert j_nmpc <= j_lmpc * (1.0 + 2e-8), (k, j_nmpc, j_lmpc)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_prediction_model_is_the_models_discrete_step(integrator: str, rng: np.random.Generator) -> None:
    model = FalconModel()
    ctrl = NMPC(model, Trajectory.sine(), integrator=integrator)
    for _ in range(5):
        x = rng.uniform(-1, 1, 6) * np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5])
        u = rng.uniform(-500, 500, 4)
        got = np.asarray(ctrl.step_function(x, u / 500.0)).ravel()
        np.testing.assert_allclose(got, model.step(x, u, 0.1, integrator=integrator), rtol=1e-13, atol=1e-13)


# --- any vehicle: the general model, asymmetric boxes, n != 4 thrusters ------------------------------
def full_vehicle(coriolis: bool) -> VehicleModel:
    """A vehicle with a full M and D_linear, 5 thrusters and asymmetric, unequal bounds (fixed seed)."""
    return random_vehicle(np.random.default_rng(7), coriolis=coriolis)


def general_vehicle(name: str) -> VehicleModel:
    if name.startswith("full"):
        return full_vehicle(coriolis=name == "full")
    return VehicleModel(vehicle(name))


def falcon_equivalent_R(model: VehicleModel) -> np.ndarray:
    """``R_i = 1e-4 (500 / r_i)^2``: ``diag(r) R diag(r)`` is the Falcon's ``25 I``."""
    return np.diag(1e-4 * (500.0 / ThrustBox.of_model(model).radius) ** 2)


#: (state scale, dt) of each vehicle's random states in the prediction-model test
STATE_SCALES = {
    "bluerov2-heavy": (np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5]), 0.1),
    "supply-vessel": (np.array([300.0, 300.0, np.pi, 5.0, 2.0, 0.05]), 1.0),
    "falcon": (np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5]), 0.1),
    "full": (np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5]), 0.1),
    "full-no-coriolis": (np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5]), 0.1),
}


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("name", list(STATE_SCALES))
def test_prediction_model_is_the_general_models_discrete_step(
    name: str, integrator: str, rng: np.random.Generator
) -> None:
    """``F(x, w) = model.step(x, c + r w)`` for the general model (full M, C(nu), D, n thrusters)."""
    model = general_vehicle(name)
    scale, dt = STATE_SCALES[name]
    ctrl = NMPC(model, Trajectory.sine(), integrator=integrator, dt=dt)
    box = ctrl.box
    assert box == ThrustBox(model.thrust_lower, model.thrust_upper) and ctrl.n_thrusters == model.n_thrusters
    assert ctrl.step_function.size1_in("w") == model.n_thrusters
    for _ in range(10):
        x = rng.uniform(-1.0, 1.0, 6) * scale
        w = rng.uniform(-1.0, 1.0, box.n)
        got = np.asarray(ctrl.step_function(x, w)).ravel()
        expected = model.step(x, box.thrust(w), dt, integrator=integrator)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(expected))))


@pytest.mark.parametrize("name", ["falcon", "falcon-perturbed", "full", "full-no-coriolis", "supply-vessel"])
def test_symbolic_dynamics_is_the_numpy_models(name: str, rng: np.random.Generator) -> None:
    """The one CasADi model of eq. (6) is ``VehicleModel.dynamics`` at random states, thrusts and disturbances."""
    from lmpc_cvx.vehicles.symbolic import symbolic_dynamics

    if name.startswith("falcon"):
        model: VehicleModel = FalconModel(hydro_error=0.3 if name == "falcon-perturbed" else 0.0)
        scale = STATE_SCALES["falcon"][0]
    else:
        model = general_vehicle(name)
        scale = STATE_SCALES[name][0]
    x, u, d = casadi.SX.sym("x", 6), casadi.SX.sym("u", model.n_thrusters), casadi.SX.sym("d", 3)
    f = casadi.Function("f", [x, u, d], [symbolic_dynamics(model, x, casadi.mtimes(casadi.DM(model.B), u) + d)])
    box = ThrustBox.of_model(model)
    for _ in range(20):
        xk = rng.uniform(-1.0, 1.0, 6) * scale
        uk = box.thrust(rng.uniform(-1.0, 1.0, box.n))
        dk = rng.uniform(-1.0, 1.0, 3) * np.abs(model.B).sum(axis=1) * box.radius.max() * 0.1
        expected = model.dynamics(xk, uk, dk)
        got = np.asarray(f(xk, uk, dk)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(expected))))


def test_asymmetric_box_is_normalized_about_its_center() -> None:
    """The NLP variables are ``w = (u - c) / r``; the plan's thrusts are ``c + r w``."""
    model = VehicleModel(vehicle("bluerov2-heavy"))
    ctrl = NMPC(model, Trajectory.sine(speed=0.3, amplitude=1.0, omega=0.3), R=falcon_equivalent_R(model))
    box = ctrl.box
    assert not box.symmetric and np.all(box.center > 0.0)
    N, n = ctrl.horizon, box.n
    x_bar = np.zeros((N + 1, 6))
    u_bar = np.tile(box.lower, (N, 1))
    z = ctrl.initial_point(x_bar, u_bar)
    assert z.shape == ((6 + n) * N,)
    np.testing.assert_allclose(z[6 * N :], -1.0, rtol=0, atol=1e-15)
    states, thrusts = ctrl.split(z)
    assert states.shape == (N, 6) and thrusts.shape == (N, n)
    np.testing.assert_allclose(thrusts, u_bar, rtol=1e-15, atol=1e-13)
    assert ctrl.solver.size1_in("p") == 6 + 6 * N + n + 1 and ctrl.solver.size1_in("x0") == (6 + n) * N


def test_asymmetric_box_objective_is_the_nonlinear_cost_up_to_a_constant() -> None:
    """With ``c != 0`` the thrust cost has a linear term and a constant ``N c^T R c``; the objective is (12a)."""
    model = VehicleModel(vehicle("bluerov2-heavy"))
    traj = Trajectory.sine(speed=0.3, amplitude=1.0, omega=0.3)
    ctrl = NMPC(model, traj, R=falcon_equivalent_R(model))
    c = ctrl.box.center
    x = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    for t in (0.0, 1.0):
        ctrl.reset()
        _, record = ctrl.control(t, x)
        assert record.status == STATUS_OK, record.info
        ref = ctrl.reference(t)
        j = nonlinear_cost(model, x, ref.state, ctrl.plan.thrusts, ctrl)
        constant = ctrl.horizon * float(c @ ctrl.weights.R @ c)
        assert constant > 0.0  # the NLP leaves it out; the recorded objective adds it back
        assert record.solver.objective == pytest.approx(j, rel=1e-8)
        x = ctrl.plan.states[1]


def vehicle_loop(
    name: str, method: str, circle: Callable[..., Trajectory]
) -> tuple[SimulationResult, NMPC, Backstepping]:
    """A short disturbed closed loop of a preset (30 % hydrodynamic error, a constant force)."""
    nominal = VehicleModel(vehicle(name))
    plant = VehicleModel(vehicle(name), hydro_error=0.3)
    if name == "bluerov2-heavy":  # a 0.3 m/s sinusoid, starting 0.5 m off; a 5 N force
        traj = Trajectory.sine(speed=0.3, amplitude=1.0, omega=0.3)
        x0, dt, force, options = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.1, 5.0, {}
    else:  # the 76 m vessel on a 200 m circle at 2 m/s, starting 10 m off; a 50 kN force
        traj = circle(200.0, 0.01)
        x0, dt, force, options = [210.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0], 1.0, 5e4, {"horizon": 10}
    ctrl = NMPC(nominal, traj, dt=dt, R=falcon_equivalent_R(nominal), method=method, **options)
    result = simulate(plant, ctrl, traj, x0, steps=VEHICLE_STEPS, dt=dt, disturbance=[force, force, 0.0])
    return result, ctrl, Backstepping(nominal, traj)


VEHICLE_STEPS = 25


@pytest.mark.parametrize(
    ("name", "method"), [("bluerov2-heavy", "ipopt"), ("bluerov2-heavy", "sqpmethod"), ("supply-vessel", "ipopt")]
)
def test_vehicle_closed_loop_stays_in_the_box_and_contracts(
    name: str, method: str, circle: Callable[..., Trajectory]
) -> None:
    result, ctrl, law = vehicle_loop(name, method, circle)
    box = ctrl.box
    assert result.steps == VEHICLE_STEPS and result.thrust.shape == (VEHICLE_STEPS, box.n)
    # every applied thrust inside its own (asymmetric) bounds, exactly
    assert np.all(result.thrust >= box.lower) and np.all(result.thrust <= box.upper)
    assert result.fallbacks == {}
    for k, record in enumerate(result.records):
        assert record.status == STATUS_OK, (k, record.info)
        assert record.solver.contraction_satisfied, (k, record.solver.contraction_margin)
        # (12e) recomputed independently of the records
        h, g = law.auxiliary(result.x[k], result.t[k])
        h_sat = box.clip(h)
        tol = CONTRACTION_RTOL * float(np.abs(g) @ box.reach)
        assert g @ (result.thrust[k] - h_sat) <= tol, (k, g @ (result.thrust[k] - h_sat), tol)
    # the tracking error shrinks from the offset start
    start, end = np.abs(result.x[0, :2] - result.reference[0, :2]), np.abs(result.x[-1, :2] - result.reference[-1, :2])
    assert np.linalg.norm(end) < 0.5 * np.linalg.norm(start)


def test_ipopt_and_sqpmethod_agree_on_an_asymmetric_box(circle: Callable[..., Trajectory]) -> None:
    """The cross-check of the general branch: both NLP methods, the BlueROV2's asymmetric box."""
    run, ipopt, _ = vehicle_loop("bluerov2-heavy", "ipopt", circle)
    sqp = NMPC(ipopt.model, ipopt.trajectory, R=ipopt.weights.R, method="sqpmethod")
    # measured: <= 1.1e-6 N and 7.5e-10 relative; 1e-5 of the thrusters' reach (4.4e-4 N)
    atol = 1e-5 * float(np.max(ipopt.box.reach))
    for k in (0, 1, 3, 10, 20):
        ipopt.reset()
        u_i, rec_i = ipopt.control(run.t[k], run.x[k])
        u_s, rec_s = sqp.control(run.t[k], run.x[k])
        assert rec_i.status == STATUS_OK and rec_s.status == STATUS_OK, (k, rec_i.info, rec_s.info)
        np.testing.assert_allclose(u_i, u_s, rtol=0, atol=atol, err_msg=f"step {k}")
        assert rec_i.solver.objective == pytest.approx(rec_s.solver.objective, rel=OBJECTIVE_RTOL)


def test_heading_reference_is_unwrapped_to_the_measured_branch() -> None:
    """Heading psi and psi + 2 pi are the same vehicle state: the same thrust, no full turn."""
    sc = scenario("paper-case2-disturbed")
    run = nmpc_run("paper-case2-disturbed")
    ctrl = NMPC(sc.model, sc.trajectory)
    k = 40
    t, x = run.t[k], run.x[k].copy()
    ref = ctrl.reference(t)
    for shift in (0.0, 2 * np.pi, -4 * np.pi):
        xs = x.copy()
        xs[2] += shift
        x_ref = ctrl.reference_states(xs, ref)
        assert np.all(np.abs(x_ref[:, 2] - xs[2]) <= np.pi)
    ctrl.reset()
    u0, _ = ctrl.control(t, x)
    x[2] += 2 * np.pi
    ctrl.reset()
    u1, _ = ctrl.control(t, x)
    np.testing.assert_allclose(u1, u0, rtol=0, atol=1e-6)


def test_contraction_false_drops_the_constraint() -> None:
    """At the second step of Case I (12e) is active: the plain MPC's answer violates it."""
    sc, run = scenario("paper-case1-disturbed"), nmpc_run("paper-case1-disturbed")
    t, x = run.t[1], run.x[1]
    lyapunov = NMPC(sc.model, sc.trajectory)
    plain = NMPC(sc.model, sc.trajectory, contraction=False)
    assert plain.solver.size1_out("g") == lyapunov.solver.size1_out("g") - 1 == 6 * 5
    contraction, _ = lyapunov.contraction_at(x, t)
    u_plain, rec_plain = plain.control(t, x)
    u_lyap, rec_lyap = lyapunov.control(t, x)
    assert rec_plain.status == rec_lyap.status == STATUS_OK
    assert contraction.violation(u_plain) > 1e-3 * contraction.scale(lyapunov.u_max)
    assert contraction.violation(u_lyap) <= CONTRACTION_RTOL * contraction.scale(lyapunov.u_max)


# --- failures never stop the loop -----------------------------------------------------------------------
def test_unconverged_solve_falls_back_to_h_sat_and_the_loop_goes_on() -> None:
    sc = scenario("paper-case1-disturbed")
    ctrl = NMPC(sc.model, sc.trajectory, solver_options={"ipopt": {"max_iter": 2}})
    result = run_scenario(sc, ctrl, steps=5)
    assert result.fallbacks.get(FallbackReason.NOT_SOLVED, 0) >= 1
    law = Backstepping(sc.model, sc.trajectory)
    for k, record in enumerate(result.records):
        if record.status == STATUS_FALLBACK:
            assert record.solver.status == "Maximum_Iterations_Exceeded"
            np.testing.assert_allclose(result.thrust[k], law.h_sat(result.x[k], result.t[k]), rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_infeasible_problem_falls_back(method: str) -> None:
    """The literal h(x) with a 50 N box: g u_0 <= g h(x) has no solution in the box."""
    sc = scenario("paper-case1-disturbed")
    ctrl = NMPC(sc.model, sc.trajectory, auxiliary="unsaturated", u_max=50.0, method=method)
    thrust, record = ctrl.control(0.0, sc.x0)
    assert record.status == STATUS_FALLBACK
    # IPOPT detects the infeasibility; the SQP's line search just stalls
    expected = FallbackReason.INFEASIBLE if method == "ipopt" else FallbackReason.NOT_SOLVED
    assert record.fallback_reason == expected, record.info
    # no thrust in the box satisfies (12e) with the literal h: the fallback is the box vertex that
    # makes dV2/dt as negative as it can be, -u_max sign(g)
    contraction, _ = ctrl.contraction_at(sc.x0, 0.0)
    np.testing.assert_array_equal(thrust, -50.0 * np.sign(contraction.g))
    assert ctrl.plan is None


def test_solver_exception_is_a_recorded_fallback() -> None:
    sc = scenario("paper-case1")
    ctrl = NMPC(sc.model, sc.trajectory)

    def broken(**_: object) -> None:
        raise RuntimeError("linear solver crashed")

    ctrl.solver = ctrl.cold_solver = broken
    thrust, record = ctrl.control(0.0, sc.x0)
    assert record.status == STATUS_FALLBACK and record.fallback_reason == FallbackReason.SOLVER_ERROR
    assert "linear solver crashed" in record.solver.message
    np.testing.assert_array_equal(thrust, ctrl.contraction_at(sc.x0, 0.0)[1])
    assert record.to_dict()["solver"]["status"] is None


# --- construction ---------------------------------------------------------------------------------------
def test_factory_builds_it_and_records_are_json_ready() -> None:
    sc = scenario("paper-case1")
    ctrl = make_controller("nmpc", sc.model, sc.trajectory, method="sqpmethod")
    assert isinstance(ctrl, NMPC) and ctrl.name == "nmpc" and ctrl.backend is None and ctrl.method == "sqpmethod"
    _, record = ctrl.control(0.0, sc.x0)
    data = record.to_dict()
    for key in ("status", "iterations", "objective", "solver", "contraction_margin"):
        assert key in data["solver"]
    assert data["solver"]["solver"] == "sqpmethod" and data["solver"]["iterations"] >= 1


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"horizon": 0}, InvalidArgumentError, "horizon"),
        ({"horizon": 2.5}, InvalidArgumentError, "horizon"),
        ({"dt": -0.1}, InvalidArgumentError, "dt"),
        ({"Q": np.ones(5)}, InvalidArgumentError, "Q"),
        ({"R": 0.0}, InvalidArgumentError, "R must be positive definite"),
        ({"P": -np.ones(6)}, InvalidArgumentError, "P must be positive semidefinite"),
        ({"Kp": -1.0}, InvalidArgumentError, "Kp"),
        ({"u_max": -500.0}, InvalidArgumentError, "u_max"),
        ({"u_max": [500.0, 500.0]}, InvalidArgumentError, "u_max"),
        ({"integrator": "midpoint"}, UnknownNameError, "integrator must be one of .*euler.*rk4"),
        ({"auxiliary": "clipped"}, UnknownNameError, "auxiliary must be one of .*saturated"),
        ({"method": "snopt"}, UnknownNameError, "method must be one of .*ipopt.*sqpmethod"),
        ({"solver_options": "fast"}, InvalidArgumentError, "solver_options"),
        ({"solver_options": {"no_such_option": 1}}, InvalidArgumentError, "solver_options"),
        ({"solver_options": {"ipopt.no_such_option": 1}}, InvalidArgumentError, "solver_options"),
        ({"method": "sqpmethod", "solver_options": {"qpsol": "no_such_qp"}}, InvalidArgumentError, "solver_options"),
    ],
)
def test_bad_options_name_the_argument(options: dict, error: type, match: str) -> None:
    sc = scenario("paper-case1")
    with pytest.raises(error, match=match):
        NMPC(sc.model, sc.trajectory, **options)


def test_bad_model_is_rejected() -> None:
    with pytest.raises(InvalidArgumentError, match="model must be a VehicleModel"):
        NMPC("falcon", Trajectory.sine())  # type: ignore[arg-type]
