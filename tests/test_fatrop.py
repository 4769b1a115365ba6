"""The NMPC on fatrop: the same problem (12) as IPOPT's, in the stage-wise layout, and its failures."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

casadi = pytest.importorskip(
    "casadi", reason="the nonlinear MPC reference needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]'"
)
if not casadi.has_nlpsol("fatrop"):  # pragma: no cover - CasADi >= 3.7 ships it
    pytest.skip("this CasADi has no fatrop plugin", allow_module_level=True)

from lmpc_cvx import Backstepping, InvalidArgumentError, SimulationResult, run_scenario, scenario  # noqa: E402
from lmpc_cvx.control.base import STATUS_FALLBACK, STATUS_OK  # noqa: E402
from lmpc_cvx.control.certify import FallbackReason  # noqa: E402
from lmpc_cvx.control.nlp import (  # noqa: E402
    FATROP_EXCEPTION,
    FATROP_FLAGS,
    STATUS_REASONS,
    fatrop_status,
    horizon_nlp,
    nlp_rejection,
)
from lmpc_cvx.control.nmpc import METHODS, NMPC  # noqa: E402
from lmpc_cvx.control.stages import (  # noqa: E402
    FATROP_OPTION_KINDS,
    Blocked,
    Stagewise,
    _library_kind,
    objective_scale,
    stage_nlp,
)

#: the Falcon and another preset (the BlueROV2's thrusts are ~40 N, the Falcon's 500 N)
SCENARIOS = ["paper-case1-disturbed", "bluerov2-sine-disturbed"]
#: N = 5 (the paper's) and a longer horizon
HORIZONS = [5, 20]
#: states along IPOPT's closed loop where the two solvers are compared
PROBE_STEPS = (0, 1, 3, 10, 25)
#: Both solvers stop at a KKT tolerance of 1e-8 on the same gradient-scaled problem (fatrop's
#: cost carries IPOPT's scale). IPOPT's first thrust at tol 1e-8 lies within 6.2e-4 N = 1.2e-6 of
#: the half-width r of its answer at tol 1e-12 (tests/test_nmpc.py), so two answers that close to
#: the optimum agree to ~2.5e-6 r; 1e-5 r (5e-3 N on the Falcon, the IPOPT-sqpmethod cross-check's
#: THRUST_ATOL) keeps a 4x margin. Measured: <= 1.4e-8 r at these states.
THRUST_RTOL_OF_RADIUS = 1e-5
#: relative agreement of the optimal objectives (measured <= 1.7e-8)
OBJECTIVE_RTOL = 1e-7
#: closed-loop MSE of fatrop against IPOPT's (measured: equal to 0.1 %)
MSE_RTOL = 0.03


def _options(name: str, horizon: int) -> dict:
    return {**scenario(name).controller_options("nmpc"), "horizon": horizon}


@cache
def ipopt_run(name: str, horizon: int, steps: int) -> SimulationResult:
    sc = scenario(name)
    return run_scenario(sc, NMPC(sc.model, sc.trajectory, **_options(name, horizon)), steps=steps)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("horizon", HORIZONS)
def test_fatrop_reaches_ipopts_optimum(name: str, horizon: int) -> None:
    sc, run = scenario(name), ipopt_run(name, horizon, max(PROBE_STEPS) + 1)
    ipopt = NMPC(sc.model, sc.trajectory, **_options(name, horizon))
    fatrop = NMPC(sc.model, sc.trajectory, method="fatrop", **_options(name, horizon))
    assert isinstance(fatrop.layout, Stagewise) and type(ipopt.layout) is Blocked
    for k in PROBE_STEPS:
        ipopt.reset()
        u_i, rec_i = ipopt.control(run.t[k], run.x[k])
        u_f, rec_f = fatrop.control(run.t[k], run.x[k])
        assert rec_i.status == STATUS_OK and rec_f.status == STATUS_OK, (k, rec_f.solver.status)
        assert rec_f.solver.solver == "fatrop" and rec_f.solver.status == "Success"
        assert not rec_f.solver.warm_started  # the rollout only: fatrop takes no multipliers
        np.testing.assert_allclose(u_f, u_i, rtol=0, atol=THRUST_RTOL_OF_RADIUS * fatrop.box.radius.min())
        assert rec_f.solver.objective == pytest.approx(rec_i.solver.objective, rel=OBJECTIVE_RTOL)
        # the plan: the measured state first, then fatrop's X_1 .. X_N
        assert fatrop.plan is not None and np.array_equal(fatrop.plan.states[0], run.x[k])


def test_short_closed_loop_tracks_like_ipopt() -> None:
    name, steps = "paper-case1-disturbed", 60
    sc = scenario(name)
    fatrop = run_scenario(sc, NMPC(sc.model, sc.trajectory, method="fatrop", **_options(name, 5)), steps=steps)
    ipopt = ipopt_run(name, 5, steps)
    assert fatrop.fallbacks == {} and fatrop.controller == "nmpc"
    assert {r.solver.solver for r in fatrop.records} == {"fatrop"}
    for axis in ("x", "y", "psi"):
        assert fatrop.mse[axis] == pytest.approx(ipopt.mse[axis], rel=MSE_RTOL), axis


def test_the_stagewise_nlp_is_ipopts_nlp_reordered(rng: np.random.Generator) -> None:
    """At the same point the two NLPs have the same cost (times the scale) and the same constraints."""
    sc = scenario("bluerov2-sine")  # a vehicle other than the Falcon, its own thrusters
    ctrl = NMPC(sc.model, sc.trajectory, method="fatrop", horizon=4)
    args = (casadi, ctrl.model, ctrl.weights, ctrl.box, 4, ctrl.dt, ctrl.integrator, True)
    blocked_nlp, _, (lbx_b, ubx_b, lbg_b, ubg_b) = horizon_nlp(*args)
    staged = stage_nlp(*args)
    n, blocked, stagewise = ctrl.n_thrusters, Blocked(4, ctrl.n_thrusters), Stagewise(4, ctrl.n_thrusters)
    x_bar, w_bar = rng.normal(size=(5, 6)), rng.uniform(-1, 1, size=(4, n))
    p = rng.normal(size=6 + 4 * 6 + n + 1)
    p[:6] = x_bar[0]
    scale = 0.25
    evaluate = casadi.Function("b", [blocked_nlp["x"], blocked_nlp["p"]], [blocked_nlp["f"], blocked_nlp["g"]])
    evaluate_s = casadi.Function("s", [staged.nlp["x"], staged.nlp["p"]], [staged.nlp["f"], staged.nlp["g"]])
    f_b, g_b = (np.asarray(v).reshape(-1) for v in evaluate(blocked.point(x_bar, w_bar), p))
    f_s, g_s = (np.asarray(v).reshape(-1) for v in evaluate_s(stagewise.point(x_bar, w_bar), np.append(p, scale)))
    assert f_s[0] == pytest.approx(scale * f_b[0], rel=1e-12)
    # stage-wise rows: dynamics 0, (12e), dynamics 1 .. N-1; blocked: dynamics 0 .. N-1, (12e)
    order = np.r_[0:6, 24, 6:24]
    np.testing.assert_allclose(g_s, g_b[order], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(staged.bounds[2], lbg_b[order])
    np.testing.assert_array_equal(staged.equality, [True] * 6 + [False] + [True] * 18)
    lbx, ubx = stagewise.bounds(staged.bounds[0], staged.bounds[1], x_bar[0])
    np.testing.assert_array_equal(lbx[stagewise.initial], x_bar[0])
    np.testing.assert_array_equal(ubx[stagewise.initial], x_bar[0])
    np.testing.assert_array_equal(lbx[stagewise.thrusts], lbx_b[blocked.thrusts])
    assert np.all(np.isinf(lbx[stagewise.states])) and np.all(np.isinf(ubx[stagewise.states]))
    states, thrusts = stagewise.split(stagewise.point(x_bar, w_bar))
    np.testing.assert_array_equal(states, x_bar[1:])
    np.testing.assert_array_equal(thrusts, w_bar)


def test_objective_scale_is_ipopts_gradient_based_rule() -> None:
    assert objective_scale(np.array([3.0, -50.0])) == 1.0
    assert objective_scale(np.array([1.0, -400.0])) == pytest.approx(0.25)
    assert objective_scale(np.array([1e12])) == 1e-8
    assert objective_scale(np.array([])) == 1.0


# --- failures: recorded fallbacks, the loop goes on -------------------------------------------------
def test_unconverged_solve_falls_back_and_the_loop_goes_on() -> None:
    sc = scenario("paper-case1-disturbed")
    ctrl = NMPC(sc.model, sc.trajectory, method="fatrop", solver_options={"fatrop": {"max_iter": 2}})
    result = run_scenario(sc, ctrl, steps=4)
    assert result.steps == 4 and result.fallbacks == {FallbackReason.NOT_SOLVED: 4}
    law = Backstepping(sc.model, sc.trajectory)
    for k, record in enumerate(result.records):
        assert record.status == STATUS_FALLBACK and record.solver.status == "MaxIterExceeded"
        np.testing.assert_allclose(result.thrust[k], law.h_sat(result.x[k], result.t[k]), rtol=0, atol=1e-9)
    assert ctrl.plan is None


def test_solver_exception_is_a_recorded_fallback() -> None:
    sc = scenario("paper-case1")
    ctrl = NMPC(sc.model, sc.trajectory, method="fatrop")

    def broken(**_: object) -> None:
        raise RuntimeError("Fatrop option not supported: tol_typo")

    ctrl.solver = ctrl.cold_solver = broken
    thrust, record = ctrl.control(0.0, sc.x0)
    assert record.status == STATUS_FALLBACK and record.fallback_reason == FallbackReason.SOLVER_ERROR
    assert "tol_typo" in record.solver.message
    np.testing.assert_array_equal(thrust, ctrl.contraction_at(sc.x0, 0.0)[1])


@pytest.mark.parametrize(
    ("stats", "status", "reason"),
    [
        ({"return_status": 0, "fatrop": {"return_flag": 0}}, "Success", None),
        ({"return_status": 1, "fatrop": {"return_flag": 2}}, "StopAtAcceptablePoint", None),
        ({"return_status": 1, "fatrop": {"return_flag": 1}}, "MaxIterExceeded", FallbackReason.NOT_SOLVED),
        ({"return_status": 1, "fatrop": {"return_flag": 3}}, "LocalInfeasibility", FallbackReason.INFEASIBLE),
        ({"return_status": 1, "fatrop": {"return_flag": 4}}, "LineSearchFailed", FallbackReason.NOT_SOLVED),
        ({"return_status": 1, "fatrop": {"return_flag": 5}}, "ErrorInStepComputation", FallbackReason.SOLVER_ERROR),
        ({"return_status": 1, "fatrop": {"return_flag": 6}}, "Unknown", FallbackReason.NOT_SOLVED),
        ({"return_status": -1, "fatrop": {"return_flag": 0}}, FATROP_EXCEPTION, FallbackReason.SOLVER_ERROR),
        ({"return_status": 1, "fatrop": {"return_flag": 42}}, "return_flag 42", FallbackReason.NOT_SOLVED),
        ({"return_status": 1}, "return_flag None", FallbackReason.NOT_SOLVED),
    ],
)
def test_every_fatrop_status_has_its_fallback_reason(stats: dict, status: str, reason: str | None) -> None:
    success, name = fatrop_status(stats)
    assert name == status
    assert nlp_rejection(success, name) == reason
    assert set(FATROP_FLAGS) <= set(STATUS_REASONS)


# --- construction ----------------------------------------------------------------------------------
def test_fatrop_is_a_method() -> None:
    assert "fatrop" in METHODS
    sc = scenario("paper-case1")
    ctrl = NMPC(sc.model, sc.trajectory, method="fatrop")
    assert ctrl.method == "fatrop" and ctrl.solver is ctrl.cold_solver and ctrl.dual_warm_start is False
    assert ctrl.solver_options["structure_detection"] == "auto" and ctrl.solver_options["fatrop"]["tol"] == 1e-8
    assert repr(ctrl).startswith("NMPC(method='fatrop'")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"solver_options": {"fatrop": {"tol_typo": 1e-6}}}, "fatrop has no option 'tol_typo'"),
        ({"solver_options": {"fatrop.no_such_option": 1}}, "fatrop has no option 'no_such_option'"),
        ({"solver_options": {"fatrop": {"max_iter": 2.5}}}, "'max_iter' must be an integer"),
        ({"solver_options": {"fatrop": {"max_iter": True}}}, "'max_iter' must be an integer"),
        ({"solver_options": {"fatrop": {"tol": "tight"}}}, "'tol' must be a real number"),
        ({"solver_options": {"fatrop": {"linsol_it_ref": 1}}}, "'linsol_it_ref' must be a boolean"),
        ({"solver_options": {"fatrop": 3}}, "solver_options\\['fatrop'\\] must be a dict"),
        ({"solver_options": {"no_such_option": 1}}, "solver_options rejected by casadi.nlpsol\\('fatrop'\\)"),
        ({"dual_warm_start": True}, "dual_warm_start: fatrop takes no initial multipliers"),
    ],
)
def test_bad_fatrop_options_name_the_argument(options: dict, match: str) -> None:
    sc = scenario("paper-case1")
    with pytest.raises(InvalidArgumentError, match=match):
        NMPC(sc.model, sc.trajectory, method="fatrop", **options)


def test_the_option_table_is_the_shipped_fatrops() -> None:
    ask = _library_kind()
    if ask is None:  # pragma: no cover - depends on the build
        pytest.skip("fatrop's library is not next to CasADi's")
    for name, kind in FATROP_OPTION_KINDS.items():
        assert ask(name.encode()) == kind, name
    assert ask(b"no_such_option") == -1


def test_the_command_line_runs_it(tmp_path, capsys) -> None:
    from lmpc_cvx.cli import main

    path = tmp_path / "run.json"
    argv = ["simulate", "--scenario", "paper-case1", "--controller", "nmpc", "--method", "fatrop"]
    assert main([*argv, "--horizon", "8", "--steps", "3", "--json", str(path), "--quiet"]) == 0
    result = SimulationResult.from_json(path)
    assert result.controller == "nmpc" and result.steps == 3 and result.fallbacks == {}
    assert [r.solver.solver for r in result.records] == ["fatrop"] * 3
    assert "controller nmpc, 3 steps" in capsys.readouterr().out
