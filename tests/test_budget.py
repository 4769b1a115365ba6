"""The time budget's decisions: predicted phase costs, phases not started, the fallback's law, the calibration.

No test here measures wall time against a limit: each injects the predicted costs
(:class:`~lmpc_cvx.control.budget.PhaseCosts`) or counts calls, and checks what the controller
decided and why.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from lmpc_cvx import LMPC, scenario
from lmpc_cvx.control.budget import (
    BUDGET_PHASES,
    COST_MARGIN,
    COST_WINDOW,
    BudgetExceeded,
    PhaseCosts,
    SolveTimeout,
    SolveWorker,
)

# --- the prediction ----------------------------------------------------------------------------------


def test_the_prediction_is_the_margin_times_the_second_largest_recent_time() -> None:
    costs = PhaseCosts(prior={"solve": 1.0})
    assert costs.predict("solve") == COST_MARGIN * 1.0  # no measurement yet: the calibration
    assert costs.predict("build") == 0.0  # neither: nothing predicted
    costs.measured("solve", 0.002)
    assert costs.predict("solve") == COST_MARGIN * 0.002  # one time: that time
    for seconds in (0.001, 0.009, 0.003):  # 0.009: one inflated time does not set the prediction
        costs.next_step()
        costs.measured("solve", seconds)
    assert costs.predict("solve") == COST_MARGIN * 0.003


def test_times_older_than_the_window_no_longer_predict() -> None:
    costs = PhaseCosts(prior={"solve": 0.001})
    costs.measured("solve", 0.5)
    for _ in range(COST_WINDOW - 1):
        costs.next_step()
        assert costs.predict("solve") == COST_MARGIN * 0.5
    costs.next_step()  # the 0.5 s was measured COST_WINDOW steps ago: back to the calibration
    assert costs.predict("solve") == COST_MARGIN * 0.001


def test_a_phase_is_admitted_only_when_its_prediction_and_the_reserve_fit() -> None:
    costs = PhaseCosts(prior={"solve": 0.004})
    costs.admit("solve", 0.006)  # 5 ms predicted, 6 ms left
    costs.admit("solve", None)  # no budget: always
    with pytest.raises(BudgetExceeded, match=r"the solve phase was not started: its predicted cost of 5 ms exceeds"):
        costs.admit("solve", 0.0049)
    with pytest.raises(BudgetExceeded, match=r"and 2 ms kept for the finish exceeds the 6 ms left"):
        costs.admit("solve", 0.006, reserve=0.002)


def test_the_calibrated_times_become_the_prior() -> None:
    costs = PhaseCosts()
    costs.measured("prepare", 0.001)
    costs.measured("prepare", 0.002)
    costs.calibrated()
    assert costs.prior == {"prepare": 0.002} and costs.steps == 0
    assert costs.predict("prepare") == COST_MARGIN * 0.002


# --- the step's decisions --------------------------------------------------------------------------


def _controller(**options):
    sc = scenario("paper-case1-disturbed")
    return sc, LMPC(sc.model, sc.trajectory, backend="daqp", time_budget=0.05, **options)


def test_construction_calibrates_every_phase_and_leaves_a_fresh_controller() -> None:
    sc, ctrl = _controller()
    costs = ctrl.runner.costs
    assert costs is not None and set(costs.prior) == set(BUDGET_PHASES)
    assert all(0.0 < seconds < math.inf for seconds in costs.prior.values())
    assert ctrl.plan is None and ctrl._previous is None and ctrl.builder.fixed_scale is None
    assert LMPC(sc.model, sc.trajectory, backend="daqp").runner.costs is None  # no budget: no calibration


def test_a_budget_given_later_is_calibrated_before_its_first_step() -> None:
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend="daqp")
    ctrl.control(0.0, sc.x0)
    ctrl.time_budget = 0.05
    _, record = ctrl.control(0.1, sc.x0)
    assert ctrl.runner.costs is not None and set(ctrl.runner.costs.prior) == set(BUDGET_PHASES)
    assert record.fallback_reason is None


def test_a_prepare_predicted_over_the_budget_is_not_started_and_the_fallback_is_the_law_at_the_state(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The law comes from the measured state, not from the buffers the last prepare left."""
    sc, ctrl = _controller()
    ctrl.control(0.0, sc.x0)  # the buffers now hold the law at x0
    calls = []
    prepare = ctrl.pipeline.prepare
    monkeypatch.setattr(ctrl.pipeline, "prepare", lambda *a: calls.append(a) or prepare(*a))
    ctrl.runner.costs = PhaseCosts(prior={"prepare": 1.0})  # 1.25 s predicted, 50 ms budget
    x = sc.x0 + np.array([0.5, -0.3, 0.2, 0.1, 0.0, 0.05])
    thrust, record = ctrl.control(0.3, x)
    assert calls == []
    assert record.fallback_reason == "time-budget"
    assert "the prepare phase was not started: its predicted cost of 1.25e+03 ms exceeds the" in record.solver.message
    _, h_sat = ctrl.contraction_at(x, 0.3)
    # the fallback is h_sat(x), from the same compiled law: equal to rounding
    np.testing.assert_allclose(thrust, h_sat, rtol=1e-12, atol=0)
    assert np.all(ctrl.box.lower <= thrust) and np.all(thrust <= ctrl.box.upper)
    _, before = ctrl.contraction_at(sc.x0, 0.0)
    assert not np.allclose(thrust, before)  # not the law the buffers held


def test_a_solve_predicted_over_the_budget_is_not_started(monkeypatch: pytest.MonkeyPatch) -> None:
    sc, ctrl = _controller()
    calls = []
    solve = ctrl.solver.solve
    monkeypatch.setattr(ctrl.solver, "solve", lambda *a, **k: calls.append(a) or solve(*a, **k))
    ctrl.runner.costs = PhaseCosts(prior={**ctrl.runner.costs.prior, "solve": 0.08})  # 100 ms > 50 ms
    _, record = ctrl.control(0.0, sc.x0)
    assert calls == []
    assert record.fallback_reason == "time-budget"
    assert "the solve phase was not started: its predicted cost of 100 ms and" in record.solver.message
    assert record.phases_s["solve"] == 0.0


def test_the_solve_is_given_the_remaining_budget_less_the_finish(monkeypatch: pytest.MonkeyPatch) -> None:
    sc, ctrl = _controller()
    limits = []
    solve, resolve = ctrl.solver.solve, ctrl.solver.resolve
    monkeypatch.setattr(
        ctrl.solver,
        "solve",
        lambda qp, warm_start=None, time_limit=None: limits.append(time_limit) or solve(qp, warm_start),
    )
    monkeypatch.setattr(  # the library's backends take the lean call, time limit and all
        ctrl.solver,
        "resolve",
        lambda qp, warm_start=None, time_limit=None: limits.append(time_limit) or resolve(qp, warm_start, time_limit),
    )
    ctrl.runner.costs = PhaseCosts(prior={**ctrl.runner.costs.prior, "finish": 0.02})  # 25 ms kept
    _, record = ctrl.control(0.0, sc.x0)
    assert len(limits) == 1 and 0.0 < limits[0] <= 0.05 - 0.025
    assert record.fallback_reason is None


# --- the worker ----------------------------------------------------------------------------------


def test_the_next_solve_waits_for_one_that_overran_instead_of_refusing_it() -> None:
    """A worker starved of the GIL ends its solve late: the next call waits for it (releasing the GIL)."""
    worker = SolveWorker()
    release = threading.Event()
    try:
        with pytest.raises(SolveTimeout, match="did not return within"):
            worker.call(release.wait, 0.001)
        assert not worker.idle(0.0)
        release.set()
        assert worker.idle(10.0)  # waits for it to end (it has nothing left to do)
        assert worker.call(lambda: 42, 10.0) == 42
    finally:
        release.set()
        worker.close()


def test_a_solve_still_running_is_never_entered_twice() -> None:
    worker = SolveWorker()
    release = threading.Event()
    try:
        with pytest.raises(SolveTimeout):
            worker.call(release.wait, 0.001)
        with pytest.raises(BudgetExceeded, match="the previous solve is still running past its budget"):
            worker.call(lambda: 42, 10.0)
    finally:
        release.set()
        worker.close()
