"""Solver faults inside a closed loop: every run completes with certified thrusts.

Faults are injected through registered backends (the public `solvers.register`), each
wrapping a real solver where it needs an answer to corrupt.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

import solvers
from lmpc_cvx import LMPC, Backstepping, run_scenario, scenario
from lmpc_cvx.testing import assert_contraction, assert_thrust_within_box

STEPS = 12


class Raising:
    name = "fault-raise"

    def solve(self, qp, warm_start=None):
        raise RuntimeError("solver crashed")


class Corrupting:
    """A real Clarabel answer, corrupted by ``corrupt(solution, qp) -> solution``."""

    def __init__(self, name, corrupt):
        self.name = name
        self.inner = solvers.get_backend("clarabel")
        self.corrupt = corrupt

    def solve(self, qp, warm_start=None):
        return self.corrupt(self.inner.solve(qp, warm_start=warm_start), qp)


class Blocking:
    """Never returns until released: a run that completes proves the controller stopped waiting."""

    name = "fault-blocking"

    def __init__(self):
        self.release = threading.Event()
        self.inner = solvers.get_backend("clarabel")
        self.calls = 0

    def solve(self, qp, warm_start=None):
        self.calls += 1
        self.release.wait()
        return self.inner.solve(qp, warm_start=warm_start)


def _without_contraction(sol, qp):
    """The optimum of the same QP without (12e): violates it whenever (12e) is active."""
    free = dataclasses.replace(qp, u=np.full(qp.m, np.inf))
    return solvers.get_backend("clarabel").solve(free)


FAULTS = {
    "raises": (lambda: Raising(), {"solver-error"}),
    "nan": (
        lambda: Corrupting("fault-nan", lambda s, qp: dataclasses.replace(s, x=np.full(qp.n, np.nan))),
        {"non-finite"},
    ),
    "wrong-size": (lambda: Corrupting("fault-size", lambda s, qp: dataclasses.replace(s, x=s.x[:-1])), {"wrong-size"}),
    "max-iterations": (
        lambda: Corrupting("fault-maxit", lambda s, qp: dataclasses.replace(s, status=solvers.Status.MAX_ITERATIONS)),
        {"not-solved"},
    ),
    "infeasible": (
        lambda: Corrupting(
            "fault-infeasible", lambda s, qp: dataclasses.replace(s, status=solvers.Status.PRIMAL_INFEASIBLE, x=None)
        ),
        {"infeasible"},
    ),
    "out-of-bounds": (
        lambda: Corrupting("fault-bounds", lambda s, qp: dataclasses.replace(s, x=s.x * 1.5)),
        {"bounds", "contraction"},
    ),
}


def _check(result, sc) -> None:
    assert result.steps == STEPS
    assert_thrust_within_box(result, sc.model)
    assert_contraction(result, sc.model, sc.trajectory)


@pytest.fixture
def registered():
    names = []

    def add(backend):
        names.append(solvers.register(backend, replace=True))
        return names[-1]

    yield add
    for name in names:
        solvers.unregister(name)


@pytest.mark.parametrize("fault", list(FAULTS))
def test_fault_is_answered_by_h_sat_and_counted(fault: str, registered) -> None:
    make, reasons = FAULTS[fault]
    name = registered(make())
    sc = scenario("paper-case1-disturbed")
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=name), steps=STEPS)
    _check(result, sc)
    assert set(result.fallbacks) <= reasons
    assert sum(result.fallbacks.values()) == STEPS if fault != "out-of-bounds" else sum(result.fallbacks.values()) > 0
    for record in result.records:
        assert record.status == "fallback" or fault == "out-of-bounds"


def test_contraction_violating_answer_is_rejected(registered) -> None:
    name = registered(Corrupting("fault-free", _without_contraction))
    sc = scenario("paper-case1-disturbed")
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=name), steps=STEPS)
    _check(result, sc)
    # at the start the vehicle is off course, (12e) binds, and the free optimum violates it
    assert result.fallbacks.get("contraction", 0) >= 1


def test_time_budget_stops_waiting_and_falls_back(registered) -> None:
    """A backend that never returns is entered once, by the calibration, which stops waiting for it.

    Its measured solve (the calibration step's whole budget) is predicted to exceed every step's
    budget, so no step hands it a solve: each falls back at once, saying why.
    """
    blocking = Blocking()
    name = registered(blocking)
    sc = scenario("paper-case1-disturbed")
    try:
        ctrl = LMPC(sc.model, sc.trajectory, backend=name, time_budget=0.2)
        result = run_scenario(sc, ctrl, steps=STEPS)
    finally:
        blocking.release.set()
    _check(result, sc)
    assert result.fallbacks == {"time-budget": STEPS}
    assert blocking.calls == 1
    for record in result.records:
        assert "the solve phase was not started: its predicted cost of" in record.solver.message
        assert record.phases_s["solve"] == 0.0


class BlockingWhenAsked(Blocking):
    """Solves as clarabel until ``block`` is set; then never returns until released."""

    name = "fault-blocking-when-asked"

    def __init__(self):
        super().__init__()
        self.block = threading.Event()

    def solve(self, qp, warm_start=None):
        self.calls += 1
        if self.block.is_set():
            self.release.wait()
        return self.inner.solve(qp, warm_start=warm_start)


def test_a_solve_that_overran_is_predicted_to_overrun_until_the_window_forgets_it(registered) -> None:
    """After a solve the worker stopped waiting for, the next steps do not start one (its predicted cost,
    the measured wait, exceeds their budget); once that time left the window, a solve is tried again."""
    from lmpc_cvx.control.budget import COST_WINDOW

    backend = BlockingWhenAsked()
    name = registered(backend)
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=name, time_budget=0.05)
    x, steps = sc.x0, COST_WINDOW + 2
    backend.block.set()
    try:
        records = [ctrl.control(0.1 * k, x)[1] for k in range(2)]
        backend.block.clear()
        backend.release.set()  # the overrun solve ends, the worker is free again
        records += [ctrl.control(0.1 * k, x)[1] for k in range(2, steps)]
    finally:
        backend.release.set()
        ctrl.close()
    assert "did not return within" in records[0].solver.message
    for record in records[1:COST_WINDOW]:
        assert "the solve phase was not started: its predicted cost of" in record.solver.message
    assert records[-1].fallback_reason is None  # the prediction came back to the calibration's


def test_time_budget_that_is_met_changes_nothing() -> None:
    sc = scenario("paper-case1-disturbed")
    base = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel"), steps=STEPS)
    budget = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", time_budget=5.0), steps=STEPS)
    # The same QPs, solved to Clarabel's accuracy: the calibration leaves the backend set up, so its
    # first solve of the run is an update, not a setup, and the answers differ by its tolerance
    # (~1e-8 in the normalized thrust, 500 N per unit: ~5e-6 N); 5e-5 N is ten times that.
    np.testing.assert_allclose(budget.thrust, base.thrust, rtol=0, atol=5e-5)
    assert budget.fallbacks == {}


def test_unknown_and_missing_backends_name_the_fix() -> None:
    from lmpc_cvx import LmpcError

    sc = scenario("paper-case1")
    with pytest.raises(LmpcError, match="unknown backend 'gurobi'; known backends: .*'osqp'"):
        LMPC(sc.model, sc.trajectory, backend="gurobi")
    with pytest.raises(LmpcError, match="backend_options"):
        LMPC(sc.model, sc.trajectory, backend="osqp", backend_options={"no_such_option": 1})


# --- malformed answers: a recorded fallback, never an exception ---------------------------------------
class Answering:
    """A backend whose answer is ``make(real_solution, qp)``: anything at all."""

    def __init__(self, name, make):
        self.name = name
        self.inner = solvers.get_backend("clarabel")
        self.make = make

    def solve(self, qp, warm_start=None):
        return self.make(self.inner.solve(qp, warm_start=warm_start), qp)


MALFORMED = {
    "none": (lambda s, qp: None, "malformed"),
    "dict": (lambda s, qp: {"x": s.x, "status": "optimal"}, "malformed"),
    "x-list": (lambda s, qp: dataclasses.replace(s, x=s.x.tolist()), "malformed"),
    "x-complex": (lambda s, qp: dataclasses.replace(s, x=s.x + 1e-3j), "malformed"),
    "x-complex-real-valued": (lambda s, qp: dataclasses.replace(s, x=s.x.astype(complex)), "malformed"),
    "x-object": (lambda s, qp: dataclasses.replace(s, x=np.array(["a"] * qp.n, dtype=object)), "malformed"),
    "x-2d": (lambda s, qp: dataclasses.replace(s, x=s.x[None, :]), "wrong-size"),
    "x-masked": (lambda s, qp: dataclasses.replace(s, x=np.ma.masked_array(s.x, np.zeros(qp.n, bool))), "malformed"),
    "status-string": (lambda s, qp: dataclasses.replace(s, status="optimal"), "malformed"),
    "status-none": (lambda s, qp: dataclasses.replace(s, status=None), "malformed"),
    "iterations-string": (lambda s, qp: dataclasses.replace(s, iterations="many", x=s.x * 1.5), None),
}


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_malformed_answer_is_a_recorded_fallback(kind: str, registered) -> None:
    make, reason = MALFORMED[kind]
    name = registered(Answering(f"fault-{kind}", make))
    sc = scenario("paper-case1-disturbed")
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=name), steps=STEPS)
    _check(result, sc)
    assert result.thrust.dtype == np.float64
    if reason is not None:
        assert result.fallbacks == {reason: STEPS}
        assert all(r.solver.message for r in result.records)


def test_malformed_answers_fall_back_under_python_O(tmp_path) -> None:
    """The checks are real code, not ``assert`` statements that ``python -O`` removes."""
    import subprocess
    import sys

    script = tmp_path / "run.py"
    script.write_text(
        "import solvers\n"
        "from lmpc_cvx import LMPC, run_scenario, scenario\n"
        "class NoneBackend:\n"
        "    name = 'fault-none-O'\n"
        "    def solve(self, qp, warm_start=None):\n"
        "        return None\n"
        "solvers.register(NoneBackend())\n"
        "sc = scenario('paper-case1')\n"
        "r = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend='fault-none-O'), steps=3)\n"
        "print(r.fallbacks)\n"
    )
    out = subprocess.run([sys.executable, "-O", str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "{'malformed': 3}"


# --- the time budget counts every phase, uses native limits, and releases its worker ---------------------
class Counting:
    """A real solver that counts its calls and records the time limit it was given."""

    supports_time_limit = False

    def __init__(self, name):
        self.name = name
        self.inner = solvers.get_backend("clarabel")
        self.calls = 0

    def solve(self, qp, warm_start=None):
        self.calls += 1
        return self.inner.solve(qp, warm_start=warm_start)


@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_budget_spent_in_the_build_skips_the_solve(registered, form: str) -> None:
    """The build counts: a build that outlasts the budget falls back without calling the solver (either form)."""
    import time

    counting = Counting("fault-counting")
    name = registered(counting)
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=name, time_budget=0.05, form=form)
    ctrl.control(0.0, sc.x0)  # compiled kernels loaded and the solver set up, outside the test
    calls_before = counting.calls
    owner = ctrl.pipeline
    build = owner.qp

    def slow_build(*args):
        qp = build(*args)
        time.sleep(0.1)  # a build longer than the whole budget (the phases before it take ~1 ms)
        return qp

    owner.qp = slow_build  # type: ignore[method-assign]
    result = run_scenario(sc, ctrl, steps=STEPS)
    _check(result, sc)
    assert result.fallbacks == {"time-budget": STEPS}
    assert counting.calls == calls_before
    messages = [r.solver.message for r in result.records]
    # the first build ran (its predicted cost was the calibration's) and spent the budget; the next
    # steps did not start one: its predicted cost, the build just measured, exceeded the budget
    assert "spent after the build phase" in messages[0] and result.records[0].phases_s["build"] >= 0.1
    for message, record in zip(messages[1:], result.records[1:]):
        assert ("the build phase was not started" in message and record.phases_s["build"] == 0.0) or (
            "spent after the build phase" in message and record.phases_s["build"] >= 0.1
        )
    assert sum("the build phase was not started" in m for m in messages) >= STEPS // 2
    ctrl.close()  # its solve worker thread, so that later tests count threads from zero


def test_native_time_limit_gets_the_remaining_budget(registered) -> None:
    """A backend with a native limit is called in the caller's thread with what is left of the budget."""
    import threading

    seen = []

    class Native:
        name = "fault-native-limit"
        supports_time_limit = True

        def __init__(self):
            self.inner = solvers.get_backend("clarabel")

        def solve(self, qp, warm_start=None, time_limit=None):
            seen.append((time_limit, threading.current_thread() is threading.main_thread()))
            return self.inner.solve(qp, warm_start=warm_start)

    name = registered(Native())
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=name, time_budget=10.0)
    seen.clear()  # the calibration's solves, at construction
    result = run_scenario(sc, ctrl, steps=4)
    assert result.fallbacks == {}
    assert len(seen) == 4
    for limit, main in seen:
        assert main and 0.0 < limit < 10.0


def test_time_limit_status_within_a_budget_is_a_budget_fallback(registered) -> None:
    class Stopped:
        name = "fault-time-limit"
        supports_time_limit = True

        def solve(self, qp, warm_start=None, time_limit=None):
            return solvers.QPSolution(status=solvers.Status.TIME_LIMIT, message="time limit reached")

    name = registered(Stopped())
    sc = scenario("paper-case1-disturbed")
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=name, time_budget=1.0), steps=2)
    assert result.fallbacks == {"time-budget": 2}


def test_budget_worker_is_released_with_its_controller(registered) -> None:
    import gc
    import threading
    import time

    def workers() -> int:
        return sum(t.name == "lmpc-solve" and t.is_alive() for t in threading.enumerate())

    name = registered(Counting("fault-counting-threads"))
    sc = scenario("paper-case1")
    # an earlier test's controller that the garbage collector has not reached yet would be counted
    # here and released during the loop below: collect it first, and let its worker end
    gc.collect()
    before, settle = workers(), time.monotonic() + 2.0
    while time.monotonic() < settle:
        time.sleep(0.05)
        if workers() == before:
            break
        before = workers()
    for _ in range(20):
        ctrl = LMPC(sc.model, sc.trajectory, backend=name, time_budget=5.0)
        ctrl.control(0.0, sc.x0)
        del ctrl
    gc.collect()
    deadline = time.monotonic() + 10.0
    while workers() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert workers() == before
    with LMPC(sc.model, sc.trajectory, backend=name, time_budget=5.0) as ctrl:
        ctrl.control(0.0, sc.x0)
        assert workers() == before + 1
    deadline = time.monotonic() + 10.0
    while workers() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert workers() == before


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
def test_every_accepted_step_met_its_budget(backend: str) -> None:
    """A step recorded "ok" spent at most the budget before its certification; late answers fell back.

    Not a timing test: the controller compares the same clock, so whatever the machine's speed,
    an accepted step's phases before certification sum to no more than the budget.
    """
    if backend not in solvers.available_backends():
        pytest.skip(f"{backend} is not installed")
    sc = scenario("paper-case1-disturbed")
    budget = 0.004
    ctrl = LMPC(sc.model, sc.trajectory, backend=backend, horizon=20, time_budget=budget)
    result = run_scenario(sc, ctrl, steps=STEPS)
    _check(result, sc)
    for record in result.records:
        before_certify = sum(v for k, v in record.phases_s.items() if k != "certify")
        if record.status == "ok":
            assert before_certify <= budget
        else:
            assert record.fallback_reason == "time-budget"


def test_a_finite_state_where_the_law_overflows_is_an_error_never_a_nan_thrust() -> None:
    """x = [1e308, ...] is finite (accepted) but h(x) overflows: no thrust can be certified, so no thrust is applied."""
    from lmpc_cvx import InvalidArgumentError, SimulationError, simulate

    sc = scenario("paper-case1")
    x = np.array([1e308, 1e308, 0.0, 0.0, 0.0, 0.0])
    with np.errstate(all="ignore"):
        for ctrl in (Backstepping(sc.model, sc.trajectory), LMPC(sc.model, sc.trajectory, "clarabel")):
            with pytest.raises(InvalidArgumentError, match="outside the range where the law"):
                ctrl.control(0.0, x)
        with pytest.raises(SimulationError, match="outside the range where the law") as info:
            simulate(sc.plant, LMPC(sc.model, sc.trajectory, "clarabel"), sc.trajectory, x, 3)
    assert info.value.result.steps == 0
