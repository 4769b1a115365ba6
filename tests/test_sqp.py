"""The LMPC's SQP (``max_iterations > 1``) converges to the NMPC's optimum (:mod:`lmpc_cvx.step.sqp`)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from lmpc_cvx import SimulationResult
from lmpc_cvx.control.base import SolverInfo
from lmpc_cvx.factory import make_controller, run_scenario
from lmpc_cvx.scenarios import scenario, scenario_names
from lmpc_cvx.step.sqp import LineSearch

pytest.importorskip("casadi", reason="the NMPC reference needs CasADi (pip install 'lmpc-cvx[nmpc]')")


def _pair(name: str, max_iterations: int) -> tuple[object, object]:
    sc = scenario(name)
    nmpc = make_controller("nmpc", sc.model, sc.trajectory, **sc.controller_options("nmpc"))
    options = sc.controller_options("lmpc") | {"max_iterations": max_iterations}
    lmpc = make_controller("lmpc", sc.model, sc.trajectory, backend="clarabel", **options)
    return nmpc, lmpc


def test_at_the_bluerov2s_first_state_the_sqp_reaches_the_nmpcs_thrust() -> None:
    """t = 0 of bluerov2-sine-disturbed: one QP is 3.7 N off; the undamped iteration cycled there."""
    sc = scenario("bluerov2-sine-disturbed")
    x0 = np.asarray(sc.x0, dtype=float)
    nmpc, lmpc = _pair("bluerov2-sine-disturbed", 50)
    u_nmpc, _ = nmpc.control(0.0, x0)
    u, record = lmpc.control(0.0, x0)
    info = record.solver
    assert info.converged is True and record.status == "ok"
    assert np.abs(u - u_nmpc).max() <= 1e-4  # N (measured: 2.0e-5 N)
    assert 1 < info.subproblems < 50 and 0.0 < info.step_size <= 1.0 and info.merit_decrease > 0.0
    assert SolverInfo.from_dict(info.to_dict()) == info  # the SQP's fields are written and read back
    _, one = _pair("bluerov2-sine-disturbed", 1)
    u_one, record_one = one.control(0.0, x0)
    assert np.abs(u_one - u_nmpc).max() > 1.0  # the single QP is far from it
    assert record_one.solver.converged is None and "converged" not in record_one.solver.to_dict()


def test_an_iteration_limit_returns_a_better_iterate_and_says_it_did_not_converge() -> None:
    sc = scenario("bluerov2-sine-disturbed")
    x0 = np.asarray(sc.x0, dtype=float)
    _, lmpc = _pair("bluerov2-sine-disturbed", 3)
    _, record = lmpc.control(0.0, x0)
    assert record.solver.converged is False and record.solver.subproblems == 3
    assert record.solver.merit_decrease > 0.0  # each accepted step decreased the nonlinear cost


@cache
def _states(name: str) -> SimulationResult:
    return run_scenario(name, "lmpc", steps=100)


@pytest.mark.parametrize("name", scenario_names())
def test_the_sqp_converges_to_the_nmpc_along_the_closed_loop(name: str) -> None:
    """20 states of a closed loop on every scenario: converged, and u0 at the NMPC's.

    Within 1e-4 N, or 1e-5 of the thruster's half-width where that is larger: the supply
    vessel's 8e5 N thrusters differ by up to 1.1 N (1.4e-6 of it), which a tighter sqp_tol
    and solver tolerances do not shrink (the IPOPT reference's accuracy at that scale).
    """
    sc, run = scenario(name), _states(name)
    nmpc, lmpc = _pair(name, 50)
    radius = lmpc.box.radius
    for k in range(0, 100, 5):
        x, t = run.x[k], float(run.t[k])
        nmpc.reset()
        lmpc.reset()
        u_nmpc, _ = nmpc.control(t, x)
        u, record = lmpc.control(t, x)
        assert record.solver.converged, (name, k, record.solver)
        assert np.all(np.abs(u - u_nmpc) <= np.maximum(1e-4, 1e-5 * radius)), (name, k, u - u_nmpc)
    assert sc.name == name


def test_the_line_search_merit_is_the_nonlinear_cost() -> None:
    """The merit of a plan is (12a) rolled out on the model, the compiled kernel as the NumPy reference."""
    from lmpc_cvx.formulation.problem import horizon_cost

    sc = scenario("paper-case1")
    _, lmpc = _pair("paper-case1", 5)
    x0 = np.asarray(sc.x0, dtype=float)
    search = LineSearch(lmpc, 0.0, x0)
    rng = np.random.default_rng(3)
    for plan in (np.zeros((lmpc.horizon, 4)), rng.uniform(-500.0, 500.0, (lmpc.horizon, 4))):
        ref = lmpc.reference(0.0).state
        expected = horizon_cost(sc.model, x0, plan, ref, lmpc.weights, lmpc.dt, lmpc.integrator)
        assert search.cost(plan) == pytest.approx(expected, rel=1e-12)  # compiled against NumPy: rounding
