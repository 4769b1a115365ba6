"""The LMPC controller: certified thrusts, backends agree, Tables I-II, fallbacks."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

import solvers
from lmpc_cvx import Backstepping, InvalidArgumentError, SimulationResult, run_scenario, scenario
from lmpc_cvx.control.certify import CONTRACTION_RTOL
from lmpc_cvx.control.lmpc import LMPC
from lmpc_cvx.scenarios import PAPER_TABLES
from lmpc_cvx.testing import assert_contraction, assert_thrust_within_box

from .tolerances import DEFAULT_THRUST_ATOL, THRUST_ATOL, UNRELIABLE

DISTURBED = ["paper-case1-disturbed", "paper-case2-disturbed"]
BACKENDS = solvers.available_backends()


def backend_params() -> list:
    return [pytest.param(name, id=name) for name in BACKENDS]


@cache
def closed_loop(name: str, backend: str) -> SimulationResult:
    sc = scenario(name)
    return run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=backend))


def _check_certified(result: SimulationResult, name: str) -> None:
    """Recompute (12d) and (12e) at every recorded state, independently of the records."""
    sc = scenario(name)
    assert_thrust_within_box(result, sc.model)
    assert_contraction(result, sc.model, sc.trajectory)


@pytest.mark.parametrize("backend", backend_params())
@pytest.mark.parametrize("name", DISTURBED)
def test_every_backend_is_certified_and_reproduces_the_tables(name: str, backend: str) -> None:
    result = closed_loop(name, backend)
    _check_certified(result, name)
    assert result.fallbacks == {}
    paper = PAPER_TABLES[name]["lmpc"]
    for axis in ("x", "y", "psi"):
        assert result.mse[axis] <= 1.1 * paper[axis], (axis, result.mse[axis], paper[axis])


@pytest.mark.parametrize("backend", backend_params())
@pytest.mark.parametrize("name", DISTURBED)
def test_closed_loop_mse_agrees_across_backends(name: str, backend: str) -> None:
    ref = closed_loop(name, "clarabel" if "clarabel" in BACKENDS else BACKENDS[0])
    result = closed_loop(name, backend)
    for axis in ("x", "y", "psi"):
        assert result.mse[axis] == pytest.approx(ref.mse[axis], rel=0.01)


@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("backend", backend_params())
def test_first_thrusts_agree_on_the_same_qps(backend: str, form: str) -> None:
    """Along a recorded run, solve each step's QP with the backend and with accurate Clarabel."""
    sc = scenario("paper-case2-disturbed")
    run = closed_loop("paper-case2-disturbed", "clarabel")
    reference = solvers.get_backend("clarabel", eps_abs=1e-10, eps_rel=1e-10)
    tested = solvers.get_backend(backend)
    ctrl = LMPC(sc.model, sc.trajectory, backend=reference, form=form)
    atol = THRUST_ATOL.get(backend, DEFAULT_THRUST_ATOL)
    failures, total = 0, 0
    for k in range(0, 120, 6):
        x, t = run.x[k], float(run.t[k])
        ref = ctrl.reference(t)
        contraction, _ = ctrl.contraction_at(x, t, ref)
        lin = ctrl.linearization(x, ref)
        qp = ctrl.build(x, lin, contraction)
        a, b = reference.solve(qp), tested.solve(qp)
        assert a.status.is_optimal
        total += 1
        if backend in UNRELIABLE and not b.status.is_usable:
            failures += 1
            continue
        assert b.status.is_usable, (k, b.status, b.message)
        ua = a.x[-ctrl.horizon * 4 :][:4] * 500.0
        ub = b.x[-ctrl.horizon * 4 :][:4] * 500.0
        np.testing.assert_allclose(ub, ua, atol=atol, err_msg=f"step {k}")
    assert failures <= UNRELIABLE.get(backend, 0.0) * total, (failures, total)


class InfeasibleWrapper:
    """A real backend given a really infeasible QP: the LMPC's QP plus the row w_0 = 2 (outside the box)."""

    def __init__(self, inner: solvers.Backend) -> None:
        self.inner = inner
        self.name = f"infeasible-{inner.name}"

    def solve(self, qp: solvers.QP, warm_start=None) -> solvers.QPSolution:
        row = np.zeros((1, qp.n))
        row[0, qp.n - 20] = 1.0  # the first thrust variable, in either form (N = 5: 20 thrust variables last)
        A = np.vstack((qp.A.toarray() if hasattr(qp.A, "toarray") else qp.A, row))
        bad = dataclasses.replace(qp, A=A, l=np.append(qp.l, 2.0), u=np.append(qp.u, 2.0))
        return self.inner.solve(bad, warm_start=None)


@pytest.mark.parametrize("backend", backend_params())
def test_infeasible_qp_falls_back_to_h_sat_with_the_reason(backend: str) -> None:
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=InfeasibleWrapper(solvers.get_backend(backend)))
    result = run_scenario(sc, ctrl, steps=8)
    law = Backstepping(sc.model, sc.trajectory, saturate=True)
    for k, record in enumerate(result.records):
        assert record.status == "fallback"
        assert record.fallback_reason in ("infeasible", "not-solved"), record.info
        np.testing.assert_allclose(result.thrust[k], law.h_sat(result.x[k], result.t[k]), rtol=1e-12, atol=1e-9)
    reasons = {r.fallback_reason for r in result.records}
    assert sum(result.fallbacks.values()) == 8
    # ADMM may stop at max_iter instead of certifying infeasibility; HPIPM has no infeasibility detection
    if backend not in ("osqp", "cvxpy-osqp", "hpipm"):
        assert reasons == {"infeasible"}


def test_contraction_option_changes_the_answer_and_stays_bounded() -> None:
    sc = scenario("paper-case1-disturbed")
    free = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", contraction=False), steps=60)
    assert np.all(np.abs(free.thrust) <= 500.0)
    constrained = closed_loop("paper-case1-disturbed", "clarabel")
    assert not np.allclose(free.thrust, constrained.thrust[:60])


def test_sqp_iterations_and_shifted_warm_start_run_and_stay_certified() -> None:
    name = "paper-case1-disturbed"
    sc = scenario(name)
    sqp = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", max_iterations=3))
    _check_certified(sqp, name)
    assert max(r.solver.subproblems for r in sqp.records) >= 2
    shifted = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", warm_start="shifted"))
    _check_certified(shifted, name)
    base = closed_loop(name, "clarabel")
    for axis in ("x", "y", "psi"):
        assert sqp.mse[axis] <= 1.1 * PAPER_TABLES[name]["lmpc"][axis]
        assert shifted.mse[axis] == pytest.approx(base.mse[axis], rel=0.1)


def test_rk4_prediction_and_sparse_form_match_the_tables() -> None:
    name = "paper-case2-disturbed"
    sc = scenario(name)
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", integrator="rk4", form="sparse"))
    _check_certified(result, name)
    for axis in ("x", "y", "psi"):
        assert result.mse[axis] <= 1.1 * PAPER_TABLES[name]["lmpc"][axis]


def test_unsaturated_auxiliary_certifies_against_the_literal_h() -> None:
    """With h_aux = h (the paper's literal (12e)), every applied thrust satisfies g (u - h) <= 0 when
    some thrust in the box does, and is the most contracting vertex -u_max sign(g) otherwise.

    OSQP limited to one ADMM iteration makes every step a fallback, so the fallback law is what is
    checked; h_sat itself violates g (h_sat - h) <= 0 at some of these states.
    """
    sc = scenario("paper-case2-disturbed")
    runs = {
        "solved": LMPC(sc.model, sc.trajectory, backend="clarabel", auxiliary="unsaturated"),
        "fallback": LMPC(
            sc.model, sc.trajectory, backend="osqp", auxiliary="unsaturated", backend_options={"max_iter": 1}
        ),
        # thrusters too weak for the literal h: at some states no thrust in the box satisfies (12e)
        "starved": LMPC(sc.model, sc.trajectory, backend="clarabel", auxiliary="unsaturated", u_max=50.0),
    }
    law = Backstepping(sc.model, sc.trajectory)
    h_sat_violates = vertex_steps = 0
    for label, ctrl in runs.items():
        result = run_scenario(sc, ctrl, steps=60)
        u_max = float(ctrl.u_max[0])
        assert np.all(np.abs(result.thrust) <= u_max)
        if label == "fallback":
            assert sum(result.fallbacks.values()) == 60
        for k, thrust in enumerate(result.thrust):
            h, g = law.auxiliary(result.x[k], result.t[k])
            tol = CONTRACTION_RTOL * np.abs(g).sum() * u_max
            vertex = -u_max * np.sign(g)
            info = result.records[k].solver
            if g @ (vertex - h) <= tol:  # (12e) with the literal h is feasible in the box
                assert g @ (thrust - h) <= tol, (label, k)
                assert info.contraction_satisfied, (label, k)
            else:  # no admissible thrust: the most contracting vertex, and the record says (12e) is violated
                np.testing.assert_array_equal(thrust, vertex)
                assert not info.contraction_satisfied and info.contraction_margin > CONTRACTION_RTOL, (label, k)
                vertex_steps += 1
            h_sat_violates += int(g @ (np.clip(h, -u_max, u_max) - h) > tol)
    assert h_sat_violates > 0  # so the test exercises the projected fallback
    assert vertex_steps > 0  # and the infeasible case


def test_qp_objective_is_the_discretized_cost_12a(rng: np.random.Generator) -> None:
    """0.5 w'Hw + f'w equals J of docs/protocol.md on the linearized prediction, up to a constant.

    J = sum_{k=1..N} ||x_k - x_d,k||_Q^2 + sum_{k=0..N-1} ||u_k||_R^2 + ||x_N - x_d,N||_P^2, with
    x_{k+1} = x_bar_{k+1} + A_k (x_k - x_bar_k) + B_k (u_k - u_bar_k), computed here step by step.
    """
    from lmpc_cvx.formulation import tracking_error

    sc = scenario("paper-case2-disturbed")
    ctrl = LMPC(
        sc.model,
        sc.trajectory,
        backend="clarabel",
        Q=rng.uniform(1, 1e3, 6),
        P=rng.uniform(0, 1e2, 6),
        R=rng.uniform(1e-4, 1e-2, 4),
    )
    x, t = np.array([0.3, -0.2, 2.0, 0.1, 0.05, -0.1]), 4.0
    ref = ctrl.reference(t)
    contraction, _ = ctrl.contraction_at(x, t, ref)
    lin = ctrl.linearization(x, ref)
    qp = ctrl.build(x, lin, contraction)
    Q, R, P = ctrl.weights.Q, ctrl.weights.R, ctrl.weights.P
    gaps = []
    for _ in range(6):
        w = rng.uniform(-1, 1, qp.n)
        u = w.reshape(ctrl.horizon, 4) * 500.0
        xk, J = x.copy(), 0.0
        for k in range(ctrl.horizon):
            xk = lin.x_bar[k + 1] + lin.A[k] @ (xk - lin.x_bar[k]) + lin.B[k] @ (u[k] - lin.u_bar[k])
            e = tracking_error(xk, ref.state[k + 1])
            J += e @ Q @ e + u[k] @ R @ u[k] + (e @ P @ e if k == ctrl.horizon - 1 else 0.0)
        gaps.append(J - qp.objective(w))
    np.testing.assert_allclose(gaps, gaps[0], rtol=1e-10, atol=1e-8 * abs(gaps[0]))


def test_diverging_prediction_falls_back_instead_of_crashing() -> None:
    """N = 10 steps of 0.2 s from a fast sideways state: explicit Euler diverges in the prediction."""
    sc = scenario("paper-case1")
    ctrl = LMPC(sc.model, sc.trajectory, backend="clarabel", horizon=10, dt=0.2)
    x = np.array([0.0, 0.0, 0.0, 2.0, 2.0, 0.0])
    thrust, record = ctrl.control(0.0, x)
    assert record.status == "fallback" and record.fallback_reason == "prediction"
    np.testing.assert_allclose(thrust, Backstepping(sc.model, sc.trajectory, saturate=True).h_sat(x, 0.0))


def test_per_thruster_bounds_are_respected() -> None:
    sc = scenario("paper-case1-disturbed")
    u_max = np.array([500.0, 400.0, 300.0, 450.0])
    result = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend="clarabel", u_max=u_max), steps=40)
    assert np.all(np.abs(result.thrust) <= u_max)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"horizon": 0}, InvalidArgumentError, "horizon must be an integer >= 1, got 0"),
        ({"dt": 0.0}, InvalidArgumentError, "dt must be > 0 and at most MAX_DT = 60 s, got 0.0"),
        ({"Q": -np.eye(6)}, InvalidArgumentError, "Q must be positive semidefinite"),
        ({"R": np.zeros(4)}, InvalidArgumentError, "R must be positive definite"),
        ({"P": np.ones(5)}, InvalidArgumentError, "P as a diagonal must have length 6"),
        ({"Kp": 0.0}, InvalidArgumentError, "Kp must be positive definite"),
        ({"u_max": -1.0}, InvalidArgumentError, "u_max must be finite and > 0"),
        ({"u_max": [1.0, 2.0, 3.0]}, InvalidArgumentError, r"u_max must be a scalar or have shape \(4,\)"),
        ({"integrator": "heun"}, InvalidArgumentError, "integrator must be one of"),
        ({"form": "banded"}, InvalidArgumentError, "form must be one of"),
        ({"auxiliary": "none"}, InvalidArgumentError, "auxiliary must be one of"),
        ({"warm_start": "cold"}, InvalidArgumentError, "warm_start must be one of"),
        ({"max_iterations": 0}, InvalidArgumentError, "max_iterations must be an integer >= 1"),
        ({"backend": "gurobi"}, ValueError, "unknown backend 'gurobi'"),
    ],
)
def test_bad_options_are_rejected(kwargs: dict, exc: type, match: str) -> None:
    sc = scenario("paper-case1")
    with pytest.raises(exc, match=match):
        LMPC(sc.model, sc.trajectory, **kwargs)


def test_non_finite_state_is_rejected() -> None:
    sc = scenario("paper-case1")
    ctrl = LMPC(sc.model, sc.trajectory, backend="clarabel")
    with pytest.raises(InvalidArgumentError, match="x must be finite"):
        ctrl.control(0.0, np.array([0.0, np.nan, 0, 0, 0, 0]))


def test_tolerance_table_lists_exactly_the_registered_backends() -> None:
    assert set(THRUST_ATOL) == set(solvers.all_backends())
    assert set(UNRELIABLE) <= set(solvers.all_backends())
