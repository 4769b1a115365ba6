"""An answer refined on the active set it reveals (:mod:`solvers.polish`)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, available_backends, get_backend
from solvers.polish import polished

from .test_accuracy import mpc_qp


def _needs(*names: str) -> None:
    for name in names:
        if name not in available_backends():
            pytest.skip(f"{name} is not installed (pip install 'lmpc-cvx[{name}]')")


def random_qp(seed: int, sparse: bool = False) -> QP:
    """A random strictly convex QP: a box and a few two-sided rows, some of them active."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(3, 30)), int(rng.integers(0, 5))
    L = rng.standard_normal((n, n))
    P = L @ L.T + 1e-3 * np.eye(n)
    q = 10.0 * rng.standard_normal(n)
    A = rng.standard_normal((m, n))
    l, u = -rng.uniform(0.0, 1.0, m), rng.uniform(0.0, 1.0, m)
    if sparse:
        return QP(sp.csc_matrix(P), q, sp.csc_matrix(A), l, u, -np.ones(n), np.ones(n))
    return QP(P, q, A, l, u, -np.ones(n), np.ones(n))


@pytest.mark.parametrize("sparse", [False, True], ids=["dense", "sparse"])
def test_an_interior_point_answer_polished_is_the_active_set_solution(sparse: bool) -> None:
    """Clarabel's answers (tolerance 1e-10) polished: DAQP's (an exact active-set solver) to rounding."""
    _needs("clarabel", "daqp")
    worst = 0.0
    for seed in range(60):
        qp = random_qp(seed, sparse)
        z = polished(qp, get_backend("clarabel").solve(qp).x)
        assert z is not None, seed
        worst = max(worst, float(np.max(np.abs(z - get_backend("daqp").solve(random_qp(seed)).x))))
    assert worst <= 1e-10  # measured: 2.8e-13


def test_a_sparse_mpc_qp_with_equality_rows() -> None:
    """The dynamics' equality rows stay active: OSQP's answer (ADMM, 1e-7) polished is DAQP's, or better.

    On these QPs (144-234 variables, multipliers up to 1e5) Clarabel's answers are off by up to
    1.4e-5 and DAQP's (on the dense form) by up to 6e-9, with costs above the polished point's.
    """
    _needs("clarabel", "daqp", "osqp")
    for seed in range(10):
        qp = mpc_qp(seed)
        z = polished(qp, get_backend("osqp", eps_abs=1e-7, eps_rel=1e-7).solve(qp).x)
        assert z is not None, seed
        assert qp.primal_residual(z) <= 1e-12
        dense = QP(qp.P.toarray(), qp.q, qp.A.toarray(), qp.l, qp.u, *qp.bounds())
        exact = get_backend("daqp").solve(dense).x
        assert np.max(np.abs(z - exact)) <= 1e-7, seed  # measured: 6.2e-9
        for other in (exact, get_backend("clarabel").solve(qp).x):
            assert qp.objective(z) <= qp.objective(other) + 1e-9 * max(1.0, abs(qp.objective(other)))


def test_a_point_near_the_solution_gives_the_solution() -> None:
    """Active bounds left 5e-7 inside, or every entry moved by 1e-7: the same active set, the solution."""
    rng = np.random.default_rng(7)
    n = 12
    L = rng.standard_normal((n, n))
    qp = QP(L @ L.T + np.eye(n), 30.0 * rng.standard_normal(n), lb=-np.ones(n), ub=np.ones(n))
    exact = polished(qp, np.clip(-np.linalg.solve(qp.P, qp.q), -1.0, 1.0))
    assert exact is not None and 0 < np.sum(np.abs(exact) == 1.0) < n
    inside = np.where(np.abs(exact) == 1.0, exact * (1.0 - 5e-7), exact)
    for z in [inside] + [np.clip(exact + 1e-7 * rng.standard_normal(n), -1.0, 1.0) for _ in range(20)]:
        result = polished(qp, z)
        assert result is not None
        np.testing.assert_allclose(result, exact, rtol=0, atol=1e-12)


def test_a_wrong_guess_of_the_active_set_is_corrected() -> None:
    """A free variable within the guessing distance of its bound: fixed first, released by its multiplier's sign."""
    qp = QP(np.eye(2), np.array([-(1.0 - 5e-7), 3.0]), lb=-np.ones(2), ub=np.ones(2))
    z = polished(qp, np.array([1.0 - 5e-7, -1.0]))  # the solution; its first entry reads as at its bound
    assert z is not None
    np.testing.assert_allclose(z, [1.0 - 5e-7, -1.0], rtol=0, atol=1e-15)


def test_a_row_on_fixed_variables_only_is_left_to_their_bounds() -> None:
    """(12e) active on thrusts all at their bounds: a singular KKT system unless the row is left out."""
    P = np.diag([1.0, 2.0, 3.0])
    q = np.array([-5.0, -5.0, 0.3])  # the first two end at their upper bounds
    A = np.array([[1.0, 1.0, 0.0]])
    qp = QP(P, q, A, [-np.inf], [2.0], -np.ones(3), np.ones(3))  # the row is active, implied by the bounds
    z = polished(qp, np.array([1.0 - 1e-9, 1.0 - 1e-9, -0.0999]))
    assert z is not None
    np.testing.assert_allclose(z, [1.0, 1.0, -0.1], rtol=0, atol=1e-15)


@pytest.mark.parametrize("sparse", [False, True], ids=["dense", "sparse"])
def test_a_singular_kkt_system_gives_none(sparse: bool) -> None:
    """No curvature on the free variables (a linear cost inside the box): nothing to polish, None."""
    P = sp.csc_matrix((2, 2)) if sparse else np.zeros((2, 2))
    qp = QP(P, np.array([1.0, -1.0]), lb=-np.ones(2), ub=np.ones(2))
    assert polished(qp, np.array([0.0, 0.0])) is None


def test_an_exact_active_set_backends_answer_is_its_own_polish() -> None:
    """``exact_active_set`` (DAQP): polishing its answers changes them by rounding only, so the SQP skips it."""
    _needs("daqp", "clarabel")
    assert get_backend("daqp").exact_active_set and not get_backend("clarabel").exact_active_set
    for seed in range(30):
        qp = random_qp(seed)
        z = get_backend("daqp").solve(qp).x
        result = polished(qp, z)
        assert result is not None and np.max(np.abs(result - z)) <= 1e-12, seed
