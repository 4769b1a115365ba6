"""A backend's raw answer (:class:`RawResult`) and its conversion into a checked :class:`~solvers.qp.QPSolution`.

A well-formed answer (exact float64 arrays of the right shapes, a known
status code, plain scalars) is converted without the checks of the general
path (:meth:`Answers._convert_usual`), which still handles, and explains,
anything unusual (:meth:`Answers._convert_checked`): a malformed field turns
into a non-usable status with an explanation in the message, never into an
exception.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .options import is_integer, is_real
from .qp import QP, QPSolution, Status

__all__ = ["Answers", "RawResult"]


class RawResult(NamedTuple):
    """What a backend's ``_solve`` hands back to :meth:`~solvers.BackendBase.solve`.

    ``code`` is looked up in the backend's ``status_map``. ``setup_time`` and
    ``solve_time`` override the wall-clock split measured by the base class
    when the backend knows better (the cvxpy backends do). ``extras`` holds
    the native solver's details (becomes :attr:`~solvers.QPSolution.extras`).

    Nothing here is trusted: :meth:`~solvers.BackendBase.solve` checks every field and
    turns a malformed one into a non-usable status with an explanation in the
    message, never into an exception. ``x`` must be a finite real vector of
    shape ``(n,)``; ``y`` and ``y_bounds`` must be real vectors of shapes
    ``(m,)`` and ``(n,)`` (a malformed one is dropped, with a note in the
    message, and the status is kept).
    """

    x: np.ndarray | None
    y: np.ndarray | None
    y_bounds: np.ndarray | None
    code: Any
    message: str
    iterations: int | None = None
    setup_time: float | None = None
    solve_time: float | None = None
    extras: Mapping[str, Any] | None = None


class Answers:
    """The conversion of raw answers of a :class:`~solvers.BackendBase` (a base class of it).

    The class attributes ``status_map`` and ``fresh_results`` of
    :class:`~solvers.BackendBase` drive it.
    """

    # Set by BackendBase and the backends (documented there).
    name: str
    status_map: ClassVar[Mapping[Any, Status]]
    fresh_results: ClassVar[bool]
    #: Whether an optimal answer is the solution of the equality-constrained QP on its active
    #: set to rounding (an active-set solver that factors that system: DAQP), so that refining
    #: it there (:func:`solvers.polish.polished`) would change nothing.
    exact_active_set: ClassVar[bool] = False
    _status_keys: tuple[Mapping[Any, Status], frozenset[type]]

    def _finish(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        """Turn a :class:`RawResult` into a :class:`~solvers.QPSolution`; never raises."""
        try:
            return self._convert(qp, raw, setup, solve, t0)
        except Exception as exc:  # last line of defence: a malformed answer must not propagate
            return QPSolution(
                status=Status.SOLVER_ERROR,
                setup_time=setup,
                solve_time=solve,
                backend=self.name,
                message=f"malformed solver answer ({type(exc).__name__}: {exc})",
                wall_time=time.perf_counter() - t0,
                qp=qp,
            )

    def _convert(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        if type(raw) is RawResult:
            try:
                sol = self._convert_usual(qp, raw, setup, solve, t0)
            except Exception:
                sol = None
            if sol is not None:
                return sol
        return self._convert_checked(qp, raw, setup, solve, t0)

    def _convert_usual(self, qp: QP, raw: RawResult, setup: float, solve: float, t0: float) -> QPSolution | None:
        """The usual well-formed answer as a solution, or ``None`` when anything is unusual.

        A usable status and exact types only (float64 vectors of the right
        shapes, a code of the type of the status table's keys, an ``int``
        count, a ``str`` message, a ``dict`` of extras, a finite ``x`` and
        objective); anything else, failures included, goes to
        :meth:`_convert_checked`, which also explains what is wrong.
        """
        x, y, y_bounds, code, message, iterations, setup_time, solve_time, extras = raw
        table = self.status_map
        keys = self._status_keys
        if keys[0] is not table:
            keys = self._status_keys = (table, _key_types(table))
        if type(code) not in keys[1]:
            return None
        status = table.get(code)
        q = qp.q
        n = q.shape[0]
        f64 = _FLOAT
        if (
            (status is not Status.OPTIMAL and status is not Status.OPTIMAL_INACCURATE)  # failures: the checked path
            or type(x) is not np.ndarray
            or x.shape != (n,)
            or not (x.dtype is f64 or x.dtype == f64)
        ):
            return None
        # x'x is finite exactly when x is (short of an overflow beyond 1e154) and, unlike
        # products with other numbers, raises no floating-point warning for inf or NaN.
        if not math.isfinite(x.dot(x)):
            return None
        P = qp.P
        objective = 0.5 * float(x.dot(P.dot(x) if type(P) is np.ndarray else P @ x)) + float(q.dot(x))
        if not math.isfinite(objective):
            return None
        fresh = self.fresh_results
        if y is not None:
            if type(y) is not np.ndarray or y.shape != (qp.A.shape[0],) or not (y.dtype is f64 or y.dtype == f64):
                return None
            if not fresh:
                y = y.copy()
        if qp.lb is None and qp.ub is None:
            y_bounds = None
        elif y_bounds is not None:
            if (
                type(y_bounds) is not np.ndarray
                or y_bounds.shape != (n,)
                or not (y_bounds.dtype is f64 or y_bounds.dtype == f64)
            ):
                return None
            if not fresh:
                y_bounds = y_bounds.copy()
        if not (
            (iterations is None or (type(iterations) is int and iterations >= 0))
            and type(message) is str
            and (setup_time is None or _is_duration(setup_time))
            and (solve_time is None or _is_duration(solve_time))
        ):
            return None
        if extras is None:
            extras = {}
        elif type(extras) is not dict:
            return None
        elif not fresh:
            extras = extras.copy()
        # Positional (half the cost of keywords here): x, y, y_bounds, status, iterations,
        # setup_time, solve_time, objective, backend, message, wall_time, extras, qp.
        return QPSolution(
            x if fresh else x.copy(),
            y,
            y_bounds,
            status,
            iterations,
            setup if setup_time is None else setup_time,
            solve if solve_time is None else solve_time,
            objective,
            self.name,
            message,
            time.perf_counter() - t0,
            extras,
            qp,
        )

    def _convert_checked(self, qp: QP, raw: Any, setup: float, solve: float, t0: float) -> QPSolution:
        """Any answer, every field checked; what is malformed is explained in the message."""
        if not isinstance(raw, RawResult):
            return QPSolution(
                status=Status.SOLVER_ERROR,
                setup_time=setup,
                solve_time=solve,
                backend=self.name,
                message=f"malformed solver answer: _solve returned {type(raw).__name__}, not a RawResult",
                wall_time=time.perf_counter() - t0,
                qp=qp,
            )
        problems: list[str] = []
        status, problem = self._status_of(raw.code)
        if problem:
            problems.append(problem)
        usable = status.is_usable
        x, problem, failure = _result_vector(raw.x, qp.n, "x", strict=usable)
        if problem:
            problems.append(problem)
            if usable:
                status = failure
        if x is None and status.is_usable:
            status = Status.SOLVER_ERROR
            problems.append("the solver reported success but returned no x")
        y, problem, _ = _result_vector(raw.y, qp.m, "y", strict=usable, finite=False)
        if problem:
            problems.append(problem)
        y_bounds = None
        if qp.has_bounds:
            y_bounds, problem, _ = _result_vector(raw.y_bounds, qp.n, "y_bounds", strict=usable, finite=False)
            if problem:
                problems.append(problem)
        iterations, problem = _count(raw.iterations)
        if problem:
            problems.append(problem)
            if status.is_usable:
                status = Status.SOLVER_ERROR
        setup_time, problem = _duration(raw.setup_time, setup, "setup_time")
        if problem:
            problems.append(problem)
        solve_time, problem = _duration(raw.solve_time, solve, "solve_time")
        if problem:
            problems.append(problem)
        extras: dict[str, Any] = {}
        if isinstance(raw.extras, (dict, Mapping)):
            extras = dict(raw.extras)
        elif raw.extras is not None:
            problems.append(f"extras of type {type(raw.extras).__name__} ignored (not a mapping)")
        # x is finite and so is the QP's data: only an overflow could warn here.
        objective = None if x is None else float(0.5 * x @ (qp.P @ x) + qp.q @ x)
        message = raw.message if isinstance(raw.message, str) else str(raw.message)
        if problems:
            note = "; ".join(problems)
            message = f"{message} [{note}]" if message else note
        return QPSolution(
            x=x,
            y=y,
            y_bounds=y_bounds,
            status=status,
            iterations=iterations,
            setup_time=setup_time,
            solve_time=solve_time,
            objective=objective,
            backend=self.name,
            message=message,
            wall_time=time.perf_counter() - t0,
            extras=extras,
            qp=qp,
        )

    def _status_of(self, code: Any) -> tuple[Status, str | None]:
        """Look ``code`` up in :attr:`~solvers.BackendBase.status_map` (and say what is wrong when it is not there)."""
        table = self.status_map
        key_types = _key_types(table)
        if type(code) in key_types:  # the common case: exact type of the keys
            status = table.get(code)
            if status is not None:
                return status, None
        elif key_types and not any(_is_instance_of_key_type(code, t) for t in key_types):
            keyed_by = ", ".join(sorted(t.__name__ for t in key_types))
            return Status.SOLVER_ERROR, (
                f"status code {code!r} has the unexpected type {type(code).__name__} "
                f"(the status table of backend {self.name!r} is keyed by {keyed_by})"
            )
        try:
            status = table.get(code)
        except TypeError:  # unhashable
            return Status.SOLVER_ERROR, f"status code {code!r} of type {type(code).__name__} is not hashable"
        if status is None:
            return Status.UNKNOWN, f"status code {code!r} is not in the status table of backend {self.name!r}"
        return status, None


# ---------------------------------------------------------------- helpers
_FLOAT = np.dtype(float)

#: id(status table) -> (table, types of its keys); the table is kept so that its id stays unique.
_KEY_TYPES: dict[int, tuple[Mapping[Any, Status], frozenset[type]]] = {}


def _usable_codes(table: Mapping[Any, Status]) -> tuple[Mapping[Any, Status], frozenset[type], dict[Any, Status]]:
    """``table``, the types of its keys and its codes of a usable answer (OPTIMAL, OPTIMAL_INACCURATE)."""
    usable: dict[Any, Status] = {
        code: status for code, status in table.items() if status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)
    }
    return table, _key_types(table), usable


def _key_types(table: Mapping[Any, Status]) -> frozenset[type]:
    entry = _KEY_TYPES.get(id(table))
    if entry is None or entry[0] is not table:
        entry = (table, frozenset(type(key) for key in table))
        _KEY_TYPES[id(table)] = entry
    return entry[1]


def _is_instance_of_key_type(code: Any, key_type: type) -> bool:
    if isinstance(code, (bool, np.bool_)):
        return issubclass(key_type, (bool, np.bool_))
    if issubclass(key_type, int) and not issubclass(key_type, bool):
        return isinstance(code, (int, np.integer))
    return isinstance(code, key_type)


def _is_duration(value: Any) -> bool:
    """A reported duration that :func:`_duration` accepts as it is (a plain ``float``)."""
    return type(value) is float and value >= 0 and math.isfinite(value)


def _result_vector(
    value: Any, size: int, name: str, *, strict: bool, finite: bool = True
) -> tuple[np.ndarray | None, str | None, Status]:
    """A solver's vector as a float array of shape ``(size,)``, or ``None`` and what is wrong.

    Returns ``(array, None, _)`` on success, ``(None, None, _)`` for a missing
    vector, and ``(None, problem, status)`` otherwise, where ``status`` is
    :attr:`Status.NUMERICAL_ERROR` for non-finite (checked only with
    ``finite``) or complex values and :attr:`Status.SOLVER_ERROR` for
    anything else. A complex array whose imaginary part is exactly zero is
    accepted as its real part. Non-finite values are reported only when
    ``strict`` (the solver claimed success): solvers commonly return NaN
    points with a failure status.
    """
    if value is None:
        return None, None, Status.SOLVER_ERROR
    if type(value) is np.ndarray and value.dtype == _FLOAT and value.shape == (size,):  # the usual case
        if not finite or np.isfinite(value).all():
            return value.copy(), None, Status.OPTIMAL
        return None, (f"{name} is not finite" if strict else None), Status.NUMERICAL_ERROR
    try:
        arr = np.asarray(value)
        if arr.dtype.kind == "O":  # e.g. a list of NumPy scalars: let NumPy infer the type
            arr = np.array(arr.tolist())
    except Exception as exc:
        return None, f"{name} could not be read as an array ({type(exc).__name__}: {exc})", Status.SOLVER_ERROR
    if arr.shape != (size,):
        return None, f"{name} has shape {arr.shape}, expected ({size},)", Status.SOLVER_ERROR
    if arr.dtype.kind == "c":
        imag = np.abs(arr.imag)
        if np.any(imag != 0):  # NaN counts as nonzero
            return None, f"{name} is complex (max |imag| = {np.nanmax(imag):.3g})", Status.NUMERICAL_ERROR
        arr = arr.real
    if arr.dtype.kind not in "biuf":
        return None, f"{name} has dtype {arr.dtype}, not real numbers", Status.SOLVER_ERROR
    out = np.array(arr, dtype=float)
    if finite and not np.isfinite(out).all():
        return None, (f"{name} is not finite" if strict else None), Status.NUMERICAL_ERROR
    return out, None, Status.OPTIMAL


def _count(value: Any) -> tuple[int | None, str | None]:
    """An iteration count as an int (``None`` stays ``None``), or what is wrong with it."""
    if value is None:
        return None, None
    if is_integer(value) and value >= 0:
        return int(value), None
    if is_real(value) and math.isfinite(value) and value >= 0 and float(value).is_integer():
        return int(value), None
    return None, f"iterations {value!r} is not a non-negative integer"


def _duration(value: Any, measured: float, name: str) -> tuple[float, str | None]:
    """A reported duration in seconds, or the measured one (and why) when unusable."""
    if value is None:
        return measured, None
    if is_real(value) and math.isfinite(value) and value >= 0:
        return float(value), None
    return measured, f"{name} {value!r} ignored"
