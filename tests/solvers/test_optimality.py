"""Optimality measures of :class:`QPSolution` and the native details in ``extras``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from solvers import QP, InvalidArgumentError, QPSolution, Status, get_backend

from .qp_cases import EXPECT, backend_params, random_qp

BACKENDS = backend_params()

CASES = {
    "dense": {},
    "sparse": {"sparse": True},
    "rows-only": {"box": False},
    "bounds-only": {"m": 0, "n_eq": 0},
    "fixed-vars": {"n_fixed": 2},
}

# A field of each backend's extras that the native solver reports (see the
# "Extras" paragraph of each backend module).
EXTRA_FIELDS = {
    "osqp": {"prim_res", "dual_res", "rho_updates", "run_time", "setup_time", "solve_time", "duality_gap"},
    "clarabel": {"gap_abs", "gap_rel", "res_primal", "res_dual", "obj_val", "solve_time"},
    "piqp": {"primal_res", "dual_res", "duality_gap", "run_time"},
    "daqp": {"iterations", "solve_time", "fval"},
    "proxqp": {"pri_res", "dua_res", "duality_gap", "run_time"},
    "highs": {"qp_iteration_count", "max_primal_infeasibility", "objective_function_value", "run_time"},
    "hpipm": {"res_stat", "res_eq", "res_ineq", "res_comp", "dual_gap", "obj"},
}
CVXPY_FIELDS = {"solver_name", "solve_time", "num_iters", "extra_stats", "compilation_time"}

# min 0.5|x|^2 - 2 x1  s.t.  x1 + x2 <= 1,  x >= 0: x = (1, 0), y = 1 (upper side of
# the row), y_bounds = (0, -1) (lower bound of x2), by P x + q + A'y + y_bounds = 0.
KKT_QP = QP(np.eye(2), np.array([-2.0, 0.0]), np.array([[1.0, 1.0]]), [-np.inf], [1.0], [0.0, 0.0], None)
KKT_X, KKT_Y, KKT_YB = np.array([1.0, 0.0]), np.array([1.0]), np.array([0.0, -1.0])


def test_measures_at_a_known_kkt_point() -> None:
    assert KKT_QP.primal_residual(KKT_X) == 0.0
    assert KKT_QP.dual_residual(KKT_X, KKT_Y, KKT_YB) == 0.0
    assert KKT_QP.duality_gap(KKT_X, KKT_Y, KKT_YB) == 0.0
    # x'Px + q'x + u max(y, 0) + lb min(y_bounds, 0) = 1 - 2 + 1 * 2 + 0 = 1 with y = 2.
    assert KKT_QP.duality_gap(KKT_X, np.array([2.0]), KKT_YB) == pytest.approx(1.0)
    # Wrong-signed multipliers on infinite sides (l = -inf, ub = +inf) are not counted.
    assert KKT_QP.duality_gap(KKT_X, KKT_Y, np.array([0.5, -1.0])) == 0.0
    sol = QPSolution(x=KKT_X, y=KKT_Y, y_bounds=KKT_YB, status=Status.OPTIMAL, qp=KKT_QP)
    assert (sol.primal_residual(), sol.dual_residual(), sol.duality_gap()) == (0.0, 0.0, 0.0)


def test_a_nan_point_has_nan_residuals() -> None:
    """A NaN in the point is not a satisfied constraint: the primal residual is NaN (as the dual one), also where the
    NaN reaches only some of the rows and bounds, and wherever it comes in their order."""
    for x in ([np.nan, 0.0], [0.0, np.nan], [5.0, np.nan]):
        assert np.isnan(KKT_QP.primal_residual(np.array(x))), x
        assert np.isnan(KKT_QP.dual_residual(np.array(x), KKT_Y, KKT_YB)), x
    assert KKT_QP.primal_residual(np.array([2.0, -1.0])) == 1.0  # finite points as before: x2 >= 0 broken by 1


def test_missing_values() -> None:
    no_x = QPSolution(status=Status.PRIMAL_INFEASIBLE, qp=KKT_QP)
    assert no_x.primal_residual() == float("inf")
    assert np.isnan(no_x.dual_residual()) and np.isnan(no_x.duality_gap())
    no_bound_duals = QPSolution(x=KKT_X, y=KKT_Y, status=Status.OPTIMAL, qp=KKT_QP)
    assert no_bound_duals.primal_residual() == 0.0
    assert np.isnan(no_bound_duals.dual_residual()) and np.isnan(no_bound_duals.duality_gap())
    rows_only = QP(np.eye(2), np.zeros(2), np.array([[1.0, 1.0]]), [-1.0], [1.0])
    sol = QPSolution(x=np.zeros(2), y=np.zeros(1), status=Status.OPTIMAL)
    assert sol.dual_residual(rows_only) == 0.0 and sol.duality_gap(rows_only) == 0.0  # no bounds: no y_bounds


def test_residuals_need_a_qp_that_fits() -> None:
    sol = QPSolution(x=KKT_X, y=KKT_Y, y_bounds=KKT_YB, status=Status.OPTIMAL)
    for method in (sol.primal_residual, sol.dual_residual, sol.duality_gap):
        with pytest.raises(InvalidArgumentError, match="this solution holds no QP: pass the QP it answers"):
            method()
        with pytest.raises(InvalidArgumentError, match="qp must be a solvers.QP, got str"):
            method("qp")  # type: ignore[arg-type]
        with pytest.raises(InvalidArgumentError, match=r"must have shape \(3,\), got \(2,\)"):
            method(QP(np.eye(3), np.zeros(3), lb=np.zeros(3)))


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("name", BACKENDS)
def test_measures_on_every_backend(name: str, case: str) -> None:
    """Residuals and gap within the accuracy that EXPECT derives from each backend's eps.

    The gap equals ``x'r + sum(y_i * slack_i)`` with ``r`` the stationarity
    residual, so it is of the order of the residuals times the size of the
    problem; :attr:`Expect.residual` relative to ``max(1, |objective|)``
    bounds it with a margin of 20 or more on these QPs (observed worst:
    HiGHS 5e-7 against 1e-5, whose active-set solver regularizes the
    Hessian; the interior-point solvers stop on a relative gap of 1e-10).
    """
    expect = EXPECT[name]
    for seed in range(2):
        qp = random_qp(seed, **CASES[case])
        backend = get_backend(name)
        sol = backend.solve(qp)
        if sol.status in expect.known_failures:
            continue
        assert sol.status is Status.OPTIMAL, sol.message
        assert sol.qp is qp
        scale = max(1.0, float(np.max(np.abs(qp.q))))
        assert sol.primal_residual() == sol.primal_residual(qp) <= expect.residual
        assert sol.dual_residual() == sol.dual_residual(qp) <= expect.residual * scale
        assert sol.duality_gap() == sol.duality_gap(qp) <= expect.residual * max(1.0, abs(sol.objective))


@pytest.mark.parametrize("name", BACKENDS)
def test_extras_hold_the_native_details(name: str) -> None:
    sol = get_backend(name).solve(random_qp(0))
    assert sol.status is Status.OPTIMAL
    assert isinstance(sol.extras, dict)
    if name.startswith("cvxpy-"):
        assert CVXPY_FIELDS <= set(sol.extras)
        assert sol.extras["solver_name"] == name.removeprefix("cvxpy-").upper()
        assert sol.extras["num_iters"] == sol.iterations
    else:
        assert EXTRA_FIELDS[name] <= set(sol.extras), sorted(sol.extras)
        for key, value in sol.extras.items():
            assert isinstance(value, (bool, int, float, str)), (key, value)


@pytest.mark.parametrize("name", BACKENDS)
def test_extras_of_a_failed_solve(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = get_backend(name, max_iter=1).solve(random_qp(0))
    assert sol.status is Status.MAX_ITERATIONS
    assert sol.extras and sol.qp is not None
