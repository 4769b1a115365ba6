"""Malformed native answers become non-usable statuses, never exceptions or truncated data.

The backends here are small real subclasses of :class:`BackendBase` whose
``_solve`` returns a chosen :class:`RawResult` (no solver is mocked).
"""

from __future__ import annotations

import re
import warnings
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
import pytest

from solvers import QP, BackendBase, RawResult, Status

QP2 = QP(2 * np.eye(2), np.array([2.0, -4.0]), np.array([[1.0, 1.0]]), [-np.inf], [10.0], [-5.0, -5.0], [5.0, 5.0])
X2 = np.array([-1.0, 2.0])


class _Fixed(BackendBase):
    """Returns ``answer`` (fields of RawResult to override) for every QP."""

    name = "fixed-answer"
    package = "numpy"
    extra = "numpy"
    status_map: ClassVar[MappingProxyType[Any, Status]] = MappingProxyType(
        {"ok": Status.OPTIMAL, "limit": Status.MAX_ITERATIONS}
    )
    answer: ClassVar[dict[str, Any]] = {}

    def _setup(self, qp, warm_start):
        pass

    def _update(self, qp):
        pass

    def _solve(self, qp, warm_start):
        raw = RawResult(X2.copy(), np.zeros(qp.m), np.zeros(qp.n), "ok", "ok", 3)
        return raw._replace(**self.answer)


def solve_with(**answer: Any):
    backend = type("Answer", (_Fixed,), {"answer": answer})()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. no ComplexWarning
        return backend.solve(QP2)


def test_a_well_formed_answer() -> None:
    sol = solve_with()
    assert sol.status is Status.OPTIMAL and sol.message == "ok"
    np.testing.assert_array_equal(sol.x, X2)
    assert sol.iterations == 3 and sol.extras == {} and sol.qp is QP2


@pytest.mark.parametrize(
    "x, status, match",
    [
        (np.array([-1.0 + 1e-3j, 2.0]), Status.NUMERICAL_ERROR, r"x is complex \(max \|imag\| = 0\.001\)"),
        (np.array([-1.0 + np.nan * 1j, 2.0]), Status.NUMERICAL_ERROR, r"x is complex"),
        (np.array([-1.0, 2.0, 3.0]), Status.SOLVER_ERROR, r"x has shape \(3,\), expected \(2,\)"),
        (np.array([-1.0]), Status.SOLVER_ERROR, r"x has shape \(1,\), expected \(2,\)"),
        (X2[:, None], Status.SOLVER_ERROR, r"x has shape \(2, 1\), expected \(2,\)"),
        (np.float64(1.0), Status.SOLVER_ERROR, r"x has shape \(\), expected \(2,\)"),
        (["a", "b"], Status.SOLVER_ERROR, r"x has dtype <U1, not real numbers"),
        ([1.0, object()], Status.SOLVER_ERROR, r"x has dtype object, not real numbers"),
        ([[1.0], [2.0, 3.0]], Status.SOLVER_ERROR, r"x could not be read as an array"),
        (np.array([np.nan, 2.0]), Status.NUMERICAL_ERROR, r"x is not finite"),
        (None, Status.SOLVER_ERROR, r"the solver reported success but returned no x"),
    ],
)
def test_malformed_x(x: Any, status: Status, match: str) -> None:
    sol = solve_with(x=x)
    assert sol.status is status and not sol.status.is_usable
    assert sol.x is None and sol.objective is None
    assert sol.message.startswith("ok [")
    assert re.search(match, sol.message), sol.message


@pytest.mark.parametrize(
    "x",
    [
        np.array([-1.0 + 0j, 2.0 + 0j]),  # complex dtype, zero imaginary part: the real part is exact
        [-1.0, 2.0],
        np.array([-1, 2], dtype=np.int32),
        np.array([np.float32(-1.0), np.float32(2.0)], dtype=object),
    ],
    ids=["complex-zero-imag", "list", "int32", "object-floats"],
)
def test_lossless_x_types_are_accepted(x: Any) -> None:
    sol = solve_with(x=x)
    assert sol.status is Status.OPTIMAL and sol.message == "ok"
    assert sol.x.dtype == np.float64
    np.testing.assert_array_equal(sol.x, X2)


def test_a_nan_x_with_a_failure_status_is_dropped_quietly() -> None:
    sol = solve_with(x=np.full(2, np.nan), code="limit", message="limit")
    assert sol.status is Status.MAX_ITERATIONS and sol.x is None and sol.message == "limit"


def test_malformed_x_keeps_a_failure_status() -> None:
    sol = solve_with(x=np.zeros(5), code="limit", message="limit")
    assert sol.status is Status.MAX_ITERATIONS and sol.x is None
    assert sol.message == "limit [x has shape (5,), expected (2,)]"


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("y", np.zeros(3), r"y has shape \(3,\), expected \(1,\)"),
        ("y", np.array([1j]), r"y is complex"),
        ("y", ["a"], r"y has dtype <U1, not real numbers"),
        ("y_bounds", np.zeros(1), r"y_bounds has shape \(1,\), expected \(2,\)"),
    ],
)
def test_malformed_duals_are_dropped_with_a_note(field: str, value: Any, match: str) -> None:
    sol = solve_with(**{field: value})
    assert sol.status is Status.OPTIMAL  # x is fine
    assert getattr(sol, field) is None
    assert re.search(match, sol.message), sol.message
    assert np.isnan(sol.dual_residual()) and np.isnan(sol.duality_gap())


@pytest.mark.parametrize(
    "code, status, match",
    [
        (["ok"], Status.SOLVER_ERROR, r"status code \['ok'\] has the unexpected type list"),
        (1, Status.SOLVER_ERROR, r"status code 1 has the unexpected type int \(the status table .* is keyed by str\)"),
        (None, Status.SOLVER_ERROR, r"status code None has the unexpected type NoneType"),
        ("weird", Status.UNKNOWN, r"status code 'weird' is not in the status table of backend"),
        (np.str_("ok"), Status.OPTIMAL, None),
    ],
)
def test_status_codes(code: Any, status: Status, match: str | None) -> None:
    sol = solve_with(code=code)
    assert sol.status is status
    if match is None:
        assert sol.message == "ok"
    else:
        assert re.search(match, sol.message), sol.message


class _IntCodes(_Fixed):
    status_map: ClassVar[MappingProxyType[Any, Status]] = MappingProxyType({1: Status.OPTIMAL})


@pytest.mark.parametrize(
    "code, status",
    [(1, Status.OPTIMAL), (np.int32(1), Status.OPTIMAL), (True, Status.SOLVER_ERROR), (1.0, Status.SOLVER_ERROR)],
)
def test_integer_status_tables_take_integers_only(code: Any, status: Status) -> None:
    backend = type("Answer", (_IntCodes,), {"answer": {"code": code}})()
    assert backend.solve(QP2).status is status


@pytest.mark.parametrize(
    "iterations, expected, ok",
    [(7, 7, True), (np.int64(7), 7, True), (7.0, 7, True), (None, None, True)]
    + [(value, None, False) for value in ("7", 2.5, -1, True, float("nan"), [7])],
)
def test_iteration_counts(iterations: Any, expected: int | None, ok: bool) -> None:
    sol = solve_with(iterations=iterations)
    assert sol.iterations == expected
    if ok:
        assert sol.status is Status.OPTIMAL and sol.message == "ok"
    else:
        assert sol.status is Status.SOLVER_ERROR
        assert f"iterations {iterations!r} is not a non-negative integer" in sol.message
        assert sol.x is not None  # the point itself was fine


def test_other_fields() -> None:
    sol = solve_with(message=42, setup_time="slow", solve_time=-1.0, extras=["a"])
    assert sol.status is Status.OPTIMAL
    assert sol.message.startswith("42 [") and "setup_time 'slow' ignored" in sol.message
    assert "solve_time -1.0 ignored" in sol.message and "extras of type list ignored" in sol.message
    assert sol.setup_time >= 0 and sol.solve_time >= 0 and sol.extras == {}
    assert solve_with(extras={"k": 1}).extras == {"k": 1}


class _NotARawResult(_Fixed):
    def _solve(self, qp, warm_start):
        return (X2, None, None, "ok", "ok")


class _BrokenMessage(_Fixed):
    def _solve(self, qp, warm_start):
        class Loud:
            def __str__(self) -> str:
                raise RuntimeError("cannot print")

        return super()._solve(qp, warm_start)._replace(message=Loud())


def test_a_backend_returning_something_else_is_a_solver_error() -> None:
    sol = _NotARawResult().solve(QP2)
    assert sol.status is Status.SOLVER_ERROR and sol.x is None
    assert sol.message == "malformed solver answer: _solve returned tuple, not a RawResult"


def test_a_conversion_failure_is_a_solver_error() -> None:
    sol = _BrokenMessage().solve(QP2)
    assert sol.status is Status.SOLVER_ERROR and sol.x is None
    assert sol.message == "malformed solver answer (RuntimeError: cannot print)"
