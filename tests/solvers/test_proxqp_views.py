"""The ProxQP backend's handles on ProxQP's memory, kept from setup to setup.

:class:`~solvers.proxqp_.ProxQPBackend` makes its view of ``results.x`` once per setup:
ProxQP sizes ``results.x`` when the solver is made, and a solve from its default start writes
it in place (blocks of its workspace copied into it); after a warm-started solve, which
assigns the warm start to it, the backend makes the view again. These tests hold the backend
to that after every kind of solve it makes (solved, stopped at the iteration limit,
warm-started, infeasible), comparing the kept view with a view made after the solve.
"""

from __future__ import annotations

import numpy as np
import pytest

from solvers import QP, LeanAnswer, Status, get_backend

from .qp_cases import random_qp

pytest.importorskip("proxsuite", reason="pip install 'lmpc-cvx[proxqp]'")

#: QP families of one structure each, as in test_fast_path.py: the controller's condensed QP
#: (ProxQP's own layout: given as it is), equality rows, rows only, bounds only.
FAMILIES = {
    "mpc-dense": {"n": 20, "m": 1, "n_eq": 0},
    "equalities": {},
    "rows-only": {"box": False, "n_eq": 0},
    "bounds-only": {"m": 0, "n_eq": 0},
}


def assert_view_is_proxqps(backend: object) -> None:
    """The kept view and a fresh one are the same memory, and so the same numbers."""
    fresh = backend._solver.results.x  # type: ignore[attr-defined]
    kept = backend._x  # type: ignore[attr-defined]
    assert kept.__array_interface__["data"][0] == fresh.__array_interface__["data"][0]
    assert kept.shape == fresh.shape
    np.testing.assert_array_equal(kept, fresh)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_the_kept_view_of_x_stays_proxqps_through_solves_and_updates(family: str) -> None:
    backend = get_backend("proxqp")
    qps = [random_qp(seed, **FAMILIES[family]) for seed in range(60, 66)]
    for k, qp in enumerate(qps):
        answer = backend.resolve(qp) if k % 2 else backend.solve(qp)
        assert_view_is_proxqps(backend)
        x = answer.x
        assert x is not None and x.base is None  # the answer owns its copy
        np.testing.assert_array_equal(x, backend._x)
    assert (backend.setups, backend.updates) == (1, len(qps) - 1)


def test_the_kept_view_survives_a_warm_start_and_the_iteration_limit() -> None:
    backend = get_backend("proxqp", max_iter=2)  # stops before it converges
    qp = random_qp(70, box=False, n_eq=0)  # no bounds: ProxQP takes a warm start
    first = backend.solve(qp)
    assert first.status is Status.MAX_ITERATIONS
    assert_view_is_proxqps(backend)
    backend.solve(qp, warm_start=np.ones(qp.n))
    assert_view_is_proxqps(backend)


def test_the_kept_view_survives_an_infeasible_qp() -> None:
    backend = get_backend("proxqp", max_iter=50)
    feasible = random_qp(71, n_eq=0)
    backend.solve(feasible)
    A, l, u = feasible.A.copy(), feasible.l.copy(), feasible.u.copy()
    i, k = np.flatnonzero(np.isfinite(l) & np.isfinite(u))[:2]
    A[k] = A[i]  # the same row twice, with sides that exclude each other
    l[i], u[i], l[k], u[k] = 1.0, 2.0, -2.0, -1.0
    infeasible = QP(feasible.P, feasible.q, A, l, u, feasible.lb, feasible.ub)
    assert infeasible.structure == feasible.structure
    answer = backend.resolve(infeasible)
    assert not isinstance(answer, LeanAnswer) and answer.status is not Status.OPTIMAL
    assert_view_is_proxqps(backend)
    backend.resolve(feasible)
    assert_view_is_proxqps(backend)


def test_a_new_setup_makes_a_new_view() -> None:
    backend = get_backend("proxqp")
    backend.solve(random_qp(72, n=5, m=2, n_eq=0))
    first = backend._x
    backend.solve(random_qp(72, n=7, m=2, n_eq=0))  # another structure: a new solver
    assert backend.setups == 2 and backend._x.shape == (7,) and first.shape == (5,)
    assert_view_is_proxqps(backend)
