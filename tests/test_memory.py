"""The steady state of a controller allocates nothing that grows with the number of steps.

Each controller runs a closed loop (on the disturbed plant, so that every step's QP differs);
after a warm-up, the memory that Python's allocator holds (``tracemalloc``, which sees NumPy's
array buffers too) is compared before and after 300 more steps whose outputs are dropped.
Anything kept per step (a record, a QP, an array) would grow it by at least 56 bytes per step
(17 kB). The warm-up is long (1500 steps) because bounded interpreter caches keep filling for
a while: CPython's type attribute cache (4096 entries) holds the attribute names that SciPy
builds per call (``format + "_matvec"``), which measured 77 kB after 1500 sparse steps and
nothing more over the next 2500.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import solvers
from lmpc_cvx.factory import make_controller
from lmpc_cvx.scenarios import scenario

WARM_UP = 1500
STEPS = 300
#: bytes allowed to remain after STEPS steps: far less than one 56-byte object per step
ALLOWED_GROWTH = 8_000

CASES = [("backstepping", {})] + [
    ("lmpc", {"backend": name, "form": form})
    for name in ("daqp", "osqp", "clarabel", "piqp", "proxqp", "highs")
    for form in ("condensed", "sparse")
]


@pytest.mark.parametrize("controller, options", CASES, ids=lambda v: v if isinstance(v, str) else "-".join(v.values()))
def test_steady_state_memory_does_not_grow_with_the_steps(controller: str, options: dict) -> None:
    backend = options.get("backend")
    if backend is not None and backend not in solvers.available_backends():
        pytest.skip(f"backend {backend!r} is not installed (pip install 'lmpc-cvx[{backend}]')")
    sc = scenario("paper-case1-disturbed")
    ctrl = make_controller(controller, sc.model, sc.trajectory, **options)
    ctrl.reset()
    state = {"x": np.array(sc.x0, dtype=float), "t": 0.0}
    force = np.asarray(sc.disturbance, dtype=float)

    def run(n: int) -> None:
        for _ in range(n):
            u, _record = ctrl.control(state["t"], state["x"])
            state["x"] = sc.plant.step(state["x"], u, sc.dt, disturbance=force)
            state["t"] += sc.dt

    run(WARM_UP)  # compilation caches, the solver's setup, first-use and bounded interpreter caches
    tracemalloc.start()
    try:
        run(20)
        before = tracemalloc.get_traced_memory()[0]
        run(STEPS)
        after = tracemalloc.get_traced_memory()[0]
        top = tracemalloc.take_snapshot().statistics("lineno")[:3]
    finally:
        tracemalloc.stop()
    assert after - before <= ALLOWED_GROWTH, (after - before, [str(s) for s in top])
