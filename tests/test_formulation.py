"""Linearization and QP assembly (Section III, eq. 12): the two forms, first-order accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from lmpc_cvx import FalconModel, Trajectory
from lmpc_cvx.control.lmpc import LMPC
from lmpc_cvx.formulation import CondensedQP, SparseQP, condensed_qp, prediction_matrix, rollout, sparse_qp
from lmpc_cvx.model import NU, NX


def _setup(model: FalconModel, rng: np.random.Generator, random_state, integrator: str = "euler", horizon: int = 5):
    ctrl = LMPC(model, Trajectory.figure_eight(), backend="clarabel", integrator=integrator, horizon=horizon)
    x = random_state(rng)
    x[:2] = Trajectory.figure_eight().p(2.0) + rng.normal(scale=0.3, size=2)
    ref = ctrl.reference(2.0)
    lin = ctrl.linearization(x, ref)
    contraction, h_sat = ctrl.contraction_at(x, 2.0, ref)
    return ctrl, x, ref, lin, contraction, h_sat


def _objective(qp, z):
    return 0.5 * z @ (qp.P @ z) + qp.q @ z


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_condensed_and_sparse_objectives_agree_up_to_a_constant(
    model: FalconModel, rng: np.random.Generator, random_state, integrator: str
) -> None:
    ctrl, x, ref, lin, contraction, _ = _setup(model, rng, random_state, integrator)
    dense = condensed_qp(lin, ctrl.weights, ctrl.u_max, contraction)
    sparse = sparse_qp(lin, ctrl.weights, ctrl.u_max, contraction)
    N = ctrl.horizon
    G = prediction_matrix(lin, ctrl.u_max)
    w_bar = (lin.u_bar / ctrl.u_max).ravel()
    gaps = []
    for _ in range(5):
        w = rng.uniform(-1, 1, N * NU)
        dx = G @ (w - w_bar)
        z = np.concatenate((dx, w))
        # the state deviations implied by w satisfy the sparse form's equalities
        Az = sparse.A @ z
        np.testing.assert_allclose(Az[: N * NX], sparse.u[: N * NX], atol=1e-12)
        gaps.append(_objective(sparse, z) - _objective(dense, w))
    np.testing.assert_allclose(gaps, gaps[0], rtol=1e-9, atol=1e-9 * abs(gaps[0]))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_condensed_and_sparse_solutions_agree(
    model: FalconModel, rng: np.random.Generator, random_state, integrator: str
) -> None:
    import solvers

    backend = solvers.get_backend("clarabel", eps_abs=1e-11, eps_rel=1e-11)
    for _ in range(3):
        ctrl, x, ref, lin, contraction, _ = _setup(model, rng, random_state, integrator)
        N = ctrl.horizon
        a = backend.solve(condensed_qp(lin, ctrl.weights, ctrl.u_max, contraction))
        b = backend.solve(sparse_qp(lin, ctrl.weights, ctrl.u_max, contraction))
        assert a.status.is_optimal and b.status.is_optimal
        ua = CondensedQP(N, ctrl.weights, ctrl.u_max).thrusts(a.x)
        ub = SparseQP(N, ctrl.weights, ctrl.u_max).thrusts(b.x)
        # Clarabel at 1e-11 solves these (condition number ~1e2) to ~1e-9 in w = u / 500 N
        np.testing.assert_allclose(ua, ub, atol=1e-5 * 500.0)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_linearization_is_first_order_accurate(
    model: FalconModel, rng: np.random.Generator, random_state, integrator: str
) -> None:
    """||rollout(u_bar + e d) - (x_bar + G e d)|| = O(e^2): halving e quarters the error."""
    ctrl, x, ref, lin, _, _ = _setup(model, rng, random_state, integrator)
    G = prediction_matrix(lin, ctrl.u_max)
    direction = rng.normal(size=lin.u_bar.shape) * 0.2

    def error(eps: float) -> float:
        guess = lin.u_bar + eps * direction * ctrl.u_max
        xs, _ = rollout(ctrl.law, x, ref, ctrl.dt, np.full(4, 1e12), integrator, guess)
        linear = lin.x_bar[1:].ravel() + G @ (eps * direction.ravel())
        return float(np.linalg.norm(xs[1:].ravel() - linear))

    errors = np.array([error(e) for e in (0.1, 0.05, 0.025)])
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_warm_start_is_feasible_and_contraction_row_is_12e(
    model: FalconModel, rng: np.random.Generator, random_state
) -> None:
    ctrl, x, ref, lin, contraction, h_sat = _setup(model, rng, random_state)
    qp = condensed_qp(lin, ctrl.weights, ctrl.u_max, contraction)
    w_bar = (lin.u_bar / ctrl.u_max).ravel()
    np.testing.assert_array_equal(lin.u_bar[0], h_sat)
    assert qp.primal_residual(w_bar) <= 1e-12
    # the row reads g (u_0 - h_sat) <= 0, scaled by a positive number
    for _ in range(10):
        w = rng.uniform(-1, 1, qp.n)
        row_ok = qp.A @ w <= qp.u
        assert bool(row_ok[0]) == (contraction.violation(w[:NU] * ctrl.u_max) <= 0)


def test_sparse_pattern_does_not_depend_on_the_numbers(
    model: FalconModel, rng: np.random.Generator, random_state
) -> None:
    shapes = set()
    for _ in range(3):
        ctrl, x, ref, lin, contraction, _ = _setup(model, rng, random_state)
        qp = sparse_qp(lin, ctrl.weights, ctrl.u_max, contraction)
        shapes.add(qp.structure)
    assert len(shapes) == 1


@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("contraction_on", [True, False])
def test_trusted_qps_pass_full_validation(
    model: FalconModel, rng: np.random.Generator, random_state, form: str, contraction_on: bool
) -> None:
    """The builders skip QP validation in the hot path; the full constructor accepts what they build."""
    from lmpc_cvx.formulation import CondensedQP, SparseQP
    from solvers import QP

    ctrl, x, ref, lin, contraction, _ = _setup(model, rng, random_state)
    builder = (CondensedQP if form == "condensed" else SparseQP)(ctrl.horizon, ctrl.weights, ctrl.u_max)
    for _ in range(2):  # the second build reuses the cached structure
        qp = builder.build(lin, contraction if contraction_on else None)
        checked = QP(P=qp.P, q=qp.q, A=qp.A, l=qp.l, u=qp.u, lb=qp.lb, ub=qp.ub, stages=qp.stages)
        assert checked.structure == qp.structure
