"""The steady state of a controller allocates nothing that grows with the number of steps.

Each controller runs a closed loop (on the disturbed plant, so that every step's QP differs);
after a warm-up, the memory that Python's allocator holds (``tracemalloc``, which sees NumPy's
array buffers too) is compared before and after 300 more steps whose outputs are dropped.
Anything kept per step (a record, a QP, an array) would grow it by at least 56 bytes per step
(17 kB).

Two bounded interpreter pools look like growth to ``tracemalloc`` and are emptied before each
of the two readings, since neither is the controller's memory:

* CPython's type attribute cache (4096 entries) keeps a reference to the name of each attribute
  it caches, and some names are strings built per call (SciPy's ``format + "_matvec"``, names
  that the solvers' bindings look up while they convert sparse matrices). Such a string stays
  alive until another lookup takes its slot, so the cache fills slowly, by an amount that
  differs between processes (the slots follow the names' hashes, seeded per process): 12 kB
  over 300 PIQP sparse steps after a 1500-step warm-up in one run, nothing in another.
  ``sys._clear_type_cache()`` empties it.
* CPython's tuple free lists (up to 2000 tuples per length): a Numba call with exactly 20
  arguments leaves one 200-byte tuple on a free list per call until that list is full
  (measured: 200 kB over 1000 calls, then nothing). A full ``gc.collect()`` empties them.

With both emptied, the growth over 300 steps measured 56 to 112 bytes for every controller,
after warm-ups of 30 and of 200 steps alike (under three hash seeds), so the warm-up only has to
cover compilation, the solver's setup and first use.
"""

from __future__ import annotations

import gc
import sys
import tracemalloc

import numpy as np
import pytest

import solvers
from lmpc_cvx.factory import make_controller
from lmpc_cvx.scenarios import scenario

WARM_UP = 100
STEPS = 300
#: bytes allowed to remain after STEPS steps: 18x the most measured (112), an eighth of one 56-byte object per step
ALLOWED_GROWTH = 2_000

CASES = [("backstepping", {})] + [
    ("lmpc", {"backend": name, "form": form})
    for name in ("daqp", "osqp", "clarabel", "piqp", "proxqp", "highs")
    for form in ("condensed", "sparse")
    if form == "condensed" or name not in ("daqp", "proxqp")  # dense-only: the condensed form only
]


def _traced() -> int:
    """Bytes traced now, after emptying the interpreter's bounded pools (see the module's docstring)."""
    gc.collect()  # a full collection also empties the free lists
    clear = getattr(sys, "_clear_type_cache", None)  # CPython only
    if clear is not None:
        clear()
    return tracemalloc.get_traced_memory()[0]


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

    run(WARM_UP)  # compilation caches, the solver's setup and first use
    tracemalloc.start()
    try:
        run(20)
        before = _traced()
        run(STEPS)
        after = _traced()
        top = tracemalloc.take_snapshot().statistics("lineno")[:3]
    finally:
        tracemalloc.stop()
    assert after - before <= ALLOWED_GROWTH, (after - before, [str(s) for s in top])
