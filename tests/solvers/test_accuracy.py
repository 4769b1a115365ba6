"""``Status.OPTIMAL`` means the requested tolerance was met (:mod:`solvers.accuracy`).

OSQP's polishing and HiGHS's regularized active-set solver report success for answers that
miss it; their backends check every optimal answer and report a miss as inaccurate.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, Status, available_backends, get_backend
from solvers.accuracy import SLACK, shortfall


def mpc_qp(seed: int) -> QP:
    """A random linear MPC QP: ``x_{k+1} = A x_k + B u_k``, ``|u| <= 1``, 10-39 stages (144-234 variables)."""
    rng = np.random.default_rng(seed)
    nx, nu, N = 4, 2, int(rng.integers(10, 40))
    A = np.eye(nx) + 0.1 * rng.normal(size=(nx, nx))
    B = 0.1 * rng.normal(size=(nx, nu))
    Q = np.diag(rng.uniform(0.1, 10, nx))
    R = np.diag(rng.uniform(0.01, 1, nu))
    x0, xr = 3.0 * rng.normal(size=nx), rng.normal(size=nx)
    P = sp.block_diag([sp.kron(sp.eye(N), Q), sp.kron(sp.eye(N), R)]).tocsc()
    q = np.concatenate([np.tile(-Q @ xr, N), np.zeros(N * nu)])
    dynamics = sp.hstack(
        [sp.kron(sp.eye(N), -sp.eye(nx)) + sp.kron(sp.eye(N, k=-1), sp.csr_matrix(A)), sp.kron(sp.eye(N), B)]
    ).tocsc()
    b = np.concatenate([-A @ x0, np.zeros((N - 1) * nx)])
    lb = np.concatenate([np.full(N * nx, -np.inf), np.full(N * nu, -1.0)])
    return QP(P=P, q=q, A=dynamics, l=b, u=b, lb=lb, ub=-lb)


def _needs(name: str) -> None:
    if name not in available_backends():
        pytest.skip(f"{name} is not installed (pip install 'lmpc-cvx[{name}]')")


def test_a_polished_osqp_answer_that_misses_the_gap_is_inaccurate() -> None:
    """Seed 1: OSQP says 'solved' after polishing, with a duality gap of ~1e-4 at eps_abs = 1e-6."""
    _needs("osqp")
    qp = mpc_qp(1)
    backend = get_backend("osqp", eps_abs=1e-6, eps_rel=0.0)
    sol = backend.solve(qp)
    assert sol.status is Status.OPTIMAL_INACCURATE, sol.message
    assert "duality gap" in sol.message and "solved" in sol.message  # OSQP's own word is kept
    assert sol.duality_gap() > SLACK * 1e-6
    assert sol.extras["status_polish"] == 1  # polishing was what made it so
    # the lean path of a hot loop answers the same
    again = backend.resolve(qp)
    assert again.status is Status.OPTIMAL_INACCURATE


@pytest.mark.parametrize("name", ["osqp", "highs"])
def test_every_optimal_answer_meets_its_tolerance(name: str) -> None:
    """On 60 random MPC QPs: OPTIMAL answers are within SLACK times eps of every measure."""
    _needs(name)
    backend = get_backend(name, eps_abs=1e-6, eps_rel=0.0)
    eps_abs, eps_rel = backend._accuracy()
    optimal = 0
    for seed in range(60):
        qp = mpc_qp(seed)
        sol = backend.solve(qp)
        if sol.status is Status.OPTIMAL:
            optimal += 1
            assert shortfall(qp, sol.x, sol.y, sol.y_bounds, eps_abs, eps_rel) is None
            assert sol.primal_residual() <= SLACK * (eps_abs + eps_rel * max(np.abs(sol.x).max(), 1.0))
    assert optimal >= 40  # the check does not simply call everything inaccurate


def test_highs_meets_its_default_tolerance() -> None:
    """HiGHS's Hessian regularization follows eps_abs: its answers are within 1e-7 of Clarabel's at 1e-11."""
    _needs("highs")
    _needs("clarabel")
    highs, clarabel = get_backend("highs"), get_backend("clarabel", eps_abs=1e-11, eps_rel=1e-11)
    for seed in range(20):
        qp = mpc_qp(seed)
        a, b = clarabel.solve(qp), highs.solve(qp)
        if not a.status.is_optimal:
            continue
        assert b.status is Status.OPTIMAL, (seed, b.message)
        assert np.abs(b.x - a.x).max() <= 1e-7 * max(1.0, np.abs(a.x).max())


def test_shortfall_names_the_measure() -> None:
    """min 0.5 x^2 - x, x <= 0.5: x = 0.5, y_bounds = 0.5; wrong multipliers miss stationarity or the gap."""
    qp = QP(np.eye(1), np.array([-1.0]), np.zeros((0, 1)), [], [], [-np.inf], [0.5])
    x, none = np.array([0.5]), np.zeros(0)
    assert shortfall(qp, x, none, np.array([0.5]), 1e-9, 0.0) is None
    assert shortfall(qp, np.array([0.6]), None, None, 1e-9, 0.0).startswith("primal residual 0.1")
    assert shortfall(qp, x, none, np.array([0.4]), 1e-9, 0.0).startswith("dual residual 0.1")
    # stationary, but a multiplier on the inactive bound x <= 2: the gap is 2e-4 - (1 - 1e-4) 1e-4 ~ 1e-4
    qp2 = QP(np.eye(1), np.array([-1.0]), np.zeros((0, 1)), [], [], [-np.inf], [2.0])
    assert shortfall(qp2, np.array([1.0]), none, np.array([0.0]), 1e-9, 0.0) is None
    miss = shortfall(qp2, np.array([1.0 - 1e-4]), none, np.array([1e-4]), 1e-9, 0.0)
    assert miss is not None and miss.startswith("duality gap 0.0001")
