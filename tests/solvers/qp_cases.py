"""Test data for :mod:`solvers`: the per-backend tolerance table, backend
parameters, random and infeasible QPs, and a high-accuracy reference.

Imported by the test modules of this folder with ``from .qp_cases import``
(pytest imports them as ``tests.solvers.<module>``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, QPSolution, Status, get_backend, registry


@dataclass(frozen=True)
class Expect:
    """What a backend is expected to achieve on the well-conditioned test QPs.

    Attributes
    ----------
    x_tol
        Bound on ``max|x - x_ref| / max(1, max|x_ref|)`` against the reference.
    residual
        Bound on the primal residual (constraint violation) and on the dual
        residual ``max|Px + q + A'y + y_bounds|``.
    known_failures
        Non-usable statuses a backend is known to return now and then on
        feasible QPs (an upstream bug); such cases are reported as xfail.
    infeasible
        Status returned on the hand-built infeasible QPs.
    """

    x_tol: float
    residual: float
    known_failures: frozenset[Status] = frozenset()
    infeasible: Status = Status.PRIMAL_INFEASIBLE


# One row per built-in backend (as in osqp-python's tests/conftest.py), for
# the random QPs of random_qp(): P = MM'/n + 0.1 I, so lambda_min(P) >= 0.1.
# The reference is Clarabel at 1e-12 (off by at most ~2e-9 from DAQP's exact
# active-set solutions on these QPs).
EXPECT: dict[str, Expect] = {
    # Interior point at 1e-10: x converges like the square root of the gap
    # at near-degenerate constraints; worst observed 1.6e-7.
    "clarabel": Expect(x_tol=1e-6, residual=1e-7),
    # Proximal interior point at 1e-10: same reasoning; worst observed 3e-7.
    "piqp": Expect(x_tol=1e-6, residual=1e-7),
    # Dual active set: once the active set is right, the final KKT solve is
    # exact up to rounding (observed 2e-9, i.e. the reference's own error).
    "daqp": Expect(x_tol=1e-7, residual=1e-8),
    # Proximal augmented Lagrangian at eps_abs 1e-9: the x error is about
    # the residuals over lambda_min(P) = 0.1, ~1e-8 (observed 8e-9).
    # ProxQP 0.8's infeasibility detection does not fire on the infeasible
    # test QPs: it runs to max_iter, a non-usable status (see proxqp_.py).
    "proxqp": Expect(x_tol=1e-7, residual=1e-7, infeasible=Status.MAX_ITERATIONS),
    # Active set with HiGHS's default Hessian regularization 1e-7, which
    # shifts x by ~1e-7 (observed 6e-7) and leaves dual residuals ~1e-6.
    # HiGHS 1.16's QP solver sometimes ends in kSolveError (see highs_.py).
    "highs": Expect(x_tol=1e-5, residual=1e-5, known_failures=frozenset({Status.NUMERICAL_ERROR})),
    # ADMM to eps 1e-7, then polishing: polishing usually recovers the
    # active-set solution (observed 2e-9); when it fails OSQP returns the
    # ADMM iterate, off by about eps / lambda_min(P) ~ 1e-6: hence 1e-5.
    "osqp": Expect(x_tol=1e-5, residual=1e-5),
    # Interior point (Riccati) to HPIPM's absolute tolerances 1e-8: x within ~4e-8 of
    # the reference on the test QPs. No infeasibility detection: an infeasible QP ends at
    # HPIPM's minimal step (NUMERICAL_ERROR) or at its iteration limit.
    "hpipm": Expect(x_tol=1e-6, residual=1e-7, infeasible=Status.NUMERICAL_ERROR),
    # The cvxpy backends solve a reformulation (t = F x, P = F'F) with the
    # native solver's tolerances, so their accuracy matches the native
    # backend's (observed: identical worst cases); same bounds.
    "cvxpy-clarabel": Expect(x_tol=1e-6, residual=1e-7),
    "cvxpy-piqp": Expect(x_tol=1e-6, residual=1e-7),
    "cvxpy-daqp": Expect(x_tol=1e-6, residual=1e-7),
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
    pattern_seed: int = 0,
) -> QP:
    """A random strictly convex, feasible QP with some constraints active.

    ``P = MM'/n + 0.1 I`` (so ``lambda_min(P) >= 0.1``). The rows and bounds
    are built around a point ``x0``: the first ``n_eq`` rows are
    equalities, the others two-sided with every third lower side and every
    third upper side infinite. With ``box``, bounds on every variable (some
    sides infinite); the last ``n_fixed`` variables have ``lb == ub``. The
    linear cost puts the unconstrained minimizer outside the feasible set.

    The structure (sizes, sparsity pattern, finite masks) depends only on
    the keyword arguments and ``pattern_seed``; ``seed`` draws the numbers.
    """
    rng = np.random.default_rng(seed)
    if sparse:
        pattern = np.random.default_rng(pattern_seed)
        M = _sparse_pattern(pattern, n, n, min(0.3, 3.0 / n), rng)
        P = (M @ M.T) / n + 0.1 * sp.eye(n, format="csc")
        A = _sparse_pattern(pattern, m, n, 0.4, rng)
        A_dense = A.toarray()
    else:
        M = rng.standard_normal((n, n))
        P = M @ M.T / n + 0.1 * np.eye(n)
        A = A_dense = rng.standard_normal((m, n))
    q = 3.0 * rng.standard_normal(n)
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
        lb = np.full(n, -np.inf)
        ub = np.full(n, np.inf)
        if box:
            lb = x0 - rng.uniform(0.1, 1.0, n)
            ub = x0 + rng.uniform(0.1, 1.0, n)
            lb[1::4] = -np.inf
            ub[2::4] = np.inf
        lb[n - n_fixed :] = ub[n - n_fixed :] = x0[n - n_fixed :]
    return QP(P, q, A, l, u, lb, ub)


def _sparse_pattern(
    pattern: np.random.Generator, rows: int, cols: int, density: float, values: np.random.Generator
) -> sp.csc_matrix:
    """Random CSC matrix: positions from ``pattern``, values from ``values``.

    Every row gets at least one entry (on column ``row % cols``).
    """
    mask = pattern.random((rows, cols)) < density
    mask[np.arange(rows), np.arange(rows) % cols] = True
    r, c = np.nonzero(mask)
    return sp.csc_matrix(
        (values.uniform(0.5, 1.5, r.size) * values.choice([-1, 1], r.size), (r, c)), shape=(rows, cols)
    )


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
        np.eye(3),
        np.zeros(3),
        np.array([[1.0, 1.0, 0.0]]),
        np.array([3.0]),
        np.array([np.inf]),
        np.zeros(3),
        np.ones(3),
    )


_REFERENCE = {"eps_abs": 1e-12, "eps_rel": 1e-12, "max_iter": 500}


def reference(qp: QP) -> QPSolution:
    """High-accuracy solution from Clarabel (tolerances 1e-12); skips without Clarabel."""
    if not registry.backend_class("clarabel").is_installed():
        pytest.skip("the reference solver (clarabel) is not installed")
    sol = get_backend("clarabel", **_REFERENCE).solve(qp)
    assert sol.status is Status.OPTIMAL, sol.message
    return sol


def first_installed() -> str:
    """Name of the preferred installed backend; skips when there is none."""
    names = [n for n in EXPECT if registry.backend_class(n).is_installed()]
    if not names:
        pytest.skip("no solver backend is installed")
    return names[0]


def x_error(x: np.ndarray, x_ref: np.ndarray) -> float:
    """``max|x - x_ref| / max(1, max|x_ref|)``."""
    return float(np.max(np.abs(x - x_ref)) / max(1.0, float(np.max(np.abs(x_ref)))))


def complementarity(qp: QP, sol: QPSolution) -> float:
    """Largest violation of the sign and complementarity conditions of the duals.

    With the convention of :mod:`solvers.qp`, ``y[i] > 0`` needs a finite
    ``u[i]`` with ``A[i] x = u[i]``, ``y[i] < 0`` a finite ``l[i]`` with
    ``A[i] x = l[i]``; likewise for ``y_bounds``. Returns
    ``max(|y+ * (u - Ax)|, |y- * (Ax - l)|)`` over rows and bounds, with the
    slack of an infinite side taken as 1 (so a multiplier there counts fully).
    """
    assert sol.x is not None and sol.y is not None
    pairs = [(sol.y, qp.A @ sol.x, qp.l, qp.u)]
    if sol.y_bounds is not None:
        lb, ub = qp.bounds()
        pairs.append((sol.y_bounds, sol.x, lb, ub))
    worst = 0.0
    for y, value, lo, hi in pairs:
        upper_slack = np.where(np.isfinite(hi), hi - value, 1.0)
        lower_slack = np.where(np.isfinite(lo), value - lo, 1.0)
        violation = np.concatenate((np.maximum(y, 0) * np.abs(upper_slack), np.maximum(-y, 0) * np.abs(lower_slack)))
        if violation.size:
            worst = max(worst, float(violation.max()))
    return worst
