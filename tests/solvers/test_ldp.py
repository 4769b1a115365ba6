"""The least-distance form of a dense QP (solvers.ldp) and the DAQP backend's ``factorization`` option.

The kernels are checked against LAPACK (scipy): for ``P`` with eigenvalues in [0.1, 10]
(``cond(P) = 100``) and ``n <= 61``, Cholesky's and the triangular inverse's forward errors
are bounded by a small multiple of ``n eps cond(P)`` relative, below 1e-12 (6.8e-13 for
``n = 61``); observed: 3e-14. The backend's two factorizations solve the same QP to DAQP's exact active-set
answer, so they agree as two DAQP answers do (``AGREE``, 1e-9; observed 1e-15).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl

from solvers import QP, get_backend, registry
from solvers.errors import InvalidOptionError
from solvers.ldp import COND_LIMIT, factor, least_distance, primal

from .qp_cases import random_qp, x_error

needs_daqp = pytest.mark.skipif(
    not registry.backend_class("daqp").is_installed(), reason="daqp not installed (pip install lmpc-cvx[daqp])"
)

#: Two DAQP answers of one QP (exact active-set solutions: rounding only).
AGREE = 1e-9


def _spd(n: int, seed: int, low: float = 0.1, high: float = 10.0) -> np.ndarray:
    """A symmetric positive definite matrix with eigenvalues spread over [low, high]."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    values = np.geomspace(low, high, n) if n > 1 else np.array([high])
    P = (Q * values) @ Q.T
    return 0.5 * (P + P.T)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 17, 40, 61])
def test_the_factor_and_its_inverse_are_lapacks(n: int) -> None:
    P = _spd(n, n)
    L, U = np.zeros((n, n)), np.full((n, n), 7.0)  # U's lower triangle is overwritten with zeros
    assert factor(P, L, U)
    R = sl.cholesky(P, lower=False)  # P = R'R
    np.testing.assert_allclose(L, R.T, rtol=0, atol=1e-12 * np.abs(R).max())
    inverse = sl.solve_triangular(R, np.eye(n), lower=False)
    np.testing.assert_allclose(U, inverse, rtol=0, atol=1e-12 * np.abs(inverse).max())
    assert np.all(np.tril(U, -1) == 0.0)


@pytest.mark.parametrize(
    "kind",
    ["indefinite", "singular", "nan", "infinite", "ill-conditioned"],
)
def test_a_matrix_the_form_cannot_use_is_refused(kind: str) -> None:
    n = 6
    P = _spd(n, 1)
    if kind == "indefinite":
        P = P - (np.linalg.eigvalsh(P).min() + 1.0) * np.eye(n)  # smallest eigenvalue -1
    elif kind == "singular":
        v = np.ones(n) / np.sqrt(n)
        P = np.outer(v, v)  # rank one
    elif kind == "nan":
        P[3, 3] = np.nan
    elif kind == "infinite":
        P[2, 2] = np.inf
    else:  # cond(P) = 1e8, above DAQP's refinement limit
        P = _spd(n, 2, low=1e-4, high=1e4)
    assert not factor(P, np.zeros((n, n)), np.zeros((n, n)))


def test_the_condition_limit_is_daqps_estimate() -> None:
    """Accepted up to ``max (P^-1)_ii * max P_ii <= COND_LIMIT``, refused above it."""
    n = 4
    for scale, accepted in ((0.99, True), (1.01, False)):
        P = np.diag([1.0, 1.0, 1.0, 1.0 / (scale * COND_LIMIT)])
        assert factor(P, np.zeros((n, n)), np.zeros((n, n))) == accepted


@pytest.mark.parametrize("bounds", [True, False])
def test_the_least_distance_form_is_its_formulas(bounds: bool) -> None:
    n, m = 9, 3
    rng = np.random.default_rng(3)
    P, q, A = _spd(n, 3), rng.standard_normal(n), rng.standard_normal((m, n))
    L, U = np.zeros((n, n)), np.zeros((n, n))
    M, g = np.full(((n if bounds else 0) + m, n), np.nan), np.full(n, np.nan)
    assert least_distance(P, q, A, bounds, L, U, M, g)
    inverse = np.linalg.inv(sl.cholesky(P, lower=False))
    want = np.vstack((inverse, A @ inverse)) if bounds else A @ inverse
    np.testing.assert_allclose(M, want, rtol=0, atol=1e-12 * np.abs(want).max())
    np.testing.assert_allclose(g, inverse.T @ q, rtol=0, atol=1e-12 * np.abs(g).max())
    y, x = rng.standard_normal(n), np.empty(n)
    primal(U, y, x)
    np.testing.assert_allclose(x, inverse @ y, rtol=0, atol=1e-12 * np.abs(x).max())
    # in y = R x the objective and the constraints are those of x
    assert 0.5 * y @ y + g @ y == pytest.approx(0.5 * x @ P @ x + q @ x, rel=1e-12)
    np.testing.assert_allclose(M @ y, np.concatenate((x, A @ x)) if bounds else A @ x, rtol=1e-12, atol=1e-12)


FAMILIES = {
    "mpc-dense": {"n": 60, "m": 1, "n_eq": 0},
    "equalities": {"n": 20, "m": 8, "n_eq": 3},
    "fixed-vars": {"n": 16, "n_fixed": 2},
    "rows-only": {"box": False},
    "bounds-only": {"m": 0, "n_eq": 0},
    "sparse": {"n": 56, "m": 37, "n_eq": 30, "sparse": True},
}


@needs_daqp
@pytest.mark.parametrize("family", list(FAMILIES))
def test_both_factorizations_solve_the_same_qp(family: str) -> None:
    options = FAMILIES[family]
    own, ldp = get_backend("daqp", factorization="daqp"), get_backend("daqp", factorization="ldp")
    for seed in range(5):  # a setup, then updates (the working set carried over)
        qp = random_qp(seed, **options)
        a, b = own.solve(qp), ldp.solve(qp)
        assert ldp.least_distance and not own.least_distance
        assert a.status is b.status and a.status.value == "optimal", (a.message, b.message)
        assert x_error(b.x, a.x) <= AGREE
        assert b.objective == pytest.approx(a.objective, rel=AGREE, abs=AGREE)
        np.testing.assert_allclose(b.y, a.y, rtol=0, atol=AGREE * max(1.0, np.abs(a.y).max(initial=0.0)))
        if a.y_bounds is not None:
            np.testing.assert_allclose(b.y_bounds, a.y_bounds, rtol=0, atol=AGREE * max(1.0, np.abs(a.y_bounds).max()))
    assert (ldp.setups, ldp.updates) == (1, 4)


@needs_daqp
def test_the_update_gives_daqp_the_least_distance_form_of_the_qp() -> None:
    backend = get_backend("daqp", factorization="ldp")
    for seed in (0, 1):
        qp = random_qp(seed, n=12, m=2, n_eq=0)
        backend.solve(qp)
        arrays, plain = backend._arrays, backend._plain
        np.testing.assert_array_equal(plain["H"], qp.P_dense())  # the QP as loaded
        np.testing.assert_array_equal(arrays["H"], np.eye(qp.n))
        L, U, M, g = np.zeros((12, 12)), np.zeros((12, 12)), np.zeros((14, 12)), np.zeros(12)
        assert least_distance(plain["H"], plain["f"], plain["A"], True, L, U, M, g)
        np.testing.assert_array_equal(arrays["A"], M)
        np.testing.assert_array_equal(arrays["f"], g)
        assert "H" not in backend._updated  # the identity is never updated


@needs_daqp
def test_auto_forms_the_least_distance_problem_from_its_size_on() -> None:
    from solvers.daqp_ import LDP_MIN_VARIABLES

    for n, expected in ((LDP_MIN_VARIABLES - 1, False), (LDP_MIN_VARIABLES, True)):
        backend = get_backend("daqp")
        assert backend.factorization == "auto"
        backend.solve(random_qp(0, n=n, m=1, n_eq=0))
        assert backend.least_distance is expected


@needs_daqp
def test_a_hessian_the_form_cannot_use_is_left_to_daqp() -> None:
    """A singular P (DAQP regularizes it) at setup, or later: DAQP takes the QP as it is, rightly solved."""
    first = random_qp(0, n=10, m=2, n_eq=0)
    singular = QP(np.zeros((10, 10)), first.q, first.A, first.l, first.u, first.lb, first.ub)  # an LP in a box
    own = get_backend("daqp", factorization="daqp")
    backend = get_backend("daqp", factorization="ldp")
    backend.solve(first)
    assert backend.least_distance and backend.setups == 1
    got, want = backend.solve(singular), own.solve(singular)
    assert not backend.least_distance and backend.setups == 2  # set up anew, with the QP as it is
    assert got.status is want.status
    np.testing.assert_array_equal(got.x, want.x)
    assert backend.solve(first).x == pytest.approx(own.solve(first).x, abs=AGREE)  # until the next setup
    assert not backend.least_distance
    fresh = get_backend("daqp", factorization="ldp")
    fresh.solve(singular)
    assert not fresh.least_distance and fresh.setups == 1


@needs_daqp
def test_the_bare_call_is_daqp_on_the_qp_as_it_is() -> None:
    """In the least-distance setup, the bare call gives DAQP the QP (DAQP factors P), on a DAQP of its own."""
    qps = [random_qp(seed, n=40, m=1, n_eq=0) for seed in (5, 6, 7)]
    backend = get_backend("daqp", factorization="ldp")
    calls = backend.bare_calls(qps)
    assert backend.least_distance and backend._plain_model is not backend._model
    own = get_backend("daqp", factorization="daqp")
    for call, qp in zip(calls, qps):
        x, _, flag, _ = call()
        assert flag == 1
        assert x_error(np.asarray(x), own.solve(qp).x) <= AGREE


@needs_daqp
@pytest.mark.parametrize("value", ["lu", "", None, 1])
def test_an_unknown_factorization_is_refused(value: object) -> None:
    with pytest.raises(InvalidOptionError, match=r"factorization must be one of 'auto', 'daqp', 'ldp', got") as info:
        get_backend("daqp", factorization=value)
    assert info.value.option == "factorization"
