"""The per-step path: in-place updates, the lean conversion, ``bare_call`` and ``floor_call``.

The in-place loaders are checked twice: the arrays a backend hands its solver
after an update must equal, exactly, what the QP's own conversions give
(:func:`expected_native`, the layouts the backends built per call before
they kept arrays of their own), and the solutions must agree with a fresh
setup. No timing is asserted (machines are noisy): the cost is measured
outside the tests.
"""

from __future__ import annotations

import dataclasses
import warnings
from types import MappingProxyType, SimpleNamespace
from typing import Any, ClassVar

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import (
    QP,
    BackendBase,
    InvalidArgumentError,
    LeanAnswer,
    QPSolution,
    RawResult,
    Status,
    UnsupportedError,
    get_backend,
    registry,
    scalar_fields,
)
from solvers._buffers import DenseRows, EntryGather, SideGather, csc_values_into
from solvers._stack import RowStack

from .qp_cases import EXPECT, backend_params, random_qp, x_error
from .test_optimality import EXTRA_FIELDS

NATIVE_NAMES = ["daqp", "osqp", "clarabel", "piqp", "proxqp", "highs"]
NATIVE = backend_params(NATIVE_NAMES)
CVXPY = backend_params([name for name in EXPECT if name.startswith("cvxpy-")])

# QP families of one structure each (keyword arguments of random_qp): the
# controller's two forms and the corner cases of the layouts.
FAMILIES = {
    "mpc-dense": {"n": 20, "m": 1, "n_eq": 0},
    "mpc-sparse": {"n": 56, "m": 37, "n_eq": 30, "sparse": True},
    "fixed-vars": {"n_fixed": 2},
    "rows-only": {"box": False},
    "bounds-only": {"m": 0, "n_eq": 0},
}
SEEDS = range(40, 45)

# How close (x_error) an in-place solve must be to a fresh setup's on the same QP.
# Active-set solvers end with the KKT solve of the same active set, so only
# rounding separates them (observed 5e-14 for DAQP, 0 for HiGHS, whose
# regularization is the same in both): 1e-9. The iterative solvers keep
# state across updates (OSQP its iterate, Clarabel its equilibration, ProxQP
# its preconditioner): each answer is within EXPECT's x_tol of the exact
# solution, so the two are within twice that (observed: OSQP 2e-15 after
# polishing, PIQP 4e-8, Clarabel 3e-7, ProxQP 6e-9).
AGREE = {name: 1e-9 if name in ("daqp", "highs") else 2 * EXPECT[name].x_tol for name in NATIVE_NAMES}


def native_data(name: str, backend: Any, qp: QP) -> dict[str, Any]:
    """The arrays the backend hands its native solver for ``qp`` (white box: its private attributes)."""
    if name == "daqp":
        return dict(backend._plain)  # the QP as loaded (its least-distance form: tests/solvers/test_ldp.py)
    if name == "osqp":
        return {"q": backend._q, "l": backend._l, "u": backend._u, "Px": backend._P.out, "Ax": backend._Ax}
    if name == "clarabel":
        return {"P": backend._P.out, "q": backend._q, "A": backend._A, "b": backend._b}
    if name == "piqp":
        return dict(backend._data)
    if name == "proxqp":  # a dense QP in ProxQP's layout is given as it is (its own arrays)
        return dict(backend._arguments(qp))
    if name == "highs":
        loaded = backend._loaded
        data = {"q": backend._q, "lb": backend._lb, "ub": backend._ub, "l": backend._l, "u": backend._u}
        return data | {"A": loaded.A, "P": loaded.P}
    raise AssertionError(name)


def expected_native(name: str, qp: QP, backend: Any) -> dict[str, Any]:
    """The same arrays built from the QP's own conversions (new arrays for every QP)."""
    n, m = qp.n, qp.m
    lb, ub = qp.bounds()
    eq, fixed = np.flatnonzero(qp.eq_rows), np.flatnonzero(qp.fixed_vars)
    if name == "daqp":
        bounded = qp.has_bounds
        return {
            "H": qp.P_dense(),
            "f": qp.q,
            "A": qp.A_dense(),
            "bupper": np.concatenate((ub, qp.u)) if bounded else qp.u,
            "blower": np.concatenate((lb, qp.l)) if bounded else qp.l,
        }
    if name == "osqp":
        rows = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
        stack = RowStack(qp.A_csc(), [("A", np.arange(m), 1.0), ("I", rows, 1.0)])
        return {
            "q": qp.q,
            "l": np.maximum(np.concatenate((qp.l, lb[rows])), -1e30),
            "u": np.minimum(np.concatenate((qp.u, ub[rows])), 1e30),
            "Px": qp.P_upper_data(),
            "Ax": stack.values(qp.A_data()),
        }
    if name == "clarabel":
        eqm = qp.eq_rows
        rows_u, rows_l = np.flatnonzero(np.isfinite(qp.u) & ~eqm), np.flatnonzero(np.isfinite(qp.l) & ~eqm)
        vars_u = np.flatnonzero(np.isfinite(ub) & ~qp.fixed_vars)
        vars_l = np.flatnonzero(np.isfinite(lb) & ~qp.fixed_vars)
        blocks = [("A", eq, 1.0), ("I", fixed, 1.0), ("A", rows_u, 1.0), ("A", rows_l, -1.0)]
        stack = RowStack(qp.A_csc(), [*blocks, ("I", vars_u, 1.0), ("I", vars_l, -1.0)])
        rhs = (qp.l[eq], lb[fixed], qp.u[rows_u], -qp.l[rows_l], ub[vars_u], -lb[vars_l])
        return {"P": qp.P_upper_data(), "q": qp.q, "A": stack.values(qp.A_data()), "b": np.concatenate(rhs)}
    if name in ("piqp", "proxqp"):
        inequality = np.flatnonzero(~qp.eq_rows)
        x_l, x_u = lb.copy(), ub.copy()
        x_l[fixed], x_u[fixed] = -np.inf, np.inf
        A_eq = np.vstack((qp.A_dense()[eq], np.eye(n)[fixed]))
        data: dict[str, Any] = {}
        if eq.size or fixed.size:
            data["b"] = np.concatenate((qp.l[eq], lb[fixed]))
        if inequality.size:
            data["l" if name == "proxqp" else "h_l"] = qp.l[inequality]
            data["u" if name == "proxqp" else "h_u"] = qp.u[inequality]
        if name == "proxqp":
            data |= {"H": qp.P_dense(), "g": qp.q}
            if eq.size or fixed.size:
                data["A"] = A_eq
            if inequality.size:
                data["C"] = qp.A_dense()[inequality]
            if qp.has_bounds:
                data |= {"l_box": x_l, "u_box": x_u}
            return data
        data |= {"c": qp.q, "x_l": x_l, "x_u": x_u}
        dense = not backend._solver.__class__.__name__.startswith("Sparse")
        data["P"] = qp.P_dense() if dense else qp.P_csc_upper()
        if eq.size or fixed.size:
            data["A"] = A_eq if dense else sp.csc_matrix(A_eq)
        if inequality.size:
            data["G"] = qp.A_dense()[inequality] if dense else sp.csc_matrix(qp.A_dense()[inequality])
        return data
    if name == "highs":
        upper = qp.P_csc_upper()
        lower = upper.T.tocsc()
        lower.sort_indices()
        data = {"q": qp.q, "lb": lb, "ub": ub, "l": qp.l, "u": qp.u}
        return data | {"A": qp.A_data(), "P": lower.data}
    raise AssertionError(name)


def assert_same_data(got: dict[str, Any], want: dict[str, Any]) -> None:
    assert set(got) == set(want)
    for key, value in want.items():
        if sp.issparse(value):
            # The native CSC matrix keeps its pattern; compare its values as a matrix.
            np.testing.assert_array_equal(got[key].toarray(), value.toarray(), err_msg=key)
        else:
            np.testing.assert_array_equal(got[key], value, err_msg=key)


def native_x(name: str, backend: Any, answer: Any) -> np.ndarray:
    """The primal point of the last native solve (what ``bare()`` returned, or the solver's state)."""
    if name == "daqp":
        return np.asarray(answer[0])
    if name == "osqp":
        return np.asarray(backend._native.solution.x)
    if name == "clarabel":
        return np.asarray(answer.x)
    if name == "piqp":
        return np.array(backend._solver.result.x)
    if name == "proxqp":
        return np.array(backend._solver.results.x)
    if name == "highs":
        return np.asarray(backend._solver.getSolution().col_value)
    raise AssertionError(name)


def usable(name: str, *solutions: Any) -> bool:
    """Whether all are usable; a known upstream failure of the backend skips the comparison."""
    for sol in solutions:
        if sol.status in EXPECT[name].known_failures:
            return False
        assert sol.status is Status.OPTIMAL, sol.message
    return True


class Buffers:
    """The arrays of one producer, refilled in place with the numbers of each QP (as a controller does)."""

    def __init__(self, qp: QP) -> None:
        self.P = qp.P.copy()
        self.A = qp.A.copy()
        self.q, self.l, self.u = (np.array(v) for v in (qp.q, qp.l, qp.u))
        self.lb = None if qp.lb is None else np.array(qp.lb)
        self.ub = None if qp.ub is None else np.array(qp.ub)
        self.structure = qp.structure

    def fill(self, qp: QP) -> QP:
        for name in ("P", "A"):
            mine, theirs = getattr(self, name), getattr(qp, name)
            if sp.issparse(mine):
                assert np.array_equal(mine.indices, theirs.indices), "random_qp keeps the pattern"
                mine.data[...] = theirs.data
            else:
                mine[...] = theirs
        for name in ("q", "l", "u", "lb", "ub"):
            mine = getattr(self, name)
            if mine is not None:
                mine[...] = getattr(qp, name)
        return QP.trusted(self.P, self.q, self.A, self.l, self.u, self.lb, self.ub, structure=self.structure)

    def spoil(self) -> None:
        """Overwrite every number with NaN (a solver that kept a view of them would see it)."""
        for name in ("P", "A"):
            value = getattr(self, name)
            (value.data if sp.issparse(value) else value)[...] = np.nan
        for name in ("q", "l", "u", "lb", "ub"):
            if getattr(self, name) is not None:
                getattr(self, name)[...] = np.nan


# ------------------------------------------------------------ in place
@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("name", NATIVE)
def test_updates_load_exactly_the_numbers_of_each_qp(name: str, family: str) -> None:
    qps = [random_qp(seed, **FAMILIES[family]) for seed in SEEDS]
    assert len({qp.structure for qp in qps}) == 1
    backend = get_backend(name)
    for qp in qps:
        sol = backend.solve(qp)
        assert_same_data(native_data(name, backend, qp), expected_native(name, qp, backend))
        fresh = get_backend(name).solve(qp)
        if usable(name, sol, fresh):
            assert x_error(sol.x, fresh.x) <= AGREE[name]
            assert sol.objective == pytest.approx(qp.objective(sol.x), rel=1e-12, abs=1e-12)
    assert (backend.setups, backend.updates) == (1, len(qps) - 1)


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("name", NATIVE)
def test_a_producer_mutating_the_same_arrays(name: str, family: str) -> None:
    """QP.trusted over one set of buffers refilled between calls, then spoiled with NaN."""
    qps = [random_qp(seed, **FAMILIES[family]) for seed in SEEDS]
    buffers = Buffers(qps[0])
    backend = get_backend(name)
    kept = []
    for qp in qps:
        sol = backend.solve(buffers.fill(qp))
        fresh = get_backend(name).solve(qp)
        if usable(name, sol, fresh):
            assert x_error(sol.x, fresh.x) <= AGREE[name]
            kept.append((sol, sol.x.copy(), sol.y.copy()))
    assert backend.setups == 1
    buffers.spoil()  # nothing of the backend or of its answers refers to these arrays
    for sol, x, y in kept:
        np.testing.assert_array_equal(sol.x, x)
        np.testing.assert_array_equal(sol.y, y)
    last = random_qp(99, **FAMILIES[family])
    sol, fresh = backend.solve(last), get_backend(name).solve(last)
    if usable(name, sol, fresh):
        assert x_error(sol.x, fresh.x) <= AGREE[name]
    assert backend.setups == 1


@pytest.mark.parametrize("name", NATIVE)
def test_a_new_full_pattern_of_a_sparse_p_with_the_same_upper_triangle(name: str) -> None:
    """The structure fixes the pattern of P's upper triangle only; a lower-triangle change must be seen."""
    base = random_qp(50, sparse=True)
    P = base.P.tocoo()
    present = set(zip(P.row.tolist(), P.col.tolist(), strict=True))
    row, col = next((r, c) for c in range(base.n) for r in range(c + 1, base.n) if (r, c) not in present)
    extra = sp.csc_matrix((np.append(P.data, 0.0), (np.append(P.row, row), np.append(P.col, col))), shape=P.shape)
    assert extra.nnz == base.P.nnz + 1  # one explicit zero more, in the lower triangle
    other = dataclasses.replace(random_qp(51, sparse=True), P=extra)
    assert other.structure == base.structure
    backend = get_backend(name)
    for qp in (base, other, random_qp(52, sparse=True), other):
        sol, fresh = backend.solve(qp), get_backend(name).solve(qp)
        if usable(name, sol, fresh):
            assert x_error(sol.x, fresh.x) <= AGREE[name]
    assert backend.setups == 1


@pytest.mark.parametrize("name", NATIVE)
def test_no_bounds_and_infinite_bounds_are_set_up_apart(name: str) -> None:
    """Both have the same structure (the same finite masks) but not the same native layout."""
    free = random_qp(60, box=False)
    infinite = dataclasses.replace(free, lb=np.full(free.n, -np.inf), ub=np.full(free.n, np.inf))
    assert free.structure == infinite.structure and not free.has_bounds and infinite.has_bounds
    backend = get_backend(name)
    first, second = backend.solve(free), backend.solve(infinite)
    assert backend.setups == 2
    assert first.y_bounds is None and second.y_bounds is not None
    if usable(name, first, second):
        assert x_error(first.x, second.x) <= AGREE[name]


@pytest.mark.parametrize("name", NATIVE)
def test_extras_on_the_update_path(name: str) -> None:
    backend = get_backend(name)
    for seed in (0, 1, 2):
        sol = backend.solve(random_qp(seed))
        assert isinstance(sol.extras, dict)
        assert EXTRA_FIELDS[name] <= set(sol.extras), sorted(sol.extras)
        for key, value in sol.extras.items():
            assert type(value) in (bool, int, float, str), (key, value)
    assert backend.updates == 2


# ----------------------------------------------------------- bare_call
@pytest.mark.parametrize("family", ["mpc-dense", "mpc-sparse"])
@pytest.mark.parametrize("name", NATIVE)
def test_bare_call_runs_the_native_solver_on_the_qp(name: str, family: str) -> None:
    qp = random_qp(70, **FAMILIES[family])
    ws = np.zeros(qp.n)
    buffers = Buffers(qp)
    backend = get_backend(name)
    bare = backend.bare_call(buffers.fill(qp), ws)
    assert callable(bare) and (backend.setups, backend.updates) == (1, 0)
    buffers.spoil()  # the function converted the numbers once and owns them
    first = native_x(name, backend, bare())
    again = native_x(name, backend, bare())
    sol = backend.solve(qp, warm_start=ws)
    assert (backend.setups, backend.updates) == (1, 1)  # solve took the update path of the same solver
    if not usable(name, sol):
        pytest.xfail(f"known {name} failure: {sol.status.name}")
    assert x_error(first, sol.x) <= AGREE[name] and x_error(again, sol.x) <= AGREE[name]
    assert EXTRA_FIELDS[name] <= set(sol.extras)
    later = random_qp(71, **FAMILIES[family])  # solve moves the solver on; bare loads its own QP again
    backend.solve(later)
    assert x_error(native_x(name, backend, bare()), sol.x) <= AGREE[name]


@pytest.mark.parametrize("family", ["mpc-dense", "mpc-sparse"])
@pytest.mark.parametrize("name", NATIVE)
def test_bare_calls_run_one_native_solver_over_a_sequence(name: str, family: str) -> None:
    """Each function loads its own QP: called in order (and again), each answers its QP."""
    qps = [random_qp(seed, **FAMILIES[family]) for seed in (80, 81, 82)]
    backend = get_backend(name)
    calls = backend.bare_calls(qps, [np.zeros(qp.n) for qp in qps])
    assert len(calls) == 3 and backend.setups == 1  # one native solver for all
    expected = [get_backend(name).solve(qp) for qp in qps]
    for _ in range(2):
        for call, sol in zip(calls, expected):
            answer = native_x(name, backend, call())
            if not usable(name, sol):
                pytest.xfail(f"known {name} failure: {sol.status.name}")
            assert x_error(answer, sol.x) <= AGREE[name]


@pytest.mark.parametrize("name", NATIVE)
def test_bare_calls_check_their_arguments(name: str) -> None:
    backend = get_backend(name)
    dense, sparse = random_qp(83, **FAMILIES["mpc-dense"]), random_qp(83, **FAMILIES["mpc-sparse"])
    with pytest.raises(InvalidArgumentError, match="non-empty sequence with one warm start each, got 0 QPs"):
        backend.bare_calls([])
    with pytest.raises(InvalidArgumentError, match="got 2 QPs and 1 warm starts"):
        backend.bare_calls([dense, dense], [None])
    with pytest.raises(InvalidArgumentError, match=r"qps\[1\] has another structure than qps\[0\]"):
        backend.bare_calls([dense, sparse])
    with pytest.raises(InvalidArgumentError, match=r"qps\[1\] must be a solvers.QP"):
        backend.bare_calls([dense, "qp"])  # type: ignore[list-item]
    assert backend.setups == 0


@pytest.mark.parametrize("name", NATIVE)
def test_bare_call_checks_its_arguments(name: str) -> None:
    backend = get_backend(name)
    qp = random_qp(72)
    with pytest.raises(InvalidArgumentError, match=r"warm_start must have shape \(12,\), got \(3,\)"):
        backend.bare_call(qp, np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="warm_start must be finite"):
        backend.bare_call(qp, np.full(qp.n, np.nan))
    with pytest.raises(InvalidArgumentError, match="qp must be a solvers.QP"):
        backend.bare_call("qp")  # type: ignore[arg-type]
    assert backend.setups == 0


@pytest.mark.parametrize("name", CVXPY)
def test_cvxpy_backends_have_a_floor_call_instead(name: str) -> None:
    from solvers.cvxpy_ import floor_call

    qp = random_qp(73, **FAMILIES["mpc-dense"])
    backend = get_backend(name)
    with pytest.raises(UnsupportedError, match="has no bare native call"):
        backend.bare_call(qp)
    assert backend.setups == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy warns about inaccurate solutions
        floor = floor_call(backend, qp, np.zeros(qp.n))
        value, method_value = floor(), backend.floor_call(qp)()
        sol = backend.solve(qp)
    assert sol.status is Status.OPTIMAL, sol.message
    # The floor's problem is the same QP: its optimal value is the objective.
    tol = EXPECT[name].x_tol * max(1.0, abs(sol.objective))
    assert value == pytest.approx(sol.objective, abs=tol) and method_value == pytest.approx(value, abs=tol)
    with pytest.raises(InvalidArgumentError, match="backend must be a cvxpy backend"):
        floor_call(object(), qp)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="qp must be a solvers.QP, got str"):
        floor_call(backend, "qp")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", CVXPY)
def test_floor_calls_solve_a_sequence_of_qps_on_one_problem(name: str) -> None:
    from solvers.cvxpy_ import floor_calls

    first = random_qp(74, **FAMILIES["mpc-dense"])
    rng = np.random.default_rng(75)
    # a second QP of the same structure: other numbers, the same finite sides
    second = QP(P=first.P_dense() + 0.5 * np.eye(first.n), q=first.q + rng.normal(size=first.n), A=first.A_dense(),
                l=first.l, u=first.u, lb=first.lb, ub=first.ub)  # fmt: skip
    backend = get_backend(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy warns about inaccurate solutions
        calls = floor_calls(backend, [first, second], [np.zeros(first.n), None])
        values = [calls[1](), calls[0](), calls[1]()]  # in any order, each loads its own numbers
        objectives = [backend.solve(qp).objective for qp in (second, first)]
    for value, objective in zip(values, objectives + objectives[:1]):
        assert value == pytest.approx(objective, abs=EXPECT[name].x_tol * max(1.0, abs(objective)))
    assert abs(objectives[0] - objectives[1]) > 1e-3  # so the check above tells them apart
    other = random_qp(76, **{**FAMILIES["mpc-dense"], "n": first.n + 1})
    with pytest.raises(InvalidArgumentError, match=r"qps\[1\] has another structure"):
        floor_calls(backend, [first, other])
    with pytest.raises(InvalidArgumentError, match="one entry per QP"):
        floor_calls(backend, [first, second], [None])
    with pytest.raises(InvalidArgumentError, match="at least one QP"):
        floor_calls(backend, [])


class _Plain(BackendBase):
    """A backend without a native per-step call (no ``_bare``)."""

    name = "plain"
    package = "numpy"
    extra = "numpy"
    status_map: ClassVar[MappingProxyType[Any, Status]] = MappingProxyType({"ok": Status.OPTIMAL})

    def _setup(self, qp, warm_start):
        pass

    def _update(self, qp):
        pass

    def _solve(self, qp, warm_start):
        x = np.linalg.solve(qp.P_dense(), -qp.q)
        return RawResult(x, np.zeros(qp.m), np.zeros(qp.n), "ok", "ok", 1, extras={"k": 1.0})


def test_bare_call_of_a_backend_without_one() -> None:
    backend = _Plain()
    with pytest.raises(UnsupportedError, match="backend 'plain' has no bare native call"):
        backend.bare_call(QP(np.eye(2), np.ones(2)))
    assert backend.setups == 0 and issubclass(UnsupportedError, NotImplementedError)


# ---------------------------------------------------------- conversion
QP2 = QP(2 * np.eye(2), np.array([2.0, -4.0]), np.array([[1.0, 1.0]]), [-np.inf], [10.0], [-5.0, -5.0], [5.0, 5.0])


@pytest.mark.parametrize("fresh", [False, True])
def test_the_lean_conversion_gives_what_the_checked_one_gives(fresh: bool) -> None:
    backend = type("Fresh" if fresh else "Copied", (_Plain,), {"fresh_results": fresh})()
    backend.solve(QP2)
    raw = backend._solve(QP2, None)
    lean = backend._convert_usual(QP2, raw, 0.25, 0.5, 0.0)
    checked = backend._convert_checked(QP2, raw, 0.25, 0.5, 0.0)
    assert lean is not None
    for field in dataclasses.fields(checked):
        if field.name != "wall_time":
            a, b = getattr(lean, field.name), getattr(checked, field.name)
            assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, field.name
    assert (lean.x is raw.x, lean.y is raw.y, lean.extras is raw.extras) == (fresh, fresh, fresh)


@pytest.mark.parametrize(
    "change",
    [
        {"x": np.array([1.0, np.inf])},
        {"x": np.array([1, 2])},
        {"x": [1.0, 2.0]},
        {"y": np.zeros(2)},
        {"y_bounds": np.zeros(1, dtype=np.float32)},
        {"code": np.str_("ok")},
        {"code": "weird"},
        {"iterations": np.int64(3)},
        {"message": 3},
        {"solve_time": 1},
        {"extras": MappingProxyType({"k": 1})},
    ],
)
def test_anything_unusual_takes_the_checked_path(change: dict[str, Any]) -> None:
    raw = _Plain()._solve(QP2, None)._replace(**change)
    assert _Plain()._convert_usual(QP2, raw, 0.0, 0.0, 0.0) is None


def test_warm_starts_of_every_kind() -> None:
    installed = [name for name in NATIVE_NAMES if registry.backend_class(name).is_installed()]
    if not installed:
        pytest.skip("no native backend is installed")
    backend = get_backend(installed[0])
    qp = random_qp(80)
    start = np.linspace(-0.1, 0.1, qp.n)
    x = backend.solve(qp, warm_start=start).x
    for other in (list(start), start.astype(np.float32).astype(float), start.copy()):
        assert x_error(get_backend(backend.name).solve(qp, warm_start=other).x, x) <= AGREE[backend.name]
    backend.solve(qp, warm_start=np.arange(qp.n))  # integers are accepted (converted)
    for bad, match in ((np.full(qp.n, np.inf), "must be finite"), (np.zeros((qp.n, 1)), "must have shape")):
        with pytest.raises(InvalidArgumentError, match=match):
            backend.solve(qp, warm_start=bad)


# ---------------------------------------------------------- native info
class _Info:
    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)

    def method(self) -> None:  # not a field
        pass


def test_scalar_fields_of_objects_namespaces_and_mappings() -> None:
    first = _Info(a=1, b=np.float64(2.5), c=np.zeros(2), d="x", e=Status.OPTIMAL, f=True)
    want = {"a": 1, "b": 2.5, "d": "x", "e": "OPTIMAL", "f": True}
    assert scalar_fields(first) == want
    assert scalar_fields(_Info(a=2, b=3.0, c=None, d="y", e=Status.UNKNOWN, f=False)) == {
        "a": 2,
        "b": 3.0,
        "d": "y",
        "e": "UNKNOWN",
        "f": False,
    }
    assert scalar_fields(_Info(a=3)) == {"a": 3}  # fields listed for the type, missing here
    assert scalar_fields(first, ("a", "zz")) == {"a": 1}
    namespace = SimpleNamespace(z=1, a=2.0, _hidden=3, arr=np.ones(1))
    assert list(scalar_fields(namespace)) == ["a", "z"]  # sorted, as dir() lists them
    assert scalar_fields({"a": 1, "lam": np.zeros(2), "b": np.int32(4)}) == {"a": 1, "b": 4}
    assert scalar_fields(MappingProxyType({"a": 1}), ["a", "b"]) == {"a": 1}


# ------------------------------------------------------------- buffers
def _sparse_symmetric(seed: int, n: int = 7) -> sp.csc_matrix:
    rng = np.random.default_rng(seed)
    M = sp.random(n, n, density=0.4, random_state=rng, format="csc") + sp.eye(n, format="csc")
    return sp.csc_matrix(M + M.T)


def test_dense_rows_and_entry_gather_follow_a_changed_sparse_pattern() -> None:
    P = _sparse_symmetric(1)
    P.sort_indices()
    copy = DenseRows(P, checked=True)
    upper = sp.triu(P, format="csc")
    upper.sort_indices()
    gather = EntryGather.upper(P, upper)
    np.testing.assert_array_equal(copy.out, P.toarray())
    np.testing.assert_array_equal(gather.out, upper.data)
    # Same upper triangle, one more explicit entry below the diagonal.
    coo = P.tocoo()
    spot = next((int(r), int(c)) for r in range(7) for c in range(r) if P[r, c] == 0)
    Q = sp.csc_matrix((np.append(coo.data * 2, 5.0), (np.append(coo.row, spot[0]), np.append(coo.col, spot[1]))))
    Q.sort_indices()
    np.testing.assert_array_equal(copy.load(Q), Q.toarray())
    np.testing.assert_array_equal(gather.load(Q), 2 * upper.data)
    np.testing.assert_array_equal(copy.load(P * 3), 3 * P.toarray())  # back: the old entry is zero again


def test_dense_rows_blocks_and_orders() -> None:
    A = np.arange(12.0).reshape(3, 4)
    rows = DenseRows(A, [("A", np.array([2, 0])), ("I", np.array([1, 3]))], order="F")
    want = np.vstack((A[[2, 0]], np.eye(4)[[1, 3]]))
    np.testing.assert_array_equal(rows.out, want)
    assert rows.out.flags.f_contiguous
    memory = rows.out.__array_interface__["data"][0]
    np.testing.assert_array_equal(rows.load(A + 1), np.vstack(((A + 1)[[2, 0]], np.eye(4)[[1, 3]])))
    assert rows.out.__array_interface__["data"][0] == memory
    sparse = DenseRows(sp.csc_matrix(A), [("A", np.array([1]))])
    np.testing.assert_array_equal(sparse.load(sp.csc_matrix(A * 2)), 2 * A[[1]])


def test_side_gather_pieces() -> None:
    sides = SideGather(3, 2)
    first = sides.vector(("l", np.arange(2), 1.0), ("ub", np.array([2]), -1.0), ("inf", np.arange(2), 1.0))
    second = sides.vector(("lb", np.arange(3), 1.0))
    third = sides.vector()
    l, u = np.array([1.0, 2.0]), np.array([3.0, 4.0])
    sides.load(l, u, np.array([-1.0, -2.0, -3.0]), np.array([5.0, 6.0, 7.0]))
    np.testing.assert_array_equal(first, [1.0, 2.0, -7.0, np.inf, np.inf])
    np.testing.assert_array_equal(second, [-1.0, -2.0, -3.0])
    assert third.size == 0
    sides.load(l, u, None, None)  # no bounds: infinite
    np.testing.assert_array_equal(first, [1.0, 2.0, -np.inf, np.inf, np.inf])
    np.testing.assert_array_equal(second, [-np.inf] * 3)


def test_row_stack_values_into_matches_values() -> None:
    A = _sparse_symmetric(2)[:5]
    A = sp.csc_matrix(A)
    A.sort_indices()
    stack = RowStack(A, [("A", np.array([4, 1]), -1.0), ("I", np.array([0, 6]), 1.0), ("A", np.arange(5), 1.0)])
    out = np.empty(stack.indices.size)
    for M in (A, A * 3):
        stack.load(M)
        np.testing.assert_array_equal(stack.values_into(out), stack.values(M.data))
    dense = np.arange(10.0).reshape(2, 5)
    dense_stack = RowStack(sp.csc_matrix(np.ones((2, 5))), [("A", np.array([1, 0]), 1.0)])
    dense_stack.load(dense)
    np.testing.assert_array_equal(
        dense_stack.values_into(np.empty(10)), dense_stack.values(csc_values_into(dense, np.empty(10)))
    )


# ---------------------------------------------------------------- OSQP
def _osqp_installed() -> bool:
    return registry.backend_class("osqp").is_installed()


@pytest.mark.skipif(not _osqp_installed(), reason="osqp not installed")
def test_osqp_through_its_public_api_gives_the_same_answers() -> None:
    """The fallback for an osqp whose wrapper does not expose its native solver object."""
    from solvers.osqp_ import OSQPBackend, _PublicAPI

    class Public(OSQPBackend):
        @staticmethod
        def _extension(solver: Any) -> Any:
            return _PublicAPI(solver)

    public, native = Public(), get_backend("osqp")
    for seed in SEEDS:
        qp = random_qp(seed, **FAMILIES["mpc-sparse"])
        a, b = public.solve(qp, warm_start=np.zeros(qp.n)), native.solve(qp, warm_start=np.zeros(qp.n))
        assert a.status is b.status is Status.OPTIMAL
        assert x_error(a.x, b.x) <= AGREE["osqp"]
        assert EXTRA_FIELDS["osqp"] <= set(a.extras) and a.iterations == a.extras["iter"]
    assert public.setups == 1
    assert callable(public.bare_call(qp)) and isinstance(public._native, _PublicAPI)


@pytest.mark.skipif(not _osqp_installed(), reason="osqp not installed")
def test_osqps_polishing_note_is_silenced(capfd: pytest.CaptureFixture[str]) -> None:
    free = QP(np.eye(2), np.zeros(2), np.eye(2), -np.ones(2), np.ones(2))  # no active constraint
    backend = get_backend("osqp")
    for _ in range(2):
        assert backend.solve(free).status is Status.OPTIMAL
    captured = capfd.readouterr()
    assert "olish" not in captured.out and "olish" not in captured.err


def test_quiet_python_stdout_nests_and_restores(capsys: pytest.CaptureFixture[str]) -> None:
    import sys

    from solvers._quiet import quiet_python_stdout

    before = sys.stdout
    with quiet_python_stdout:
        print("hidden")
        with quiet_python_stdout:
            print("hidden too")
        print("still hidden")
    print("shown")
    assert sys.stdout is before
    assert capsys.readouterr().out == "shown\n"


# ------------------------------------------------------------- resolve
def _same_answer(lean: Any, sol: Any, tol: float) -> None:
    """``resolve`` answered as ``solve``: a LeanAnswer of x within ``tol`` for a usable finite x, else the same solution."""
    if sol.status.is_usable and sol.x is not None and np.all(np.isfinite(sol.x)):
        assert type(lean) is LeanAnswer
        assert x_error(lean.x, sol.x) <= tol
        assert (lean.status, lean.iterations, lean.message) == (sol.status, sol.iterations, sol.message)
    else:
        assert type(lean) is QPSolution
        assert (lean.status, lean.message) == (sol.status, sol.message)


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("name", NATIVE + CVXPY)
def test_resolve_gives_what_solve_gives(name: str, family: str) -> None:
    """Backends fed the same sequence of QPs, solving or resolving: the same answers.

    ``resolve`` makes the same native calls with the same numbers as ``solve``, so its answers
    are bitwise those of ``solve``. ProxQP is the exception: two of its instances given the same
    numbers may differ in the last bits (observed 1.5e-16, from where its buffers lie in memory),
    so its answers must agree within the agreement of in-place updates.
    """
    qps = [random_qp(seed, **FAMILIES[family]) for seed in SEEDS]
    mine, theirs = Buffers(qps[0]), Buffers(qps[0])
    solving, resolving = get_backend(name), get_backend(name)
    tol = AGREE[name] if name == "proxqp" else 0.0
    for i, qp in enumerate(qps):
        start = np.linspace(-0.1, 0.1, qp.n)
        sol = solving.solve(theirs.fill(qp), warm_start=start)
        lean = resolving.resolve(mine.fill(qp), start.copy())
        if i == 0:  # the first QP of a structure sets the solver up: a full solution
            assert type(lean) is QPSolution
            assert (lean.status, lean.message) == (sol.status, sol.message)
        else:
            _same_answer(lean, sol, tol)
    assert (resolving.setups, resolving.updates) == (solving.setups, solving.updates) == (1, len(qps) - 1)


@pytest.mark.parametrize("name", NATIVE)
def test_resolve_loads_and_unloads_a_time_limit_as_solve(name: str) -> None:
    """resolve with a time limit answers what solve with it answers (the same native calls: the
    same x bit for bit, lean; ProxQP's answers are not repeatable to the bit, so within its
    agreement there), unloads a limit loaded by either, and passes a bad limit to solve, which
    raises as for any call."""
    qps = [random_qp(seed) for seed in SEEDS]
    backend, other = get_backend(name), get_backend(name)
    tol = AGREE[name] if name == "proxqp" else 0.0
    backend.solve(qps[0], time_limit=30.0)
    other.solve(qps[0], time_limit=30.0)
    limited = backend.resolve(qps[1], None, 30.0)
    _same_answer(limited, other.solve(qps[1], time_limit=30.0), tol)
    if backend.supports_time_limit:
        assert backend._loaded_time_limit == 30.0
    unloaded = backend.resolve(qps[2])
    _same_answer(unloaded, other.solve(qps[2]), tol)
    assert backend._loaded_time_limit is None
    with pytest.raises(InvalidArgumentError, match="time_limit must be a positive number"):
        backend.resolve(qps[3], None, -1.0)
    assert backend.setups == 1


@pytest.mark.parametrize("name", NATIVE)
def test_a_native_crash_in_resolve_is_a_solver_error(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    qps = [random_qp(seed) for seed in SEEDS]
    backend = get_backend(name)
    backend.solve(qps[0])

    def crash(qp: QP, warm_start: Any) -> None:
        raise RuntimeError("native crash")

    monkeypatch.setattr(backend, "_run", crash)  # the native solve of resolve (and of _solve)
    answer = backend.resolve(qps[1])
    assert type(answer) is QPSolution and answer.status is Status.SOLVER_ERROR
    assert answer.message == "RuntimeError: native crash" and answer.x is None
    monkeypatch.undo()
    assert type(backend.resolve(qps[2])) is QPSolution  # reset: set up again, through solve
    assert backend.setups == 2


@pytest.mark.parametrize(
    "change",
    [
        {"x": np.array([1.0, np.inf])},
        {"x": np.array([1.0, np.nan])},
        {"x": np.array([1, 2])},
        {"x": [1.0, 2.0]},
        {"x": np.zeros(3)},
        {"x": None},
        {"code": "weird"},
        {"code": ["unhashable"]},
        {"iterations": np.int64(3)},
        {"iterations": -1},
        {"message": 3},
    ],
)
def test_anything_unusual_in_resolve_is_the_checked_solution(change: dict[str, Any]) -> None:
    class Odd(_Plain):
        def _solve(self, qp: QP, warm_start: Any) -> RawResult:
            return super()._solve(qp, warm_start)._replace(**change)

    solving, resolving = Odd(), Odd()
    solving.solve(QP2), resolving.solve(QP2)
    sol, lean = solving.solve(QP2), resolving.resolve(QP2)
    assert type(lean) is QPSolution
    for field in dataclasses.fields(sol):
        if field.name not in ("wall_time", "setup_time", "solve_time"):
            a, b = getattr(lean, field.name), getattr(sol, field.name)
            assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, field.name


@pytest.mark.parametrize("fresh", [False, True])
def test_resolve_hands_over_x_as_solve_does(fresh: bool) -> None:
    backend = type("Fresh" if fresh else "Copied", (_Plain,), {"fresh_results": fresh})()
    backend.solve(QP2)
    raws = []
    native = backend._solve
    backend._solve = lambda qp, ws: raws.append(native(qp, ws)) or raws[-1]  # type: ignore[method-assign]
    lean = backend.resolve(QP2)
    assert type(lean) is LeanAnswer and lean.iterations == 1 and lean.message == "ok"
    assert (lean.x is raws[-1].x) == fresh


@pytest.mark.parametrize("name", NATIVE)
def test_resolve_honours_a_subclass_that_overrides_solve(name: str) -> None:
    """A subclass changing ``_solve`` changes what resolve answers too (resolve then calls ``_solve``)."""

    class Shifted(registry.backend_class(name)):  # type: ignore[misc, valid-type]
        def _solve(self, qp: QP, warm_start: Any) -> RawResult:
            raw = super()._solve(qp, warm_start)
            return raw._replace(x=raw.x + 1.0)

    qps = [random_qp(seed) for seed in SEEDS]
    shifted, plain = Shifted(), get_backend(name)
    for qp in qps:
        a, b = shifted.resolve(qp), plain.resolve(qp)
        if b.status.is_usable:  # ProxQP's instances may differ in the last bits (see above)
            np.testing.assert_allclose(a.x, b.x + 1.0, rtol=0.0, atol=AGREE[name] if name == "proxqp" else 0.0)
