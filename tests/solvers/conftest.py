"""Shared helpers for the tests of :mod:`solvers`: backend parameters, the
per-backend tolerance table, random QPs and a high-accuracy reference."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, QPSolution, Status, all_backends, get_backend, registry


@dataclass(frozen=True)
class Expect:
    """What a backend is expected to achieve on well-conditioned test QPs.

    Attributes
    ----------
    x_tol
        Bound on ``max|x - x_ref| / max(1, max|x_ref|)`` against the reference.
    residual
        Bound on the primal residual (constraint violation) and on the dual
        residual ``|Px + q + A'y + y_bounds|``.
    statuses
        Statuses accepted on a feasible QP.
    """

    x_tol: float
    residual: float
    statuses: frozenset[Status] = frozenset({Status.OPTIMAL})


# One row per built-in backend, as in osqp-python's tests/conftest.py.
EXPECT: dict[str, Expect] = {
    # Interior point, tol_gap/tol_feas 1e-8: converges quadratically near the
    # solution, so x is typically 1e-9 accurate; 1e-7 leaves a margin.
    "clarabel": Expect(x_tol=1e-7, residual=1e-7),
    # Proximal interior point, eps_abs 1e-8 / eps_rel 1e-9: same reasoning.
    "piqp": Expect(x_tol=1e-7, residual=1e-7),
    # Active set: the final KKT solve is exact up to rounding once the
    # active set is right (observed errors ~1e-11).
    "daqp": Expect(x_tol=1e-7, residual=1e-8),
    # Augmented Lagrangian with eps_abs 1e-9 on the residuals; x is about as
    # accurate as the residuals divided by the smallest eigenvalue of P
    # (0.1 in these QPs), hence 1e-6 with a margin.
    "proxqp": Expect(x_tol=1e-6, residual=1e-7),
    # Active set with HiGHS's default QP regularization (1e-7) of the
    # Hessian, which perturbs x by ~1e-7 (observed up to 1.2e-7).
    "highs": Expect(x_tol=1e-6, residual=1e-5),
    # ADMM to eps 1e-7, then polishing. Polishing usually recovers the
    # active-set solution exactly; when it fails OSQP returns the ADMM
    # iterate, whose error is about eps / lambda_min(P) ~ 1e-6, hence 1e-5.
    "osqp": Expect(x_tol=1e-5, residual=1e-5),
    # The cvxpy backends solve a reformulation (auxiliary t = F x with
    # P = F'F), so their tolerances act on a different problem: one order
    # of magnitude looser than the native backend for the IPM/active set.
    "cvxpy-clarabel": Expect(x_tol=1e-6, residual=1e-6),
    "cvxpy-piqp": Expect(x_tol=1e-6, residual=1e-6),
    "cvxpy-daqp": Expect(x_tol=1e-6, residual=1e-6),
    "cvxpy-proxqp": Expect(x_tol=1e-5, residual=1e-6),
    "cvxpy-osqp": Expect(x_tol=1e-5, residual=1e-5),
}


def backend_params(names: list[str] | None = None) -> list:
    """``pytest.param(name, id=name)`` per backend, skipped when not installed."""
    params = []
    for name in names if names is not None else list(EXPECT):
        cls = registry.backend_class(name)
        missing = cls.missing_requirement()
        marks = ()
        if missing is not None:
            marks = pytest.mark.skip(reason=f"{name}: package {missing[0]!r} not installed")
        params.append(pytest.param(name, id=name, marks=marks))
    return params


def test_expect_table_covers_every_backend() -> None:
    assert set(EXPECT) == set(all_backends())


# ------------------------------------------------------------------ QPs
def random_qp(
    seed: int,
    *,
    n: int = 12,
    m: int = 8,
    sparse: bool = False,
    n_eq: int = 2,
    box: bool = True,
    n_fixed: int = 0,
    scale: float = 3.0,
) -> QP:
    """A random strictly convex, feasible QP with some constraints active.

    ``P = MM'/n + 0.1 I``; the rows and bounds are built around an interior
    point ``x0``: ``n_eq`` equalities, the other rows two-sided with some
    sides infinite; box bounds (some infinite) when ``box``; ``n_fixed``
    variables with ``lb == ub``. ``scale`` sizes the linear cost so that the
    unconstrained minimizer lies outside the feasible set.
    """
    rng = np.random.default_rng(seed)
    if sparse:
        M = sp.random(n, n, density=0.3, random_state=rng, format="csc")
        P = (M @ M.T) / n + 0.1 * sp.eye(n, format="csc")
        A = sp.random(m, n, density=0.4, random_state=rng, format="csc")
        A = A + sp.csc_matrix((np.ones(m), (np.arange(m), np.arange(m) % n)), shape=(m, n))
        A_dense = A.toarray()
    else:
        M = rng.standard_normal((n, n))
        P = M @ M.T / n + 0.1 * np.eye(n)
        A = A_dense = rng.standard_normal((m, n))
    q = scale * rng.standard_normal(n)
    x0 = rng.uniform(-0.5, 0.5, n)
    Ax0 = A_dense @ x0
    l = Ax0 - rng.uniform(0.1, 1.0, m)
    u = Ax0 + rng.uniform(0.1, 1.0, m)
    l[:n_eq] = u[:n_eq] = Ax0[:n_eq]
    others = np.arange(n_eq, m)
    l[others[::3]] = -np.inf
    u[others[1::3]] = np.inf
    lb = ub = None
    if box or n_fixed:
        lb = x0 - rng.uniform(0.1, 1.0, n)
        ub = x0 + rng.uniform(0.1, 1.0, n)
        if not box:
            lb[:], ub[:] = -np.inf, np.inf
        else:
            lb[1::4] = -np.inf
            ub[2::4] = np.inf
        lb[n - n_fixed:] = ub[n - n_fixed:] = x0[n - n_fixed:]
    return QP(P, q, A, l, u, lb, ub)


def infeasible_rows_qp(dense: bool = True) -> QP:
    """``z1 >= 1`` and ``z1 <= 0`` as two rows of ``A``."""
    P = np.eye(3)
    A = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    l = np.array([1.0, -np.inf, -1.0])
    u = np.array([np.inf, 0.0, 1.0])
    if not dense:
        P, A = sp.csc_matrix(P), sp.csc_matrix(A)
    return QP(P, np.ones(3), A, l, u)


def infeasible_bounds_qp() -> QP:
    """A row ``z1 + z2 >= 3`` against the bounds ``0 <= z <= 1``."""
    return QP(
        np.eye(3), np.zeros(3), np.array([[1.0, 1.0, 0.0]]),
        np.array([3.0]), np.array([np.inf]), np.zeros(3), np.ones(3),
    )


_REFERENCE = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 500}


def reference(qp: QP) -> QPSolution:
    """High-accuracy solution from Clarabel (tolerances 1e-10)."""
    sol = get_backend("clarabel", **_REFERENCE).solve(qp)
    assert sol.status is Status.OPTIMAL, sol.message
    return sol


def x_error(x: np.ndarray, x_ref: np.ndarray) -> float:
    """``max|x - x_ref| / max(1, max|x_ref|)``."""
    return float(np.max(np.abs(x - x_ref)) / max(1.0, float(np.max(np.abs(x_ref)))))


@pytest.fixture
def clean_registry():
    """Restore the user part of the registry after the test."""
    saved = dict(registry._USER)
    yield
    registry._USER.clear()
    registry._USER.update(saved)
