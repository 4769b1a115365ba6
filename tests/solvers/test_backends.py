"""Every backend against a high-accuracy reference, on the setup and update paths."""

from __future__ import annotations

import dataclasses
import warnings
from typing import ClassVar

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import (
    QP,
    BackendBase,
    InvalidOptionError,
    QPSolution,
    RawResult,
    Status,
    all_backends,
    get_backend,
    registry,
)

from .qp_cases import (
    EXPECT,
    backend_params,
    complementarity,
    first_installed,
    infeasible_bounds_qp,
    infeasible_rows_qp,
    random_qp,
    reference,
    x_error,
)

BACKENDS = backend_params()
NATIVE = backend_params([name for name in EXPECT if not name.startswith("cvxpy-")])

# Random QP families: keyword arguments of random_qp().
CASES = {
    "dense": {},
    "sparse": {"sparse": True},
    "one-sided-rows": {"n_eq": 0, "m": 3},
    "rows-only": {"box": False},
    "bounds-only": {"m": 0, "n_eq": 0},
    "fixed-vars": {"n_fixed": 2},
    "mpc-dense": {"n": 20, "m": 1, "n_eq": 0},
    "mpc-sparse": {"n": 56, "m": 37, "n_eq": 30, "sparse": True},
}


def check_against_reference(name: str, qp: QP, sol: QPSolution, ref: QPSolution) -> None:
    """Assert the accuracy promised by EXPECT[name] (xfail on a known upstream failure)."""
    expect = EXPECT[name]
    if sol.status in expect.known_failures:
        assert not sol.status.is_usable
        pytest.xfail(f"known {name} failure: {sol.status.name} ({sol.message})")
    assert sol.status is Status.OPTIMAL, sol.message
    assert sol.backend == name
    assert sol.x is not None and sol.x.shape == (qp.n,)
    assert x_error(sol.x, ref.x) <= expect.x_tol
    assert sol.primal_residual(qp) <= expect.residual
    assert sol.objective == pytest.approx(ref.objective, rel=expect.x_tol, abs=expect.x_tol)
    assert sol.y is not None and sol.y.shape == (qp.m,)
    if qp.has_bounds:
        assert sol.y_bounds is not None and sol.y_bounds.shape == (qp.n,)
    else:
        assert sol.y_bounds is None
    scale = max(1.0, float(np.max(np.abs(qp.q))))
    assert sol.dual_residual(qp) <= expect.residual * scale
    assert complementarity(qp, sol) <= 10 * expect.residual * scale


def test_expect_table_covers_every_backend() -> None:
    assert set(EXPECT) == set(all_backends())


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("name", BACKENDS)
def test_matches_reference(name: str, case: str, seed: int) -> None:
    qp = random_qp(seed, **CASES[case])
    check_against_reference(name, qp, get_backend(name).solve(qp), reference(qp))


@pytest.mark.parametrize("sparse_part", ["P", "A"])
@pytest.mark.parametrize("name", BACKENDS)
def test_mixed_dense_and_sparse_inputs(name: str, sparse_part: str) -> None:
    base = random_qp(3)
    P = sp.csc_matrix(base.P) if sparse_part == "P" else base.P
    A = sp.csc_matrix(base.A) if sparse_part == "A" else base.A
    qp = QP(P, base.q, A, base.l, base.u, base.lb, base.ub)
    check_against_reference(name, qp, get_backend(name).solve(qp), reference(base))


@pytest.mark.parametrize("name", BACKENDS)
def test_semidefinite_cost(name: str) -> None:
    """A singular P (one variable enters the cost linearly only), all variables boxed."""
    base = random_qp(3, n=6, m=3, n_eq=1)
    lb, ub = base.bounds()
    P = np.diag([2.0, 1.0, 1.0, 1.0, 1.0, 0.0])
    qp = QP(P, base.q, base.A, base.l, base.u, np.maximum(lb, -2.0), np.minimum(ub, 2.0))
    check_against_reference(name, qp, get_backend(name).solve(qp), reference(qp))


@pytest.mark.parametrize("case", ["dense", "sparse", "fixed-vars", "mpc-dense", "mpc-sparse"])
@pytest.mark.parametrize("name", BACKENDS)
def test_update_path_matches_fresh_solves(name: str, case: str) -> None:
    qps = [random_qp(seed, **CASES[case]) for seed in range(10, 15)]
    assert len({qp.structure for qp in qps}) == 1
    backend = get_backend(name)
    for qp in qps:
        updated, fresh = backend.solve(qp), get_backend(name).solve(qp)
        ref = reference(qp)
        check_against_reference(name, qp, fresh, ref)
        check_against_reference(name, qp, updated, ref)
    assert (backend.setups, backend.updates) == (1, len(qps) - 1)


@pytest.mark.parametrize("name", BACKENDS)
def test_dense_zeros_do_not_change_the_structure(name: str) -> None:
    qp = random_qp(3, n=6, m=3, n_eq=1)
    P, A = qp.P.copy(), qp.A.copy()
    P[0, 1] = P[1, 0] = 0.0
    A[0, 0] = 0.0
    with_zeros = dataclasses.replace(qp, P=P, A=A)
    assert with_zeros.structure == qp.structure
    backend = get_backend(name)
    for item in (with_zeros, qp, with_zeros):
        check_against_reference(name, item, backend.solve(item), reference(item))
    assert backend.setups == 1


@pytest.mark.parametrize("name", BACKENDS)
def test_structure_change_triggers_a_new_setup(name: str) -> None:
    base = random_qp(4)
    lb, ub = base.bounds()
    sequence = [
        base,
        dataclasses.replace(base, ub=np.where(np.isfinite(ub), ub, lb + 2.0)),  # mask change
        random_qp(5, n=9, m=4),  # size change
        random_qp(6, sparse=True),  # dense -> sparse
        random_qp(7),  # back to the first structure
    ]
    backend = get_backend(name)
    for qp in sequence:
        check_against_reference(name, qp, backend.solve(qp), reference(qp))
    assert (backend.setups, backend.updates) == (5, 0)


@pytest.mark.parametrize(
    "make",
    [infeasible_rows_qp, lambda: infeasible_rows_qp(dense=False), infeasible_bounds_qp],
    ids=["rows-dense", "rows-sparse", "bounds-vs-row"],
)
@pytest.mark.parametrize("name", BACKENDS)
def test_infeasible(name: str, make) -> None:
    qp = make()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy warns about inaccurate solutions
        sol = get_backend(name).solve(qp)
    assert sol.status is EXPECT[name].infeasible, sol.message
    assert not sol.status.is_usable


@pytest.mark.parametrize("name", BACKENDS)
def test_recovers_after_an_infeasible_qp(name: str) -> None:
    """The same instance solves a feasible QP of the same structure afterwards."""
    feasible = infeasible_rows_qp()
    feasible = dataclasses.replace(feasible, l=np.array([-2.0, -np.inf, -1.0]))
    assert feasible.structure == infeasible_rows_qp().structure
    backend = get_backend(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        backend.solve(infeasible_rows_qp())
    check_against_reference(name, feasible, backend.solve(feasible), reference(feasible))


@pytest.mark.parametrize("name", BACKENDS)
def test_warm_start(name: str) -> None:
    qp = random_qp(8)
    ref = reference(qp)
    backend = get_backend(name)
    check_against_reference(name, qp, backend.solve(qp, warm_start=ref.x + 0.01), ref)
    qp2 = random_qp(9)
    check_against_reference(name, qp2, backend.solve(qp2, warm_start=np.zeros(qp2.n)), reference(qp2))
    rows_only = random_qp(10, box=False)  # ProxQP uses a warm start only without bounds
    ref = reference(rows_only)
    check_against_reference(name, rows_only, backend.solve(rows_only, warm_start=ref.x + 0.01), ref)
    with pytest.raises(ValueError, match=r"warm_start must have shape \(12,\), got \(3,\)"):
        backend.solve(qp, warm_start=np.zeros(3))
    with pytest.raises(ValueError, match="warm_start must be finite"):
        backend.solve(qp, warm_start=np.full(qp.n, np.nan))


@pytest.mark.parametrize("name", [p for p in BACKENDS if not registry.backend_class(p.values[0]).uses_warm_start])
def test_a_backend_that_reads_no_warm_start_answers_the_same_without_one(name: str) -> None:
    """``uses_warm_start = False`` (a caller then passes ``None``) holds: the answer with a warm
    start far from the solution, with one at it and with none are the same bit for bit, on a
    fresh backend and on an updated one (the LMPC's runner skips making the point for it)."""
    qp = random_qp(8)
    qp2 = dataclasses.replace(qp, q=qp.q * 0.5)
    ref = reference(qp)
    for problem in (qp, qp2):
        answers = []
        for start in (None, ref.x, np.full(qp.n, 50.0)):
            backend = get_backend(name)
            backend.solve(qp)  # set up, then the problem as an update
            answers.append(backend.solve(problem, warm_start=start).x)
        assert all(np.array_equal(answers[0], x) for x in answers[1:])


@pytest.mark.parametrize("name", BACKENDS)
def test_iteration_limit(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = get_backend(name, max_iter=1).solve(random_qp(0))
    assert sol.status is Status.MAX_ITERATIONS, sol.message


@pytest.mark.parametrize("name", BACKENDS)
def test_generous_time_limit_and_verbose_off(name: str, capfd) -> None:
    cls = registry.backend_class(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # backends without a time limit warn
        backend = get_backend(name, time_limit=60.0)
    assert backend.time_limit == 60.0
    qp = random_qp(1)
    check_against_reference(name, qp, backend.solve(qp), reference(qp))
    if not cls.supports_time_limit:
        with pytest.warns(UserWarning, match="has no time limit"):
            get_backend(name, time_limit=1.0)
    out = capfd.readouterr().out
    assert "iter" not in out.lower()  # no solver log with verbose=False


@pytest.mark.parametrize("name", NATIVE)
def test_unknown_native_setting_raises_at_construction(name: str) -> None:
    """Raised by the constructor, not reported by every later solve (see test_options.py)."""
    with pytest.raises(InvalidOptionError, match="unknown setting 'no_such_setting_xyz'"):
        get_backend(name, settings={"no_such_setting_xyz": 1})


@pytest.mark.parametrize(
    "options, match",
    [
        ({"eps_abs": -1.0}, r"eps_abs must be finite and >= 0, got -1.0"),
        ({"eps_rel": float("nan")}, r"eps_rel must be finite and >= 0"),
        ({"eps_abs": "small"}, r"eps_abs must be a number, got 'small'"),
        ({"max_iter": 0}, r"max_iter must be a positive integer, got 0"),
        ({"max_iter": 2.5}, r"max_iter must be a positive integer, got 2.5"),
        ({"time_limit": 0}, r"time_limit must be a positive number of seconds or None, got 0"),
    ],
)
def test_invalid_options(options, match) -> None:
    with pytest.raises(ValueError, match=match):
        get_backend(first_installed(), **options)


def test_solve_rejects_non_qp() -> None:
    backend = get_backend(first_installed())
    with pytest.raises(TypeError, match=r"qp must be a solvers\.QP, got dict"):
        backend.solve({"P": np.eye(2)})  # type: ignore[arg-type]


# --- base-class machinery, with small real backends (no solver is mocked) ---
class _NumpyBackend(BackendBase):
    """Unconstrained minimizer ``-P^{-1} q``, computed by NumPy."""

    name = "numpy-unconstrained"
    package = "numpy"
    extra = "numpy"
    status_map: ClassVar[dict[str, Status]] = {"ok": Status.OPTIMAL}

    def _setup(self, qp, warm_start):
        self._P = qp.P_dense()

    def _update(self, qp):
        self._P = qp.P_dense()

    def _solve(self, qp, warm_start):
        x = np.linalg.solve(self._P, -qp.q)
        return RawResult(x, np.zeros(qp.m), np.zeros(qp.n), "ok", "ok", 1)


class _CrashOnce(_NumpyBackend):
    crashed = False

    def _solve(self, qp, warm_start):
        if not self.crashed:
            self.crashed = True
            raise RuntimeError("native crash")
        return super()._solve(qp, warm_start)


class _NaN(_NumpyBackend):
    def _solve(self, qp, warm_start):
        return super()._solve(qp, warm_start)._replace(x=np.full(qp.n, np.nan))


class _OddCode(_NumpyBackend):
    status_map: ClassVar[dict[str, Status]] = {}


def test_native_exception_becomes_solver_error_and_forces_a_new_setup() -> None:
    backend = _CrashOnce()
    qp = QP(2 * np.eye(2), np.array([2.0, -4.0]))
    sol = backend.solve(qp)
    assert sol.status is Status.SOLVER_ERROR
    assert sol.message == "RuntimeError: native crash" and sol.x is None
    sol = backend.solve(qp)
    assert sol.status is Status.OPTIMAL and np.allclose(sol.x, [-1.0, 2.0])
    assert backend.setups == 2  # the failed state was dropped


def test_non_finite_x_is_a_numerical_error() -> None:
    sol = _NaN().solve(QP(np.eye(2), np.ones(2)))
    assert sol.status is Status.NUMERICAL_ERROR and sol.x is None and sol.objective is None


def test_unknown_native_code_maps_to_unknown() -> None:
    sol = _OddCode().solve(QP(np.eye(1), np.ones(1)))
    assert sol.status is Status.UNKNOWN and sol.x is not None


def test_sparse_and_dense_inputs_give_the_same_answer() -> None:
    qp = random_qp(11, sparse=True)
    dense = QP(qp.P_dense(), qp.q, qp.A_dense(), qp.l, qp.u, qp.lb, qp.ub)
    assert sp.issparse(qp.P) and not sp.issparse(dense.P)
    np.testing.assert_allclose(reference(qp).x, reference(dense).x, atol=1e-8)
