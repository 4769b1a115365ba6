"""DAQP's C API from compiled code (solvers.daqp_native) against the backend's own update and solve.

:func:`~solvers.daqp_native.update_and_solve` makes the two C calls that ``Model.update`` and
``Model.solve`` make, on the same workspace, so a sequence of QPs solved alternately through
it and through :meth:`~solvers.BackendBase.solve` must give bitwise the answers of a second
backend that takes the same sequence through ``solve`` only (the working set carries over
between the two routes). The handles must be refused where they would be wrong: before a
setup, for a subclass that changes the loading or the solve, and when the problem no longer
points at the backend's arrays (after the bare call).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
import pytest

from solvers import QP, get_backend, registry

from .qp_cases import random_qp

pytestmark = pytest.mark.skipif(
    not registry.backend_class("daqp").is_installed(), reason="daqp not installed (pip install lmpc-cvx[daqp])"
)

DENSE_FAMILIES = {
    "mpc-dense": {"n": 20, "m": 1, "n_eq": 0},
    "fixed-vars": {"n_fixed": 2},
    "rows-only": {"box": False},
    "bounds-only": {"m": 0, "n_eq": 0},
}


def _load(backend: Any, qp: QP) -> None:
    """Write ``qp`` into the backend's arrays as its ``_update`` does, without DAQP's update."""
    backend._H.out[...] = qp.P
    backend._A.out[...] = qp.A
    backend._f[...] = qp.q
    backend._load_sides(qp)


def _update_and_solve(handles: Any) -> tuple[int, int, int, float]:
    """:func:`solvers.daqp_compiled.update_and_solve` on the handles."""
    from solvers.daqp_compiled import update_and_solve

    h = handles
    return update_and_solve(h.functions, h.work, h.qp, h.mask, h.pointers, h.expected, h.result, h.x, h.lam)


def _native_solve(backend: Any, qp: QP) -> tuple[int, int, int, np.ndarray]:
    handles = backend.native_handles()
    assert handles is not None
    _load(backend, qp)
    code, flag, iterations, _ = _update_and_solve(handles)
    return int(code), int(flag), int(iterations), handles.x.copy()


@pytest.mark.parametrize("family", list(DENSE_FAMILIES))
def test_the_compiled_update_and_solve_is_the_backends_bitwise(family: str) -> None:
    from solvers.daqp_native import SOLVED

    options = DENSE_FAMILIES[family]
    reference, mixed = get_backend("daqp"), get_backend("daqp")
    first = random_qp(0, **options)
    reference.solve(first)
    mixed.solve(first)
    for seed in range(1, 9):
        qp = random_qp(seed, **options)
        expected = reference.solve(qp)
        if seed % 3 == 0:  # every third QP through solve: the working set passes both ways
            got = mixed.solve(qp)
            np.testing.assert_array_equal(got.x, expected.x)
            continue
        code, flag, iterations, x = _native_solve(mixed, qp)
        assert code == SOLVED
        assert flag == 1 and iterations == expected.iterations
        np.testing.assert_array_equal(x, expected.x)
        handles = mixed.native_handles()
        lam = handles.lam  # DAQP's multipliers: those of the bounds first, then of the rows
        np.testing.assert_array_equal(lam[mixed._n_bounds :], expected.y)
        if mixed._n_bounds:
            np.testing.assert_array_equal(lam[: mixed._n_bounds], expected.y_bounds)
        assert handles.result[2] == expected.extras["fval"]  # DAQPResult's fval, nodes as Model.solve's
        assert int(handles.result.view(np.int32)[10]) == expected.extras["nodes"]


def test_the_handles_are_refused_when_the_problem_points_elsewhere() -> None:
    """The bare call updates DAQP with copies of the arrays: nothing is called until ``solve`` restores them."""
    from solvers.daqp_native import NOT_ATTEMPTED, SOLVED

    qp = random_qp(0, n=20, m=1, n_eq=0)
    backend, reference = get_backend("daqp"), get_backend("daqp")  # reference: the same calls through solve
    for b in (backend, reference):
        b.solve(qp)
        b.bare_call(qp)()
    code, _, _, _ = _native_solve(backend, random_qp(1, n=20, m=1, n_eq=0))
    assert code == NOT_ATTEMPTED  # nothing called: DAQP's state is the reference's
    for b in (backend, reference):
        b.solve(qp)  # Model.update with the backend's own arrays again
    code, _, _, x = _native_solve(backend, qp)
    assert code == SOLVED
    np.testing.assert_array_equal(x, reference.solve(qp).x)


def test_there_are_no_handles_before_a_setup_after_a_reset_or_for_a_subclass() -> None:
    backend = get_backend("daqp")
    assert backend.native_handles() is None
    qp = random_qp(0, n=20, m=1, n_eq=0)
    backend.solve(qp)
    first = backend.native_handles()
    assert first is not None and backend.native_handles() is first  # found once per setup
    backend.reset()
    assert backend.native_handles() is None
    backend.solve(qp)
    second = backend.native_handles()
    assert second is not None and second is not first and second.model is not first.model
    backend.solve(random_qp(0, n=12, m=8, n_eq=2))  # another structure (equality rows): another setup
    third = backend.native_handles()
    assert third is not None and third is not second

    class Changed(registry.backend_class("daqp")):  # type: ignore[misc]
        def _run(self, qp: Any, warm_start: Any) -> Any:
            return super()._run(qp, warm_start)

    changed = Changed()
    changed.solve(qp)
    assert changed.native_handles() is None
    patched = get_backend("daqp")
    patched.solve(qp)
    patched._primal = patched._primal  # type: ignore[method-assign]  # an instance's own method
    assert patched.native_handles() is None


def test_the_handles_are_found_not_assumed() -> None:
    """The workspace points back at the problem found; arrays the model does not point at are not found."""
    import ctypes

    from solvers.daqp_native import locate

    backend = get_backend("daqp")
    backend.solve(random_qp(0, n=20, m=1, n_eq=0))
    handles = backend.native_handles()
    assert handles is not None
    assert ctypes.c_uint64.from_address(handles.work).value == handles.qp  # DAQPWorkspace.qp
    n, m = handles.x.shape[0], handles.lam.shape[0]
    copies = {key: value.copy() for key, value in backend._arrays.items()}
    assert locate(backend._model, copies, n, m, backend._n_bounds) is None
    assert locate(backend._model, backend._arrays, n, m + 1, backend._n_bounds) is None  # other dimensions


def test_a_failed_update_is_the_models() -> None:
    """Bounds that cross (lower > upper): DAQP's update fails, with the flag ``Model.update`` returns."""
    from solvers.daqp_native import UPDATE_FAILED

    qp = random_qp(0, n=20, m=1, n_eq=0)
    backend = get_backend("daqp")
    backend.solve(qp)
    handles = backend.native_handles()
    assert handles is not None
    reference = get_backend("daqp")
    reference.solve(qp)
    for b in (backend, reference):
        b._arrays["blower"][0] = b._arrays["bupper"][0] + 1.0
    flag = reference._model.update(**reference._updated)
    code, got, _, _ = _update_and_solve(handles)
    assert code == UPDATE_FAILED and got == flag and flag < 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the compiled clock reads CLOCK_MONOTONIC (Linux)")
def test_the_compiled_clock_is_perf_counters() -> None:
    from solvers.native import clock, monotonic

    address = clock()
    assert address != 0
    scratch = np.zeros(2, dtype=np.int64)
    for _ in range(100):
        before = time.perf_counter()
        now = monotonic(address, scratch)
        after = time.perf_counter()
        # perf_counter rounds to the nanosecond, as does the timespec: the order is exact up to that
        assert before - 1e-9 <= now <= after + 1e-9
    assert monotonic(0, scratch) == 0.0
