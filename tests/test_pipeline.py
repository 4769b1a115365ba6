"""The one step pipeline (lmpc_cvx.step): the fused DAQP call against the pipeline's loop, faults, buffers.

With DAQP on the condensed form, a usual step is one compiled call
(:func:`lmpc_cvx.step.compiled.condensed_step` with ``mode=WHOLE``) made of the same prepare and finish kernels as
the loop of :class:`lmpc_cvx.step.runner.Runner`, with DAQP's own update and solve on the
backend's workspace between them, so the closed loops must be equal bitwise: states, thrusts,
fallbacks, iterations, objectives and contraction margins.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from lmpc_cvx import LMPC, run_scenario, scenario
from lmpc_cvx.factory import _with_scenario_options, make_controller
from lmpc_cvx.step import compiled
from solvers import registry
from solvers.base import RawResult

STEPS = 30
NATIVE = [
    name
    for name in ("daqp", "osqp", "clarabel", "piqp", "proxqp", "highs")
    if registry.backend_class(name).is_installed()
]


needs_daqp = pytest.mark.skipif("daqp" not in NATIVE, reason="daqp not installed (pip install lmpc-cvx[daqp])")


def _controller(name: str, fused: bool, **options: Any) -> tuple[Any, LMPC]:
    sc = scenario(name)
    ctrl = make_controller("lmpc", sc.model, sc.trajectory, **_with_scenario_options(sc, "lmpc", options))
    assert isinstance(ctrl, LMPC)
    if not fused:
        ctrl.runner._compiled_step = lambda *args: None  # type: ignore[method-assign]
    return sc, ctrl


def _runs(name: str, steps: int = STEPS, **options: Any) -> tuple[Any, Any, LMPC]:
    sc, loop = _controller(name, False, **options)
    _, fused = _controller(name, True, **options)
    return run_scenario(sc, loop, steps=steps), run_scenario(sc, fused, steps=steps), fused


def _assert_same_loop(general: Any, lean: Any) -> None:
    np.testing.assert_array_equal(lean.x, general.x)
    np.testing.assert_array_equal(lean.thrust, general.thrust)
    assert lean.fallbacks == general.fallbacks
    for a, b in zip(lean.records, general.records):
        assert (a.status, a.fallback_reason) == (b.status, b.fallback_reason)
        sa, sb = a.solver, b.solver
        for field in ("solver", "status", "message", "iterations", "subproblems", "repaired", "warm_started"):
            assert getattr(sa, field) == getattr(sb, field), field
        assert sa.contraction_margin == sb.contraction_margin
        assert sa.contraction_satisfied == sb.contraction_satisfied
        assert sa.objective == sb.objective
        assert set(a.phases_s) == set(b.phases_s)


CASES = {
    "falcon": ("paper-case1-disturbed", {}),
    "shifted": ("paper-case2-disturbed", {"warm_start": "shifted"}),
    "unsaturated": ("paper-case1", {"auxiliary": "unsaturated"}),
    "no-contraction": ("paper-case1", {"contraction": False}),
    "asymmetric-box": ("bluerov2-sine-disturbed", {}),
    "six-thrusters": ("supply-vessel-sine-disturbed", {}),
}


def _sparse_daqp() -> Any:
    """A DAQP backend that takes the sparse form (``dense_only = False``: the QP scattered into dense arrays)."""

    class SparseDAQP(registry.backend_class("daqp")):  # type: ignore[misc, valid-type]
        dense_only = False

    return SparseDAQP()


def _flaky(kind: str) -> Any:
    """A DAQP backend whose every third native answer is spoiled as ``kind`` says."""
    base = registry.backend_class("daqp")

    class Flaky(base):  # type: ignore[misc, valid-type]
        name = f"flaky-{kind}"
        dense_only = False  # takes the sparse form too (scattered into dense arrays): the test drives its loop

        def __init__(self) -> None:
            super().__init__()
            self.calls = 0

        def _solve(self, qp: Any, warm_start: Any) -> RawResult:
            self.calls += 1
            if self.calls % 3 == 0 and kind == "raises":
                raise RuntimeError("native crash")
            raw = super()._solve(qp, warm_start)
            if self.calls % 3:
                return raw
            if kind == "nan":
                return raw._replace(x=np.full(qp.n, np.nan))
            if kind == "infeasible":
                return raw._replace(code=-1)
            if kind == "outside":  # out of the box: repaired or rejected by the certification
                return raw._replace(x=raw.x * 1.5)
            if kind == "rounding":  # a bound excess within the projection tolerance: clipped
                return raw._replace(x=np.clip(raw.x * (1 + 1e-12), -1 - 1e-12, 1 + 1e-12))
            raise AssertionError(kind)

    return Flaky()


#: the fallback reason of each spoiled answer, None: accepted (a NaN ``x`` with an optimal code is turned
#: into NUMERICAL_ERROR by the backend's answer conversion, hence "not-solved")
SPOILED = {"raises": "solver-error", "nan": "not-solved", "infeasible": "infeasible", "rounding": None}


@needs_daqp
@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("kind", ["raises", "nan", "infeasible", "outside", "rounding"])
def test_a_spoiled_answer_is_a_recorded_fallback(kind: str, form: str) -> None:
    """Every third native answer spoiled: those steps fall back with the documented reason, the others are accepted."""
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=_flaky(kind), form=form)
    run = run_scenario(sc, ctrl, steps=STEPS)
    spoiled = [r for k, r in enumerate(run.records) if (k + 1) % 3 == 0]
    clean = [r for k, r in enumerate(run.records) if (k + 1) % 3]
    assert all(r.status == "ok" for r in clean)
    if kind == "outside":  # 1.5 times the answer: rejected by the certification where it leaves the box or (12e)
        assert {r.fallback_reason for r in spoiled} <= {None, "bounds", "contraction"}
        assert any(r.fallback_reason for r in spoiled)
    elif SPOILED[kind] is None:
        assert all(r.status == "ok" for r in spoiled)
    else:
        assert {r.fallback_reason for r in spoiled} == {SPOILED[kind]}
    box = ctrl.box
    assert np.all(run.thrust >= box.lower) and np.all(run.thrust <= box.upper)
    assert all(r.solver.contraction_satisfied for r in run.records)


# --- one compiled kernel per form -----------------------------------------------------------
@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_every_step_of_a_form_is_one_compiled_signature(form: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Prepare, finish and (DAQP) the whole step call one kernel with one set of argument types.

    So a run compiles one entry of :mod:`lmpc_cvx.step.compiled` (a cold start compiles it once):
    the arguments a prepare or a finish does not read (``NO_DAQP``, the unused outputs, a
    prepare's ``P``) have the types of the ones they stand for.
    """
    name = f"{form}_step"
    kernel = getattr(compiled, name)
    calls: list[tuple[int, tuple[Any, ...]]] = []

    def spy(*args: Any) -> Any:
        calls.append((int(args[-1]), tuple(kernel.typeof_pyval(a) for a in args)))
        return kernel(*args)

    monkeypatch.setattr(compiled, name, spy)
    sc = scenario("paper-case1-disturbed")
    for backend in [b for b in ("daqp", "osqp", "clarabel") if b in NATIVE]:
        solver: Any = _sparse_daqp() if (backend, form) == ("daqp", "sparse") else backend  # DAQP: dense only
        run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=solver, form=form), steps=4)
    modes = {mode for mode, _ in calls}
    assert {compiled.PREPARE, compiled.FINISH} <= modes
    if form == "condensed" and "daqp" in NATIVE:
        assert compiled.WHOLE in modes
    assert len({types for _, types in calls}) == 1


# --- the condensed DAQP step in one compiled call (lmpc_cvx.compiled_step) ---------------------
class Routes:
    """Records the routes of lmpc_cvx.step.compiled.condensed_step's whole steps (a spy on the kernel).

    ``before``, if given, is called with the number of the call (from 1) before each whole step.
    """

    def __init__(self, monkeypatch: pytest.MonkeyPatch, before: Any = None) -> None:
        self.routes: list[int] = []
        kernel = compiled.condensed_step

        def spy(*args: Any) -> Any:
            whole = args[-1] & compiled.WHOLE == compiled.WHOLE  # with SHIFTED too
            if whole and before is not None:
                before(len(self.routes) + 1)
            answer = kernel(*args)
            if whole:
                self.routes.append(int(answer[0]))
            return answer

        monkeypatch.setattr(compiled, "condensed_step", spy)


def _assert_same_counters(a: Any, b: Any) -> None:
    """The two backends' setups, updates and time-limit state are the same."""
    for name in ("setups", "updates", "_call_time_limit", "_loaded_time_limit"):
        assert getattr(a, name) == getattr(b, name), name


def _lean_loop(sc: Any, backend: Any, compiled_step: bool, steps: int = STEPS, ctrl: Any = None) -> Any:
    ctrl = LMPC(sc.model, sc.trajectory, backend=backend) if ctrl is None else ctrl
    if not compiled_step:
        ctrl.runner._compiled_step = lambda *args: None  # type: ignore[method-assign]
    return run_scenario(sc, ctrl, steps=steps)


#: CASES, and the Falcon's QP given to DAQP in its least-distance form (solvers.ldp; "auto" takes it
#: for the six thrusters' 60 variables, not for the Falcon's 20)
DAQP_CASES = {**CASES, "least-distance": ("paper-case1-disturbed", {"backend_options": {"factorization": "ldp"}})}


@needs_daqp
@pytest.mark.parametrize("case", list(DAQP_CASES))
def test_the_condensed_daqp_step_is_one_compiled_call(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from lmpc_cvx.step.compiled import DONE
    from solvers.daqp_ import LDP_MIN_VARIABLES

    name, options = DAQP_CASES[case]
    routes = Routes(monkeypatch)
    general, lean, ctrl = _runs(name, backend="daqp", form="condensed", **options)
    _assert_same_loop(general, lean)
    assert routes.routes == [DONE] * (STEPS - 1)
    solver: Any = ctrl.solver
    assert solver.least_distance is (case == "least-distance" or solver._plain["f"].shape[0] >= LDP_MIN_VARIABLES)
    assert ctrl.solver.updates == STEPS - 1  # type: ignore[attr-defined]  # counted as resolve counts them
    for record in lean.records[1:]:
        assert set(record.phases_s) == {"warm_start", "linearize", "build", "solve", "certify"}
        assert all(value >= 0.0 for value in record.phases_s.values())
        assert record.time_s >= sum(record.phases_s.values()) - 1e-9


def test_a_condensed_kernel_given_words_of_another_template_raises_what_to_do(monkeypatch: pytest.MonkeyPatch) -> None:
    """A condensed prepare whose words are not of the template it was compiled for (a kernel cached
    before the template changed) has no loop to fall back to: it raises, naming the stale cache."""
    from solvers import packing

    real = packing.signature
    monkeypatch.setattr(packing, "signature", lambda ty: real(ty) ^ 1)
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, "osqp", form="condensed")
    with pytest.raises(RuntimeError, match="condensed_step was compiled .* empty Numba's cache"):
        ctrl.control(0.0, sc.x0)


@needs_daqp
def test_an_unusual_daqp_answer_leaves_the_compiled_step_as_the_lean_step_leaves_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """An iteration limit of 2: DAQP stops on the steps that need more (exit flag -4), both routes alike."""
    from lmpc_cvx.step.compiled import DONE, UNUSUAL
    from solvers import get_backend

    sc = scenario("paper-case1-disturbed")
    backends = [get_backend("daqp", settings={"iter_limit": 2}) for _ in range(2)]
    lean = _lean_loop(sc, backends[0], compiled_step=False)
    routes = Routes(monkeypatch)
    compiled_run = _lean_loop(sc, backends[1], compiled_step=True)
    _assert_same_loop(lean, compiled_run)
    _assert_same_counters(*backends)
    assert UNUSUAL in routes.routes and DONE in routes.routes
    limited = [r for r in compiled_run.records[1:] if r.solver.status == "max_iterations"]  # after the first step
    assert len(limited) == routes.routes.count(UNUSUAL) and all(r.fallback_reason for r in limited)


@needs_daqp
def test_a_failed_daqp_update_in_the_compiled_step_is_a_solver_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """DAQP's update replaced, at one step, by a C function that fails: the step falls back as ``resolve`` would.

    The lean route is given the same failure where it meets it: a backend whose ``_update``
    raises what the DAQP backend raises for a negative update flag.
    """
    numba = pytest.importorskip("numba")
    from lmpc_cvx.step.compiled import DONE, UPDATE_FAILED
    from solvers.errors import NativeSolverError

    @numba.cfunc("int32(int32, voidptr, voidptr)")
    def failing(mask: int, work: Any, qp: Any) -> int:
        return -3

    FAIL_AT = 7  # the update of this step fails (the first step sets DAQP up: no update)
    base = registry.backend_class("daqp")

    class FailingUpdate(base):  # type: ignore[misc, valid-type]
        def __init__(self) -> None:
            super().__init__()
            self.calls = 0

        def _update(self, qp: Any) -> None:
            self.calls += 1
            if self.calls == FAIL_AT - 1:
                raise NativeSolverError("DAQP update failed with exit flag -3")
            super()._update(qp)

    sc = scenario("paper-case1-disturbed")
    failing_update = FailingUpdate()
    lean = _lean_loop(sc, failing_update, compiled_step=False)
    backend = registry.backend_class("daqp")()

    def sabotage(call: int) -> None:  # the compiled call of step k is the k-th (step 0 sets DAQP up)
        if call == FAIL_AT - 1:
            handles = backend.native_handles()
            assert handles is not None
            handles.functions[0] = failing.address  # these handles only: the failure resets the backend

    routes = Routes(monkeypatch, sabotage)
    compiled_run = _lean_loop(sc, backend, compiled_step=True)
    _assert_same_loop(lean, compiled_run)
    _assert_same_counters(failing_update, backend)
    # the step after the failure sets DAQP up again (the lean step), then the compiled step resumes
    assert routes.routes[FAIL_AT - 1 :] == [DONE] * (STEPS - 1 - FAIL_AT)
    assert routes.routes.count(UPDATE_FAILED) == 1
    failed = compiled_run.records[FAIL_AT - 1]
    assert failed.solver.status == "solver_error" and failed.fallback_reason
    assert "DAQP update failed with exit flag -3" in failed.solver.message


@needs_daqp
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_the_compiled_step_serves_any_vehicle_horizon_and_trajectory(
    integrator: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Random vehicles (2-8 thrusters), horizons 1-14, both built-in trajectories and a trajectory of
    the user's (derivatives from Python): the compiled step's closed loop is the lean step's, bitwise."""
    from lmpc_cvx import Trajectory, simulate
    from lmpc_cvx.scenarios import falcon_equivalent_R
    from lmpc_cvx.step.compiled import BLOCK, DONE
    from tests.test_kernels import _falcon_and_models

    rng = np.random.default_rng(5)
    sine = Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5)
    own = Trajectory(  # a trajectory of the user's: no compiled derivatives
        lambda t: np.stack((0.4 * t, 0.5 * np.sin(0.3 * t)), axis=-1),
        lambda t: np.stack((0.4 + 0 * t, 0.15 * np.cos(0.3 * t)), axis=-1),
        lambda t: np.stack((0 * t, -0.045 * np.sin(0.3 * t)), axis=-1),
        lambda t: np.stack((0 * t, -0.0135 * np.cos(0.3 * t)), axis=-1),
    )
    trajectories = [sine, Trajectory.figure_eight(1.5, 0.4), own]
    routes = Routes(monkeypatch)
    for i, model in enumerate(_falcon_and_models(3)):
        trajectory = trajectories[i % 3]
        R = 1e-4 if i < 2 else falcon_equivalent_R(model)
        horizon = int(rng.integers(1, 15))
        x0 = np.concatenate((trajectory.p(0.0), [0.0, 0.0, 0.0, 0.0]))
        runs = []
        for compiled_step in (False, True):
            ctrl = LMPC(model, trajectory, "daqp", R=R, horizon=horizon, integrator=integrator)
            if not compiled_step:
                ctrl.runner._compiled_step = lambda *args: None  # type: ignore[method-assign]
            routes.routes.clear()
            runs.append(simulate(model, ctrl, trajectory, x0, steps=8))
        lean, compiled_run = runs
        _assert_same_loop(lean, compiled_run)
        assert routes.routes == [DONE] * 7, (i, routes.routes)  # every step after the first
        b = ctrl.pipeline.buffers
        layout = b.layout
        views = {"t": b.t, "D": b.D, "h": b.ws.h, "x_bar": b.ws.x_bar, "A": b.lin.A, "G": b.condensed.G}
        views.update({"H": b.condensed.H, "Arow": b.Arow, "u": b.u, "lb": b.lb, "stamps": b.stamps})
        for name, view in views.items():  # the attributes are the block's views the kernel reads
            k = BLOCK.index(name)
            assert view.ctypes.data == b.block.ctypes.data + 8 * int(layout[k, 0]), name
            assert view.shape == tuple(int(d) for d in layout[k, 1 : 1 + view.ndim]), name


@needs_daqp
def test_a_bare_call_and_a_time_limit_mid_run_leave_the_compiled_step_as_the_lean_step(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """At step 5 the controller's backend makes a bare call (a new setup whose problem points at
    copies), at step 9 a solve with a time limit (loaded, then unloaded): the compiled step hands
    those steps to the general route and takes the others, bitwise as the lean step."""
    from lmpc_cvx.step.compiled import DONE, NOT_UPDATED

    sc = scenario("paper-case1-disturbed")

    def meddling(ctrl: LMPC) -> LMPC:
        control, count = ctrl.control, [0]

        def wrapped(t: float, x: np.ndarray) -> Any:
            count[0] += 1
            if count[0] in (5, 9):
                ref = ctrl.reference(t)
                contraction, h_sat = ctrl.contraction_at(x, t, ref)
                lin = ctrl.linearize(*ctrl.warm_start_trajectory(x, ref, None, h_sat), ref)
                qp = ctrl.build(x, lin, contraction)
                if count[0] == 5:
                    ctrl.solver.bare_call(qp)()  # type: ignore[attr-defined]
                else:
                    ctrl.solver.solve(qp, time_limit=10.0)
            return control(t, x)

        ctrl.control = wrapped  # type: ignore[method-assign]
        return ctrl

    backends = [registry.backend_class("daqp")() for _ in range(2)]
    lean = _lean_loop(sc, None, False, ctrl=meddling(LMPC(sc.model, sc.trajectory, backend=backends[0])))
    routes = Routes(monkeypatch)
    compiled_run = _lean_loop(sc, None, True, ctrl=meddling(LMPC(sc.model, sc.trajectory, backend=backends[1])))
    _assert_same_loop(lean, compiled_run)
    _assert_same_counters(*backends)
    assert NOT_UPDATED in routes.routes and routes.routes.count(DONE) >= STEPS - 4


@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_the_kernels_records_are_the_block_arrays_of_the_buffers(form: str) -> None:
    """``step.compiled.records`` reads every array of the block where Buffers made it, with its shape
    (Numba does not check bounds: a view at a wrong offset or of a wrong shape would read other numbers)."""
    sc = scenario("bluerov2-sine-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, "osqp", horizon=7, form=form)
    b = ctrl.pipeline.buffers
    r = compiled.records(b.block, b.layout, True, bool(ctrl.box.symmetric))
    read = [r.t, r.offsets, *r.ref, *r.ws, *r.lin, *r.gains]
    read += [a for a in r.vehicle if isinstance(a, np.ndarray)] + [a for a in r.box if isinstance(a, np.ndarray)]
    read += [*r.costs, *r.qp, *r.constraints, *r.sparse, r.q_scaled, r.stamps, r.plan, r.z]
    assert len(read) == len(compiled.BLOCK)
    for k, (name, array) in enumerate(zip(compiled.BLOCK, read)):
        offset, shape = int(b.layout[k, 0]), tuple(int(d) for d in b.layout[k, 1 : 1 + array.ndim])
        assert array.ndim == compiled.BLOCK_NDIM[k], name
        assert array.ctypes.data == b.block.ctypes.data + 8 * offset or array.size == 0, name
        assert array.shape == shape, name
    assert np.array_equal(r.vehicle.M, sc.model.M) and np.array_equal(r.box.lower, ctrl.box.lower)
    assert np.array_equal(r.gains.Kp, ctrl.law.Kp) and r.vehicle.coriolis


@needs_daqp
def test_a_new_run_chooses_its_cost_scale_in_the_loop_then_steps_in_one_call(monkeypatch: pytest.MonkeyPatch) -> None:
    """The first step of each run takes the loop (it chooses the cost scale, sets DAQP up); the others one call."""
    routes = Routes(monkeypatch)
    sc, ctrl = _controller("paper-case1-disturbed", True, backend="daqp")
    run_scenario(sc, ctrl, steps=5)
    run_scenario(sc, ctrl, steps=5)  # resets the controller: a new cost scale
    assert routes.routes == [compiled.DONE] * 8


@needs_daqp
@pytest.mark.parametrize("options", [{"max_iterations": 2}, {"time_budget": 10.0}, {"form": "sparse"}])
def test_sqp_a_time_budget_and_the_sparse_form_take_the_loop(
    options: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    routes = Routes(monkeypatch)
    # DAQP refuses the sparse form; a subclass that takes it (scattered into dense arrays) shows the route
    backend = _sparse_daqp() if options.get("form") == "sparse" else "daqp"
    sc, ctrl = _controller("paper-case1-disturbed", True, backend=backend, **options)
    run = run_scenario(sc, ctrl, steps=5)
    assert routes.routes == [] and run.fallbacks == {}


@pytest.mark.parametrize(("form", "integrator"), [("condensed", "euler"), ("condensed", "rk4"), ("sparse", "euler")])
def test_the_kernels_called_by_address_are_compiled_for_the_types_their_callers_pass(
    form: str, integrator: str
) -> None:
    """A step's kernels call one another by address (step.phases): each address is of the callee compiled for the
    types its caller passes. Compiled afresh, the callers (whose calls compile or find each callee for the types
    they pass) add no compiled version to any callee."""
    import numba

    from lmpc_cvx.step import phases

    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, "daqp" if form == "condensed" else "osqp", form=form, integrator=integrator)
    run_scenario(sc, ctrl, steps=3)
    if form == "condensed":
        callers = (compiled.condensed_step, phases.prepare_condensed, phases.finish_condensed)
    else:
        callers = (compiled.sparse_step, phases.prepare_sparse, phases.finish_sparse)
    callees = (phases.sine_derivatives, phases.predict, phases.linearize, phases.condense, phases.sparse_values)
    callees += callers[1:]
    before = {kernel: set(kernel.overloads) for kernel in callees}
    assert all(before[kernel] for kernel in callees[1:4] if kernel is not phases.condense or form == "condensed")
    for caller in callers:
        for signature in list(caller.overloads):
            fresh = numba.njit(cache=False, no_cfunc_wrapper=True, no_cpython_wrapper=True)(caller.py_func)
            fresh.compile(signature)
    assert {kernel: set(kernel.overloads) for kernel in callees} == before


_SECOND_PROCESS = """
from numba.core import event

compiled = []


class Compiles(event.Listener):
    def on_start(self, e):
        function = e.data["dispatcher"].py_func
        compiled.append(f"{function.__module__}.{function.__qualname__}")

    def on_end(self, e):
        pass


event.register("numba:compile", Compiles())
from lmpc_cvx import LMPC, run_scenario, scenario

sc = scenario("paper-case1-disturbed")
for backend, form in (("daqp", "condensed"), ("osqp", "sparse")):
    run_scenario(sc, LMPC(sc.model, sc.trajectory, backend, form=form), steps=3)
print(" ".join(name for name in compiled if name.startswith(("lmpc_cvx", "solvers"))))
"""


def test_a_second_process_loads_every_kernel_of_the_step_from_the_cache(tmp_path: Any) -> None:
    """The entries, the kernels they call by address and the plant's are cached (Numba's ``cache=True``): in an empty
    cache a first process compiles them (both forms), a second one compiles none of them. With two CPUs the first
    process leaves the linearization and the QP's kernels to the background compilation
    (:mod:`lmpc_cvx.kernels.background`), which compiles them in a process of its own."""
    import os
    import subprocess
    import sys

    from lmpc_cvx.kernels import background

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), background.SWITCH: "1"}
    command = [sys.executable, "-c", _SECOND_PROCESS]
    first, second = (
        subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout.split() for _ in "12"
    )
    for kernel in ("step.compiled.condensed_step", "step.compiled.sparse_step", "kernels.horizon.predict"):
        assert f"lmpc_cvx.{kernel}" in first, first
    elsewhere = ("kernels.horizon.linearize", "kernels.qp.condense", "kernels.qp.sparse_values")
    if background._cpus() >= 2:
        assert not any(f"lmpc_cvx.{kernel}" in first for kernel in elsewhere), first
    assert second == []


@pytest.mark.parametrize(("backend", "form"), [("clarabel", "sparse"), ("osqp", "sparse"), ("osqp", "condensed")])
@pytest.mark.parametrize("budget", [None, 50.0])
def test_the_initial_point_is_made_only_for_a_backend_that_reads_it(
    backend: str, form: str, budget: float | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A backend with ``uses_warm_start = False`` (Clarabel's interior point) is given ``None``,
    and the pipeline makes no initial point for it; one that reads it (OSQP) gets the pipeline's,
    on the usual step and on the budgeted loop, and both runs stay free of fallbacks."""
    if backend not in NATIVE:
        pytest.skip(f"{backend} not installed")
    from lmpc_cvx.step.pipeline import Pipeline
    from solvers.backend import BackendBase

    made, given = [], []
    initial_point, resolve, solve = Pipeline.initial_point, BackendBase.resolve, BackendBase.solve

    def spy_point(self: Any) -> Any:
        made.append(1)
        return initial_point(self)

    def spy_resolve(self: Any, qp: Any, warm_start: Any = None, time_limit: Any = None) -> Any:
        given.append(warm_start is not None)
        return resolve(self, qp, warm_start, time_limit)

    def spy_solve(self: Any, qp: Any, warm_start: Any = None, time_limit: Any = None) -> Any:
        given.append(warm_start is not None)
        return solve(self, qp, warm_start, time_limit)

    monkeypatch.setattr(Pipeline, "initial_point", spy_point)
    monkeypatch.setattr(BackendBase, "resolve", spy_resolve)
    monkeypatch.setattr(BackendBase, "solve", spy_solve)
    sc, ctrl = _controller("paper-case1-disturbed", False, backend=backend, form=form, time_budget=budget)
    run = run_scenario(sc, ctrl, steps=6)
    reads = registry.backend_class(backend).uses_warm_start
    assert run.fallbacks == {} and given
    assert all(g is reads for g in given) and bool(made) is reads  # resolve sets up through solve: given twice
