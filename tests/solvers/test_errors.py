"""Every exception raised on purpose by :mod:`solvers` derives from :class:`SolverError`."""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import pathlib
import typing
import warnings

import numpy as np
import pytest

import solvers
from solvers import (
    QP,
    BackendBase,
    InvalidArgumentError,
    InvalidOptionError,
    NativeSolverError,
    QPSolution,
    SolverError,
    get_backend,
    register,
    solve_qp,
    unregister,
)

from .qp_cases import first_installed

SOURCES = sorted(pathlib.Path(solvers.__file__).parent.glob("*.py"))
SMALL_QP = QP(2 * np.eye(2), np.array([2.0, -4.0]))


class _NoSolve:
    name = "no-solve"


class _Echo:
    name = "echo"

    def solve(self, qp, warm_start=None):
        return QPSolution(x=np.zeros(qp.n), backend=self.name)


def _raised_classes(path: pathlib.Path) -> list[tuple[int, str, object]]:
    """``(line, source, exception class or factory)`` of every ``raise X(...)`` in a module."""
    module = importlib.import_module(f"solvers.{path.stem}" if path.stem != "__init__" else "solvers")
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Raise) or node.exc is None:
            continue
        call = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
        if isinstance(call, ast.Name):
            target = getattr(module, call.id, getattr(builtins, call.id, None))
        elif isinstance(call, ast.Attribute):  # self._invalid(...)
            target = getattr(BackendBase, call.attr, None)
        else:
            target = None
        found.append((node.lineno, ast.unparse(node.exc), target))
    return found


def _error_class(target: object) -> object:
    """The exception class that ``raise target(...)`` raises (classes, or helpers by return annotation)."""
    if isinstance(target, type):
        return target
    if callable(target):
        return typing.get_type_hints(target, vars(inspect.getmodule(target))).get("return")
    return None


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_every_raise_in_solvers_is_a_solver_error(path: pathlib.Path) -> None:
    for line, source, target in _raised_classes(path):
        cls = _error_class(target)
        assert isinstance(cls, type) and issubclass(cls, SolverError), f"{path.name}:{line}: raise {source}"


STATUS_WORDS = ("status", "message", "code", ".name")


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_no_assert_and_no_string_matching_of_statuses(path: pathlib.Path) -> None:
    """Checks must survive ``python -O``; statuses go through tables, not string tests."""
    for node in ast.walk(ast.parse(path.read_text())):
        assert not isinstance(node, ast.Assert), f"{path.name}:{node.lineno}: assert"
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            strings = [s for s in sides if isinstance(s, ast.Constant) and isinstance(s.value, str)]
            others = " ".join(ast.unparse(s) for s in sides if s not in strings)
            if strings and any(word in others for word in STATUS_WORDS):
                pytest.fail(f"{path.name}:{node.lineno}: status compared with a string: {ast.unparse(node)}")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr in ("startswith", "endswith", "find", "count", "index"):
                subject = ast.unparse(node.func.value)
                if any(word in subject for word in STATUS_WORDS):
                    pytest.fail(f"{path.name}:{node.lineno}: string search on a status: {ast.unparse(node)}")


def test_exception_classes() -> None:
    for cls in (InvalidArgumentError, InvalidOptionError, NativeSolverError):
        assert issubclass(cls, SolverError) and cls.__name__ in solvers.__all__
    assert issubclass(InvalidArgumentError, TypeError) and issubclass(InvalidArgumentError, ValueError)
    assert issubclass(InvalidOptionError, ValueError)
    assert issubclass(NativeSolverError, RuntimeError)
    error = InvalidOptionError("bad", option="rho", backend="osqp", valid=["a", "b"])
    assert (str(error), error.option, error.backend, error.valid) == ("bad", "rho", "osqp", ("a", "b"))


def test_bad_solve_arguments_are_invalid_argument_errors() -> None:
    backend = get_backend(first_installed())
    with pytest.raises(InvalidArgumentError, match=r"qp must be a solvers\.QP, got dict") as info:
        backend.solve({"P": np.eye(2)})  # type: ignore[arg-type]
    assert isinstance(info.value, TypeError)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: complex values are refused, not truncated
        for bad, match in [
            (np.zeros(3), r"warm_start must have shape \(2,\), got \(3,\)"),
            (np.array([1.0, np.inf]), "warm_start must be finite"),
            (np.array([1 + 1j, 0]), "warm_start must hold real numbers, got dtype complex128"),
            (["a", "b"], "warm_start must hold real numbers, got dtype <U1"),
            ([[1.0], [2.0, 3.0]], "warm_start must be an array of real numbers"),
        ]:
            with pytest.raises(InvalidArgumentError, match=match) as info:
                backend.solve(SMALL_QP, warm_start=bad)
            assert isinstance(info.value, ValueError)


def test_bad_points_given_to_qp_methods() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidArgumentError, match="z must hold real numbers, got dtype complex128"):
            SMALL_QP.objective(np.array([1j, 0.0]))
        with pytest.raises(InvalidArgumentError, match=r"y must have shape \(0,\), got \(1,\)"):
            SMALL_QP.dual_residual(np.zeros(2), np.zeros(1))


@pytest.mark.usefixtures("clean_registry")
@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((42,), {}, r"register\(\): backend must be an object with a solve.*got 42 of type int"),
        ((object(),), {}, r"register\(\): backend must be an object with a solve.*of type object"),
        ((_NoSolve,), {}, r"register\(\): the class backend=_NoSolve has no solve\(qp\) method"),
        ((_NoSolve(),), {}, r"backend must be an object with a solve"),
        ((lambda: None,), {}, r"pass name=\.\.\. or give the backend .*has name=None"),
        ((_Echo(),), {"name": ""}, r"register\(\): name must be a non-empty string, got ''"),
        ((_Echo(),), {"name": 5}, r"register\(\): name must be a non-empty string, got 5"),
        ((_Echo(),), {"replace": "yes"}, r"register\(\): replace must be a bool, got 'yes'"),
    ],
)
def test_register_rejects_bad_input(args, kwargs, match) -> None:
    with pytest.raises(InvalidArgumentError, match=match) as info:
        register(*args, **kwargs)
    assert isinstance(info.value, TypeError)


@pytest.mark.usefixtures("clean_registry")
def test_registry_functions_reject_bad_names_and_factories() -> None:
    for call in (lambda: get_backend(42), lambda: get_backend(["osqp"]), lambda: unregister(3.5)):
        with pytest.raises(InvalidArgumentError, match="a backend name must be a string, got"):
            call()
    register(lambda **options: 42, name="broken-factory")
    with pytest.raises(InvalidArgumentError, match="the factory registered as 'broken-factory' returned 42"):
        get_backend("broken-factory")
    register(_Echo())
    with pytest.raises(InvalidArgumentError, match="cannot be applied to it") as info:
        get_backend("echo", eps_abs=1e-3)
    assert isinstance(info.value, TypeError)


def test_solve_qp_rejects_a_non_backend() -> None:
    with pytest.raises(InvalidArgumentError, match="backend must be a backend name or an object with a solve method"):
        solve_qp(SMALL_QP, 42)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="options can only be given together with a backend name"):
        solve_qp(SMALL_QP, _Echo(), eps_abs=1e-6)  # type: ignore[arg-type]
