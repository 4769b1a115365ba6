"""Problem (12) as a cvxpy problem, the user's constraints through it, and their checks.

The cvxpy problem without user terms has the native QP's minimizer in either form; user constraints hold on
the applied thrust wherever the certification accepts the QP's answer, on every cvxpy solver
and cvxpygen, over both paper cases; the records and ``lmpc_cvx.testing`` say so.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from functools import cache
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import lmpc_cvx.constraints as lc
from lmpc_cvx import LMPC, simulate
from lmpc_cvx.control.base import ConstraintCheck, SolverInfo
from lmpc_cvx.errors import BackendUnavailableError, InvalidArgumentError
from lmpc_cvx.scenarios import scenario
from lmpc_cvx.testing import (
    ConstraintViolation,
    assert_constraints,
    assert_contraction,
    assert_thrust_within_box,
    constraint_report,
)

CVXPY_BACKENDS = ("cvxpy-osqp", "cvxpy-clarabel", "cvxpy-piqp")
#: a thrust step per sampling period [N] that binds (the free LMPC changes a thrust by up to ~800 N)
RATE = 100.0
#: the paper's cases: a keep-out line the free LMPC's path crosses in its first seconds
#: (case 1 backs up to x = 0.31 m, case 2's path reaches x = -1.005 m at its first turn)
KEEP_OUT = {"paper-case1-disturbed": ([-1.0, 0.0], -0.35), "paper-case2-disturbed": ([-1.0, 0.0], 1.0)}


def _codegen_reason() -> str | None:
    try:
        from lmpc_cvx.step.codegen import _requirements

        _requirements()
    except BackendUnavailableError as exc:
        return str(exc)
    return None


CODEGEN = pytest.mark.skipif(_codegen_reason() is not None, reason=str(_codegen_reason()))


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    """One cvxpygen cache for the module: each structure is built once."""
    return str(tmp_path_factory.mktemp("cvxpygen"))


def _lmpc(name: str, backend: str, **kwargs: object) -> LMPC:
    sc = scenario(name)
    return LMPC(sc.model, sc.trajectory, backend, **sc.controller_options("lmpc"), **kwargs)


def _run(name: str, controller: LMPC, steps: int | None = None):  # type: ignore[no-untyped-def]
    sc = scenario(name)
    n = sc.steps if steps is None else steps
    return simulate(sc.plant, controller, sc.trajectory, sc.x0, n, sc.dt, sc.disturbance, sc.integrator)


@cache
def _free_path(name: str) -> np.ndarray:
    return _run(name, _lmpc(name, "osqp")).x


# --- the problem ------------------------------------------------------------------------------
def test_the_cvxpy_problem_is_dpp_with_the_named_parts() -> None:
    lmpc = _lmpc("paper-case1-disturbed", "osqp")
    p = lmpc.cvxpy_problem()
    assert p.problem.is_dpp()
    assert set(p.variables) == {"dx", "w"}
    assert {"A", "B", "c", "x_bar", "scaled_error", "row", "rhs", "t", "u_prev", "scale"} <= set(p.parameters)
    assert set(p.constraints) == {"dynamics", "box", "contraction"} and set(p.costs) == {"tracking", "effort"}
    assert p.variables["w"].shape == (lmpc.horizon, 4) and p.expressions["x"].shape == (lmpc.horizon + 1, 6)
    q = lmpc.cvxpy_problem("condensed")
    assert q.problem.is_dpp() and set(q.variables) == {"w"} and q.variables["w"].shape == (lmpc.horizon, 4)
    assert {"L", "f", "G", "d", "x_bar", "row", "rhs", "t", "u_prev", "scale"} <= set(q.parameters)
    assert set(q.constraints) == {"box", "contraction"} and set(q.costs) == {"objective"}
    assert q.parameters["L"].shape == (20 * 21 // 2,) and q.expressions["x"].shape == (lmpc.horizon + 1, 6)


@pytest.mark.parametrize("form", ["sparse", "condensed"])
@pytest.mark.parametrize("name", ["paper-case1-disturbed", "bluerov2-sine-disturbed", "supply-vessel-sine-disturbed"])
def test_the_filled_problem_has_the_native_qps_minimizer(name: str, form: str) -> None:
    """Filled by the kernels at x0, its first thrust is the native QP's of its form (both Clarabel at 1e-10)."""
    sc = scenario(name)
    native = _lmpc(name, "clarabel", form=form)
    u_native, record = native.control(0.0, sc.x0)
    assert record.status == "ok"
    p = native.cvxpy_problem(form)
    p.fill(0.0, sc.x0)
    p.problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    u = native.box.thrust(p.variables["w"].value[0])
    # both at 1e-10 on problems of cost ~1e2..1e5: the thrusts agree to 1e-6 of the box
    np.testing.assert_allclose(u, u_native, atol=1e-6 * float(native.box.reach.max()))


@pytest.mark.parametrize("name", ["paper-case1-disturbed", "supply-vessel-sine-disturbed"])
def test_the_condensed_problems_states_are_the_kernels_prediction(name: str) -> None:
    """Its states ``x_bar + G (w - w_bar)`` at a plan are the condensed QP's prediction, and its cost the QP's."""
    sc = scenario(name)
    lmpc = _lmpc(name, "osqp")
    p = lmpc.cvxpy_problem("condensed")
    data = p.fill(0.0, sc.x0)
    w = np.random.default_rng(3).uniform(-1, 1, p.variables["w"].shape)
    p.variables["w"].value = w
    z = w.ravel()
    predicted = data.x_bar[1:] + (data.G @ (z - data.w_bar)).reshape(-1, 6)
    np.testing.assert_allclose(
        p.expressions["x"].value[1:], predicted, rtol=1e-12, atol=1e-12 * np.abs(predicted).max()
    )
    np.testing.assert_array_equal(p.expressions["x"].value[0], data.x_bar[0])
    quadratic = 0.5 * z @ data.H @ z + data.f @ z  # the factor L: L'L = H to rounding
    assert p.costs["objective"].value == pytest.approx(quadratic, rel=1e-10, abs=1e-10 * abs(0.5 * z @ data.H @ z))


def test_the_cvxpy_route_without_constraints_tracks_as_the_native_route() -> None:
    name = "paper-case1-disturbed"
    free = _run(name, _lmpc(name, "clarabel", form="sparse"), steps=60)
    route = _run(name, _lmpc(name, "cvxpy-clarabel", constraints=[lambda v: [v.u <= 1e9]]), steps=60)
    np.testing.assert_allclose(route.thrust, free.thrust, atol=1e-5 * 500)
    assert all(r.solver.constraints[0].held_plan for r in route.records)


# --- user constraints hold -------------------------------------------------------------------
def _constraints(name: str) -> list[lc.Constraint]:
    normal, offset = KEEP_OUT[name]
    return [lc.thrust_rate(RATE), lc.half_plane(normal, offset, soft=False, name="keep_out")]


def _check_run(name: str, backend: str, **kwargs: object) -> None:
    constraints = _constraints(name)
    lmpc = _lmpc(name, backend, constraints=constraints, **kwargs)
    result = _run(name, lmpc)
    accepted = [r for r in result.records if r.status == "ok"]
    assert len(accepted) > len(result.records) // 3, "the constraints left too few steps to the QP"
    assert_constraints(result, constraints)  # on the applied thrust, at every accepted step
    assert_constraints(result, constraints, on="plan")
    assert_thrust_within_box(result, lmpc.model, lmpc.box)
    assert_contraction(result, lmpc.model, lmpc.trajectory, Kp=lmpc.law.Kp, Kd=lmpc.law.Kd)
    normal, offset = KEEP_OUT[name]
    assert np.max(_free_path(name)[:, :2] @ normal) > offset, "the free path must cross the keep-out line"
    assert np.abs(np.diff(_free_path(name)[:-1], axis=0)).max() > 0
    assert np.max(np.abs(np.diff(result.thrust, axis=0))) > 0.5 * RATE, "the rate limit should bind"


@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("backend", CVXPY_BACKENDS)
@pytest.mark.parametrize("name", sorted(KEEP_OUT))
def test_user_constraints_hold_on_the_applied_thrust(name: str, backend: str, form: str) -> None:
    _check_run(name, backend, form=form)


@CODEGEN
@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("name", sorted(KEEP_OUT))
def test_user_constraints_hold_with_cvxpygen(name: str, form: str, cache_dir: str) -> None:
    _check_run(name, "cvxpygen", form=form, backend_options={"cache_dir": cache_dir})


@CODEGEN
@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_cvxpygen_tracks_as_native_osqp_and_loads_from_its_cache(form: str, cache_dir: str) -> None:
    name = "paper-case1-disturbed"
    native = _run(name, _lmpc(name, "osqp", form=form))
    first = _lmpc(name, "cvxpygen", form=form, backend_options={"cache_dir": cache_dir})
    generated = _run(name, first)
    for axis, value in native.mse.items():  # the same MSE to 4 digits
        assert f"{generated.mse[axis]:.4g}" == f"{value:.4g}"
    again = _lmpc(name, "cvxpygen", form=form, backend_options={"cache_dir": cache_dir})
    assert again.solver.solver.build_time == 0.0 and again.solver.solver.folder == first.solver.solver.folder


@CODEGEN
def test_two_processes_building_one_structure_build_it_once(tmp_path: Path) -> None:
    script = textwrap.dedent(
        f"""
        import json, sys
        from lmpc_cvx import LMPC
        from lmpc_cvx.scenarios import scenario
        sc = scenario("paper-case1-disturbed")
        c = LMPC(sc.model, sc.trajectory, "cvxpygen", **sc.controller_options("lmpc"),
                 backend_options={{"cache_dir": {str(tmp_path)!r}}})
        u, record = c.control(0.0, sc.x0)
        print(json.dumps({{"built": c.solver.solver.build_time > 0, "status": record.status}}))
        """
    )
    runs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    answers = [json.loads(run.communicate(timeout=600)[0].strip().splitlines()[-1]) for run in runs]
    assert sorted(a["built"] for a in answers) == [False, True]
    assert all(a["status"] == "ok" for a in answers)
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 1  # no half builds left behind


def test_soft_constraints_keep_the_qp_feasible_and_report_violations() -> None:
    """A velocity bound the start already violates: the soft QP is solved, the plan's violation recorded."""
    name = "paper-case1-disturbed"
    bound = lc.velocity_bounds([-0.05, -np.inf, -np.inf], [0.05, np.inf, np.inf])
    result = _run(name, _lmpc(name, "cvxpy-clarabel", constraints=[bound]), steps=40)
    assert all(r.status == "ok" for r in result.records)
    checks = [r.solver.constraints[0] for r in result.records]
    assert any(not c.held_plan for c in checks) and any(c.held_plan for c in checks)
    with pytest.raises(ConstraintViolation, match="velocity_bounds fails at step"):
        assert_constraints(result, [bound], on="plan")
    lmpc = _lmpc(name, "osqp")
    report = constraint_report(result, lmpc.model, lmpc.trajectory, Kp=lmpc.law.Kp, Kd=lmpc.law.Kd)
    failing = sum(not c.held_applied for c in checks)
    assert report.failures()["velocity_bounds"] == failing > 0 and report.failures()["box"] == 0


def test_the_records_carry_the_checks_through_json() -> None:
    info = SolverInfo(solver="cvxpy-osqp", constraints=(ConstraintCheck("keep_out", 0.0, 0.25, 1e-6),))
    data = json.loads(json.dumps(info.to_dict()))
    assert data["constraints"] == [{"name": "keep_out", "plan": 0.0, "applied": 0.25, "tolerance": 1e-6}]
    back = SolverInfo.from_dict(data)
    assert back == info and back.constraints is not None and not back.constraints[0].held_applied
    assert "constraints" not in SolverInfo(solver="osqp").to_dict()  # written only with user constraints


# --- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"backend": "osqp"}, "cannot solve problem \\(12\\) with user constraints"),
        ({"backend": "cvxpy-osqp", "max_iterations": 3}, "max_iterations=1"),
        ({"backend": "cvxpy-osqp", "form": "dense"}, "form must be one of"),
    ],
)
def test_constraints_need_a_cvxpy_backend_and_one_qp(kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        _lmpc("paper-case1-disturbed", constraints=[lc.thrust_rate(10.0)], **kwargs)


def test_the_condensed_cvxpy_problem_needs_a_condensed_pipeline() -> None:
    with pytest.raises(InvalidArgumentError, match="reads a condensed pipeline's QP: this LMPC has form='sparse'"):
        _lmpc("paper-case1-disturbed", "osqp", form="sparse").cvxpy_problem("condensed")
    with pytest.raises(InvalidArgumentError, match="form must be one of"):
        _lmpc("paper-case1-disturbed", "osqp").cvxpy_problem("dense")


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: lc.thrust_rate(-1.0), "max_step must be positive"),
        (lambda: lc.thrust_rate([1.0, 2.0]), "2 values for the 4 thrusters"),
        (lambda: lc.half_plane([0.0, 0.0], 1.0), "normal must be a finite nonzero"),
        (lambda: lc.half_plane([0.0, 1.0], np.nan), "offset must be finite"),
        (lambda: lc.velocity_bounds([0.0, 0.0], None), "shape \\(3,\\)"),
        (lambda: lc.velocity_bounds([1.0, 0, 0], [0.5, 1, 1]), "lower < upper"),
        (lambda: lc.velocity_bounds(None, None), "nothing to impose"),
        (lambda: lc.half_plane([0.0, 1.0], 1.0, penalty=-1.0), "penalty must be a positive"),
        (lambda: lambda v: [v.u[0] @ v.u[0] <= 1.0], "not DPP|convex|DCP"),
        (lambda: lambda v: "not a constraint", "not a cvxpy constraint"),
        (lambda: lc.half_plane([0.0, 1.0], 1.0, name="box"), "taken by problem \\(12\\)"),
    ],
)
def test_bad_constraints_are_refused_with_the_offending_value(make, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises((InvalidArgumentError, cp.error.DCPError, cp.error.DPPError), match=match):
        _lmpc("paper-case1-disturbed", "cvxpy-osqp", constraints=[make()])


def test_two_constraints_with_one_name_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="two constraints are named 'thrust_rate'"):
        _lmpc("paper-case1-disturbed", "cvxpy-osqp", constraints=[lc.thrust_rate(1.0), lc.thrust_rate(2.0)])


def test_an_unknown_cvxpy_solver_and_cvxpygen_option_are_refused() -> None:
    with pytest.raises(BackendUnavailableError, match="cvxpy has no solver 'NOPE'"):
        _lmpc("paper-case1-disturbed", "cvxpy:nope", constraints=[lc.thrust_rate(10.0)])
    if _codegen_reason() is None:
        with pytest.raises(InvalidArgumentError, match="has no options \\['rho'\\]"):
            _lmpc("paper-case1-disturbed", "cvxpygen", backend_options={"rho": 1.0})


def test_any_installed_cvxpy_solver_solves_it() -> None:
    name = "paper-case1-disturbed"
    result = _run(name, _lmpc(name, "cvxpy:CLARABEL", constraints=_constraints(name)), steps=30)
    assert result.records[0].solver.solver == "cvxpy:CLARABEL"
    assert_constraints(result, _constraints(name))
