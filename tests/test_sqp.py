"""The LMPC's SQP (``max_iterations > 1``) converges to the NMPC's optimum (:mod:`lmpc_cvx.step.sqp`)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from lmpc_cvx import SimulationResult
from lmpc_cvx.control.base import SolverInfo
from lmpc_cvx.factory import make_controller, run_scenario
from lmpc_cvx.scenarios import scenario, scenario_names
from lmpc_cvx.step.sqp import ROUNDING, LineSearch

from .extended import EXTENDED, ExtendedNLP

pytest.importorskip("casadi", reason="the NMPC reference needs CasADi (pip install 'lmpc-cvx[nmpc]')")


#: The NMPC reference of these tests: IPOPT to ``tol = 1e-10`` on the unscaled NLP, without
#: its stop at an "acceptable" point. IPOPT's defaults (``tol = 1e-8`` on the NLP scaled by its
#: gradient at the start, ``acceptable_tol = 1e-6``) leave its first thrust up to 2.0 N from the
#: optimum on the supply vessel (2.3e-2 N on the nominal run, 8.5e-5 N on the Falcon).
REFERENCE = {"ipopt": {"tol": 1e-10, "acceptable_iter": 0, "nlp_scaling_method": "none"}}


def _pair(name: str, max_iterations: int, **options: object) -> tuple[object, object]:
    sc = scenario(name)
    nmpc = make_controller("nmpc", sc.model, sc.trajectory, solver_options=REFERENCE, **sc.controller_options("nmpc"))
    options = sc.controller_options("lmpc") | {"max_iterations": max_iterations} | options
    lmpc = make_controller("lmpc", sc.model, sc.trajectory, backend="clarabel", **options)
    return nmpc, lmpc


def test_at_the_bluerov2s_first_state_the_sqp_reaches_the_nmpcs_thrust() -> None:
    """t = 0 of bluerov2-sine-disturbed: one QP is 3.7 N off; the undamped iteration cycled there.

    At the default ``sqp_tol``: 22 QPs, within 3.6e-6 N of the reference (2.0e-5 N before the
    line search's first trial corrected the curvature along the last step).
    """
    sc = scenario("bluerov2-sine-disturbed")
    x0 = np.asarray(sc.x0, dtype=float)
    nmpc, lmpc = _pair("bluerov2-sine-disturbed", 50)
    u_nmpc, _ = nmpc.control(0.0, x0)
    u, record = lmpc.control(0.0, x0)
    info = record.solver
    assert info.converged is True and record.status == "ok"
    assert np.abs(u - u_nmpc).max() <= 1e-4  # N (measured: 3.6e-6 N)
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


#: The LMPC route of the closed loop whose states the checks below sample: the one
#: ``form="auto"`` gave each scenario when the tolerances were measured (DAQP's condensed form,
#: HPIPM's sparse one on supply-vessel-long). Named, so that the states (and the NLPs solved at
#: them) do not move with the rule: from 60 condensed variables on it gives HPIPM's sparse form,
#: so supply-vessel-sine-disturbed (N = 10, six thrusters) has it now, whose closed loop differs
#: from DAQP's in the solvers' last digits, and at one of its sampled states (step 65) IPOPT
#: stops at its iteration limit.
STATES_ROUTE = {"supply-vessel-long": ("hpipm", "sparse")}


@cache
def _states(name: str) -> SimulationResult:
    """100 steps of the scenario's closed loop under the LMPC of :data:`STATES_ROUTE` (default DAQP, condensed)."""
    backend, form = STATES_ROUTE.get(name, ("daqp", "condensed"))
    return run_scenario(name, "lmpc", steps=100, backend=backend, form=form)


@pytest.mark.parametrize("name", scenario_names())
def test_the_sqp_converges_to_the_nmpc_along_the_closed_loop(name: str) -> None:
    """20 states of a closed loop (t = 0 the first) on every scenario: converged, u0 within 1e-4 N of the NMPC's.

    The reference's own error (:data:`REFERENCE`): at these 160 states its first thrust is
    within 1.2e-6 N (supply vessel; Falcon 3.6e-8, BlueROV2 2.5e-8) of the KKT point of the
    same NLP solved in extended precision (:class:`tests.extended.ExtendedNLP`: long double,
    Newton's method on the KKT system with complex-step gradients; started from different
    solvers' answers it reaches the same point within 4e-11 N), which
    :func:`test_the_reference_is_the_nlps_optimum_to_the_micronewton` checks at 5 of them on
    two scenarios. Here it is also held to CasADi's SQP (exact Hessian, active-set QPs:
    another algorithm) within 1e-5 N wherever that one reports success (it stops short of
    its absolute tolerance, 1e-8, at a few supply-vessel states, within 8e-8 N of the
    extended-precision point).

    ``sqp_tol = 1e-9``: the default, 1e-6 of each thruster's half-width, stops at QP steps of
    up to 0.8 N on the supply vessel's 8e5 N main propellers (there the SQP ends up to
    5.0e-3 N from the optimum; the paper's and the BlueROV2's runs are within 1.4e-5 N at
    the default). Measured at 1e-9: 9.2e-6 N (supply vessel), 3.8e-8 N (Falcon), 2.5e-8 N
    (BlueROV2), every state converged, in at most 32 QPs (BlueROV2's t = 0).
    """
    sc, run = scenario(name), _states(name)
    nmpc, lmpc = _pair(name, 50, sqp_tol=1e-9)
    check = make_controller("nmpc", sc.model, sc.trajectory, method="sqpmethod", **sc.controller_options("nmpc"))
    for k in range(0, 100, 5):
        x, t = run.x[k], float(run.t[k])
        for controller in (nmpc, lmpc, check):
            controller.reset()
        u_nmpc, record_nmpc = nmpc.control(t, x)
        assert record_nmpc.status == "ok", (name, k, record_nmpc.solver)
        u_check, record_check = check.control(t, x)
        if record_check.status == "ok":
            assert np.all(np.abs(u_check - u_nmpc) <= 1e-5), (name, k, u_check - u_nmpc)
        u, record = lmpc.control(t, x)
        assert record.solver.converged, (name, k, record.solver)
        assert np.all(np.abs(u - u_nmpc) <= 1e-4), (name, k, u - u_nmpc)  # N
    assert sc.name == name and float(run.t[0]) == 0.0


def test_the_line_search_merit_is_the_nonlinear_cost() -> None:
    """The merit of a plan is (12a) rolled out on the model, the compiled kernel as the NumPy reference.

    Its size bounds the rounding: the two evaluations differ by less than ``eps * size``.
    """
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
        merit, size = search.evaluate(plan)
        assert merit == search.cost(plan) and size >= merit > 0.0
        assert abs(merit - expected) <= ROUNDING * size


def test_near_the_optimum_a_step_the_merit_cannot_resolve_counts_as_a_decrease() -> None:
    """Armijo's test with the merits' rounding allowed (the supply vessel's merits of 2e7 at t = 0)."""
    merit, size = 2.5e7, 3.8e7  # J and its size at the supply vessel's first state
    assert LineSearch._decreased(merit, size, merit + 1e-9, size, 1e-11)  # within 2 eps size = 1.7e-8
    assert not LineSearch._decreased(merit, size, merit + 1e-7, size, 1e-11)
    assert not LineSearch._decreased(merit, size, merit - 1e-3, size, 1e2)  # a measurable shortfall


def test_after_an_overshoot_the_first_trial_is_the_corrected_models_minimizer() -> None:
    """The 2-cycle ``d = -3 p`` (curvature 4 times the QP's along ``p``): 1/4; orthogonal to ``p``: 1."""
    _, lmpc = _pair("paper-case1", 5)
    search = LineSearch(lmpc, 0.0, np.asarray(scenario("paper-case1").x0, dtype=float))
    H = np.diag([2.0, 3.0, 5.0])
    p = np.array([1.0, -1.0, 0.5])
    assert search._first_trial(-3.0 * p, H @ (-3.0 * p)) == 1.0  # no last step yet
    search._last = (1.0, p, H @ p)
    assert search._first_trial(-3.0 * p, H @ (-3.0 * p)) == pytest.approx(0.25, rel=1e-14)
    search._last = (0.25, p, H @ p)  # a step of 1/4 that left a slope of 1e-3 along p: about 4 again
    assert search._first_trial(1e-3 * p, H @ (1e-3 * p)) == pytest.approx(0.25 / (1.0 - 1e-3), rel=1e-12)
    d = np.array([3.0, 2.0, 0.0])  # H-orthogonal to p: nothing learned about its curvature
    assert float(d @ H @ p) == 0.0 and search._first_trial(d, H @ d) == 1.0
    search._last = (1.0, p, H @ p)
    assert search._first_trial(0.5 * p, H @ (0.5 * p)) == 1.0  # the full step fell short: no overshoot


@pytest.mark.skipif(not EXTENDED, reason="long double is double on this platform")
@pytest.mark.parametrize("name", ["supply-vessel-sine-disturbed", "paper-case2-disturbed"])
def test_the_reference_is_the_nlps_optimum_to_the_micronewton(name: str) -> None:
    """The reference's first thrust at the KKT point of its NLP solved in extended precision (tests/extended.py).

    Newton's method in long double, started from the reference's answer and from IPOPT's
    defaults' (up to 2.0 N off on the supply vessel), reaches the same KKT point.
    """
    sc, run = scenario(name), _states(name)
    nmpc, _ = _pair(name, 1)
    loose = make_controller("nmpc", sc.model, sc.trajectory, **sc.controller_options("nmpc"))
    extended = ExtendedNLP(nmpc)
    worst = 0.0
    for k in range(0, 100, 20):
        x, t = run.x[k], float(run.t[k])
        first = []
        for controller in (nmpc, loose):
            controller.reset()
            u, record = controller.control(t, x)
            assert record.status == "ok" and controller.plan is not None
            w, kkt = extended.solve(t, x, controller.box.normalize(controller.plan.thrusts))
            assert kkt, (name, k)
            first.append((u, np.asarray(extended.c + extended.r * w[0], dtype=float)))  # u_0, the KKT point's [N]
        (u_nmpc, u_kkt), (_, u_kkt_loose) = first
        assert np.all(np.abs(u_kkt_loose - u_kkt) <= 1e-9), (name, k, u_kkt_loose - u_kkt)
        worst = max(worst, float(np.max(np.abs(u_nmpc - u_kkt))))
    assert worst <= 1e-5  # N (measured: 1.2e-6 on the supply vessel, 2.2e-10 on the Falcon)
