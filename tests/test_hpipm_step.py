"""The sparse form's step with HPIPM's active-set guess in one compiled call (lmpc_cvx.step.fused.hpipm_step).

The call is the pipeline's prepare and finish kernels around the backend's own load and guess
(:func:`solvers.hpipm_held.guess_step`); a QP the guess does not answer is solved on by the
backend (held inequalities, the interior point). So the closed loops with and without the call
must be equal bitwise: states, thrusts, fallbacks, statuses, iterations, objectives, margins.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pytest

from lmpc_cvx import LMPC, run_scenario, scenario
from lmpc_cvx.step import compiled
from solvers import registry

from .test_pipeline import CASES, _assert_same_counters, _assert_same_loop, _controller

pytestmark = pytest.mark.skipif(
    registry.backend_class("hpipm").missing_requirement() is not None,
    reason="hpipm not installed (pip install lmpc-cvx[hpipm])",
)


@pytest.fixture(autouse=True)
def _compiled_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled step compiles in this process (not in a second one meanwhile): every step after
    the first takes it, whatever Numba's cache holds (the background route has its own test)."""
    monkeypatch.setenv("LMPC_CVX_BACKGROUND_COMPILE", "0")


class Routes:
    """The routes of the compiled HPIPM steps (a spy on :func:`lmpc_cvx.step.compiled.hpipm_step`)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.routes: Counter[tuple[int, int]] = Counter()
        kernel = compiled.hpipm_step

        def spy(*args: Any) -> Any:
            answer = kernel(*args)
            self.routes[(int(answer[0]), int(answer[1]))] += 1
            return answer

        monkeypatch.setattr(compiled, "hpipm_step", spy)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("horizon", [5, 20])
def test_the_sparse_hpipm_step_is_one_compiled_call(case: str, horizon: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every step but a run's first (which chooses the cost scale) is one compiled call, and the
    closed loop is the loop's, bitwise, with the same counts of HPIPM's setups and updates."""
    routes = Routes(monkeypatch)
    name, options = CASES[case]
    options = {**options, "backend": "hpipm", "form": "sparse", "horizon": horizon}
    steps = 40
    sc, loop = _controller(name, False, **options)
    _, fused = _controller(name, True, **options)
    general = run_scenario(sc, loop, steps=steps)
    assert not routes.routes  # the loop takes no compiled step
    lean = run_scenario(sc, fused, steps=steps)
    _assert_same_loop(general, lean)
    _assert_same_counters(loop.solver, fused.solver)
    assert sum(routes.routes.values()) == steps - 1, routes.routes  # answered or solved on (the vessel: always)


def test_steps_the_guess_does_not_answer_are_solved_on_by_the_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    """At N = 20 on the disturbed Falcon, some compiled steps break more inequalities than the
    guess holds, and the interior point solves them: each such step's answer is the loop's, and
    guessed steps (none or some held) occur too."""
    from solvers.hpipm_kernels import BROKEN_INEQUALITIES

    routes = Routes(monkeypatch)
    options = {"backend": "hpipm", "form": "sparse", "horizon": 20}
    sc, loop = _controller("paper-case1-disturbed", False, **options)
    _, fused = _controller("paper-case1-disturbed", True, **options)
    general, lean = run_scenario(sc, loop, steps=150), run_scenario(sc, fused, steps=150)
    _assert_same_loop(general, lean)
    assert routes.routes[(compiled.NOT_GUESSED, BROKEN_INEQUALITIES)], routes.routes
    assert routes.routes[(compiled.DONE, compiled.READY)], routes.routes
    iterations = Counter(r.solver.iterations > 0 for r in lean.records[1:])
    assert iterations[True] and iterations[False], iterations  # the interior point, and guesses


@pytest.mark.parametrize("options", [{"max_iterations": 2}, {"time_budget": 10.0}, {"form": "condensed"}])
def test_sqp_a_time_budget_and_the_condensed_form_take_no_compiled_hpipm_step(
    options: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    routes = Routes(monkeypatch)
    sc, ctrl = _controller("paper-case1-disturbed", True, **{"backend": "hpipm", "form": "sparse", **options})
    run = run_scenario(sc, ctrl, steps=5)
    assert not routes.routes and run.fallbacks == {}


def test_arguments_that_do_not_pack_leave_the_steps_to_the_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the stable arguments do not pack into :data:`~lmpc_cvx.step.compiled.HPIPM_STABLE`
    (here a template that wants 64-bit CSC indices), no compiled step is taken and the closed
    loop is the loop's, bitwise; the call is made again once they pack."""
    from solvers.packing import array, template

    routes = Routes(monkeypatch)
    options = {"backend": "hpipm", "form": "sparse", "horizon": 10}
    sc, loop = _controller("paper-case1-disturbed", False, **options)
    _, fused = _controller("paper-case1-disturbed", True, **options)
    f1, i1 = array(np.float64), array(np.int64)
    wide = template(f1, array(np.int64, 2), template(*[i1] * 4, f1, i1, *[f1] * 6), *compiled.HPIPM_STABLE[3:])
    original = compiled.HPIPM_STABLE
    monkeypatch.setattr(compiled, "HPIPM_STABLE", wide)
    general, lean = run_scenario(sc, loop, steps=20), run_scenario(sc, fused, steps=20)
    _assert_same_loop(general, lean)
    assert not routes.routes
    monkeypatch.setattr(compiled, "HPIPM_STABLE", original)
    fused.runner.pipeline._hpipm_packed = ()  # packed again (a new Hessian would do it too)
    run_scenario(sc, fused, steps=5)
    assert sum(routes.routes.values()) == 4, routes.routes


def test_words_of_another_template_are_refused_with_a_warning_and_the_loop_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Words whose signature is not the one the call was compiled for (a call cached before its
    template changed): the call does nothing (``NOT_PACKED``), the step warns that Numba's cache
    is stale and takes the loop, and the closed loop is the loop's, bitwise."""
    from solvers import packing

    routes = Routes(monkeypatch)
    options = {"backend": "hpipm", "form": "sparse", "horizon": 10}
    sc, loop = _controller("paper-case1-disturbed", False, **options)
    _, fused = _controller("paper-case1-disturbed", True, **options)
    real = packing.signature
    monkeypatch.setattr(packing, "signature", lambda ty: real(ty) ^ 1)
    general = run_scenario(sc, loop, steps=10)
    with pytest.warns(RuntimeWarning, match="empty Numba's cache"):
        lean = run_scenario(sc, fused, steps=10)
    _assert_same_loop(general, lean)
    assert set(routes.routes) == {(compiled.NOT_PACKED, compiled.NOT_PACKED)}, routes.routes


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_the_compiled_hpipm_step_serves_any_vehicle_and_horizon(
    integrator: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Random vehicles (2-8 thrusters) and horizons 1-30: the compiled step's closed loop is the loop's, bitwise."""
    from lmpc_cvx import Trajectory, simulate
    from lmpc_cvx.scenarios import falcon_equivalent_R
    from tests.test_kernels import _falcon_and_models

    rng = np.random.default_rng(7)
    trajectories = [Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5), Trajectory.figure_eight(1.5, 0.4)]
    routes = Routes(monkeypatch)
    for i, model in enumerate(_falcon_and_models(4)):
        trajectory = trajectories[i % 2]
        R = 1e-4 if i < 2 else falcon_equivalent_R(model)
        horizon = int(rng.integers(1, 31))
        x0 = np.concatenate((trajectory.p(0.0), [0.0, 0.0, 0.0, 0.0]))
        runs = []
        for compiled_step in (False, True):
            ctrl = LMPC(model, trajectory, "hpipm", form="sparse", R=R, horizon=horizon, integrator=integrator)
            if not compiled_step:
                ctrl.runner._compiled_step = lambda *args: None  # type: ignore[method-assign]
            runs.append(simulate(model, ctrl, trajectory, x0, 20, 0.1))
        np.testing.assert_array_equal(runs[0].x, runs[1].x)
        np.testing.assert_array_equal(runs[0].thrust, runs[1].thrust)
    assert routes.routes[(compiled.DONE, compiled.READY)]


_COLD = """
import json, time
from lmpc_cvx import LMPC, run_scenario, scenario
from lmpc_cvx.step import compiled
sc = scenario("paper-case1-disturbed")
kernel = compiled.hpipm_step
ctrl = LMPC(sc.model, sc.trajectory, "hpipm", form="sparse", horizon=10)
loop = LMPC(sc.model, sc.trajectory, "hpipm", form="sparse", horizon=10)
loop.runner._compiled_step = lambda *args: None
first = run_scenario(sc, ctrl, steps=4)
compiling = ctrl.runner.pipeline._hpipm_compiling[1][0]
started, before = bool(compiling.names), len(kernel.overloads)
deadline = time.time() + 300
while not compiling.done() and time.time() < deadline:
    time.sleep(0.2)
later = run_scenario(sc, ctrl, steps=6)
hits = sum(kernel.stats.cache_hits.values())
same = [run_scenario(sc, loop, steps=n).thrust.tolist() == r.thrust.tolist() for n, r in ((4, first), (6, later))]
print(json.dumps([started, before, len(kernel.overloads), hits, same]))
"""


def test_a_cold_cache_compiles_the_step_in_a_second_process_meanwhile(tmp_path: Any) -> None:
    """With Numba's cache empty and two CPUs, the compiled HPIPM step is compiled by a second
    process while the steps take the runner's loop; once it is in the cache the steps load it
    (a cache hit, not a compilation here) and take it, with the loop's thrusts throughout."""
    import json
    import os
    import subprocess
    import sys

    from lmpc_cvx.kernels.background import _cpus

    if _cpus() < 2:
        pytest.skip("one CPU: the step compiles in this process")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "LMPC_CVX_BACKGROUND_COMPILE": "1"}
    done = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    started, before, after, hits, same = json.loads(done.stdout)
    assert started and before == 0  # the loop's steps while the second process compiles
    assert after == 1 and hits == 1  # then loaded from the cache
    assert same == [True, True]


class _Compiling:
    """A background compilation that never ends (its process is not started): records its stop."""

    names = ("lmpc_cvx.step.compiled.hpipm_step",)

    def __init__(self) -> None:
        self.stopped = False

    def done(self) -> bool:
        return self.stopped

    def stop(self) -> None:
        self.stopped = True

    def wait(self) -> bool:
        return False


def test_one_background_compilation_per_types_and_a_deadline(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two controllers of the same types wait for one second process, not one each; past the
    background's TIMEOUT it is stopped with a warning and the call compiles here."""
    from lmpc_cvx.kernels import background
    from lmpc_cvx.step import calls

    started: list[_Compiling] = []

    def start(jobs: Any) -> Any:
        if jobs[0][0] is not compiled.hpipm_step:  # the pipeline's own kernels: nothing in the background
            return background.Compilation(None, ())
        started.append(_Compiling())
        return started[-1]

    routes = Routes(monkeypatch)  # compiled.hpipm_step is its spy from here on
    monkeypatch.setattr(background, "start", start)
    monkeypatch.setattr(calls, "_COMPILING", {})
    sc = scenario("paper-case1-disturbed")
    controllers = [LMPC(sc.model, sc.trajectory, "hpipm", form="sparse", horizon=10) for _ in range(2)]
    for ctrl in controllers:
        run_scenario(sc, ctrl, steps=4)
    assert len(started) == 1 and not routes.routes  # one compilation, the loop's steps meanwhile
    monkeypatch.setattr(background, "TIMEOUT", 0.0)
    with pytest.warns(RuntimeWarning, match="took over 0 s: this process compiles it"):
        run_scenario(sc, controllers[0], steps=4)
    assert started[0].stopped and routes.routes  # then the call, compiled here
