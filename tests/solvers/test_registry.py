"""Tests of :mod:`solvers.registry` and of :func:`solvers.solve_qp`."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys

import numpy as np
import pytest

import solvers
from solvers import (
    QP,
    BackendExistsError,
    BackendNotInstalledError,
    QPSolution,
    SolverError,
    Status,
    UnknownBackendError,
    all_backends,
    available_backends,
    backend_versions,
    get_backend,
    register,
    registry,
    solve_qp,
    unregister,
)
from solvers.cvxpy_ import CvxpyPIQPBackend
from solvers.osqp_ import OSQPBackend

from .qp_cases import first_installed

BUILTINS = [
    "daqp",
    "piqp",
    "osqp",
    "proxqp",
    "clarabel",
    "highs",
    "hpipm",
    "cvxpy-daqp",
    "cvxpy-piqp",
    "cvxpy-clarabel",
    "cvxpy-osqp",
]
SMALL_QP = QP(2 * np.eye(2), np.array([2.0, -4.0]), np.array([[1.0, 1.0]]), [-np.inf], [0.5])

pytestmark = pytest.mark.usefixtures("clean_registry")


class EchoBackend:
    """A user backend: the unconstrained minimizer, no solver package."""

    name = "echo"

    def __init__(self, **options) -> None:
        self.options = options

    def solve(self, qp: QP, warm_start=None) -> QPSolution:
        x = np.linalg.solve(qp.P_dense(), -qp.q)
        return QPSolution(x=x, status=Status.OPTIMAL, backend=self.name, objective=qp.objective(x))


def test_all_backends_lists_every_builtin_in_preference_order() -> None:
    assert all_backends() == BUILTINS


def test_available_backends_are_installed_builtins_in_order() -> None:
    names = available_backends()
    assert names == [n for n in BUILTINS if registry.backend_class(n).is_installed()]
    for name in names:
        assert registry.backend_class(name).version() is not None


def test_listing_backends_imports_no_solver_package() -> None:
    code = (
        "import sys, solvers; solvers.available_backends(); solvers.all_backends(); "
        "heavy = ('osqp', 'clarabel', 'piqp', 'daqp', 'proxsuite', 'highspy', 'cvxpy'); "
        "print(','.join(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_get_backend_returns_a_new_configured_instance() -> None:
    name = first_installed()
    a, b = get_backend(name, eps_abs=1e-6, max_iter=77), get_backend(name)
    assert a is not b and a.name == name
    assert (a.eps_abs, a.max_iter) == (1e-6, 77)
    assert get_backend(name).solve(SMALL_QP).status is Status.OPTIMAL


def test_unknown_backend_lists_the_known_names() -> None:
    with pytest.raises(UnknownBackendError) as info:
        get_backend("gurobi")
    message = str(info.value)
    assert message.startswith("unknown backend 'gurobi'; known backends: ")
    for name in BUILTINS:
        assert repr(name) in message
    assert isinstance(info.value, ValueError) and isinstance(info.value, SolverError)


def test_not_installed_backend_names_the_pip_extra(monkeypatch) -> None:
    monkeypatch.setattr(OSQPBackend, "package", "lmpc_cvx_no_such_module")
    with pytest.raises(BackendNotInstalledError) as info:
        get_backend("osqp")
    assert str(info.value) == (
        "backend 'osqp' needs the package 'lmpc_cvx_no_such_module': pip install \"lmpc-cvx[osqp]\""
    )
    assert isinstance(info.value, ImportError) and isinstance(info.value, SolverError)
    assert "osqp" not in available_backends()
    assert backend_versions()["osqp"] is None
    with pytest.raises(BackendNotInstalledError):
        OSQPBackend()  # direct construction checks too


def test_not_installed_solver_of_a_cvxpy_backend_names_its_extra(monkeypatch) -> None:
    monkeypatch.setattr(CvxpyPIQPBackend, "extra_requirements", (("lmpc_cvx_no_piqp", "piqp"),))
    with pytest.raises(BackendNotInstalledError, match=r'pip install "lmpc-cvx\[piqp\]"$'):
        get_backend("cvxpy-piqp")


@pytest.mark.parametrize(
    "backend, package, extra",
    [
        ("osqp", "osqp", "osqp"),
        ("proxqp", "proxsuite", "proxqp"),
        ("highs", "highspy", "highs"),
        ("hpipm", "casadi", "hpipm"),
        ("cvxpy-osqp", "cvxpy", "cvxpy"),
    ],
)
def test_requirements_of_builtins(backend: str, package: str, extra: str) -> None:
    cls = registry.backend_class(backend)
    assert (cls.package, cls.extra) == (package, extra)
    message = str(BackendNotInstalledError(backend, package, extra))
    assert message == f"backend '{backend}' needs the package '{package}': pip install \"lmpc-cvx[{extra}]\""


def test_register_an_object() -> None:
    echo = EchoBackend()
    assert register(echo) == "echo"
    assert get_backend("echo") is echo
    assert available_backends()[-1] == "echo" and all_backends()[-1] == "echo"
    assert solve_qp(SMALL_QP, "echo").x.tolist() == [-1.0, 2.0]
    with pytest.raises(TypeError, match="cannot be applied"):
        get_backend("echo", eps_abs=1e-3)


def test_register_a_factory_passes_the_options() -> None:
    register(EchoBackend, name="echo-factory")
    a, b = get_backend("echo-factory", eps_abs=1e-3), get_backend("echo-factory")
    assert a is not b and a.options == {"eps_abs": 1e-3}
    register(lambda **options: EchoBackend(tag="lambda", **options), name="echo-lambda")
    assert get_backend("echo-lambda").options == {"tag": "lambda"}


def test_duplicate_registration_needs_replace() -> None:
    register(EchoBackend())
    with pytest.raises(BackendExistsError, match="a backend named 'echo' already exists; pass replace=True"):
        register(EchoBackend())
    with pytest.raises(BackendExistsError):
        register(EchoBackend(), name="osqp")
    replacement = EchoBackend()
    register(replacement, replace=True)
    assert get_backend("echo") is replacement


def test_replacing_a_builtin_and_unregistering_restores_it() -> None:
    replacement = EchoBackend()
    register(replacement, name="clarabel", replace=True)
    assert get_backend("clarabel") is replacement
    assert "clarabel" in available_backends()
    assert all_backends() == BUILTINS
    unregister("clarabel")
    assert get_backend("clarabel") is not replacement
    with pytest.raises(UnknownBackendError):
        unregister("clarabel")


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((42,), {}, "backend must be an object with a solve"),
        ((lambda: None,), {}, "pass name=... or give the backend"),
        ((EchoBackend(),), {"name": ""}, "name must be a non-empty string, got ''"),
    ],
)
def test_register_rejects_bad_input(args, kwargs, match) -> None:
    with pytest.raises(TypeError, match=match):
        register(*args, **kwargs)


def test_backend_versions() -> None:
    versions = backend_versions()
    assert list(versions) == BUILTINS
    for name, version in versions.items():
        cls = registry.backend_class(name)
        if not cls.is_installed():
            assert version is None
        elif name.startswith("cvxpy-"):
            assert version.startswith(f"cvxpy {importlib.metadata.version('cvxpy')}, ")
        else:
            assert version == importlib.metadata.version(cls.package)


def test_solve_qp_with_a_name_or_an_instance() -> None:
    name = first_installed()
    sol = solve_qp(SMALL_QP, name, eps_abs=1e-9)
    assert sol.status is Status.OPTIMAL and sol.backend == name
    np.testing.assert_allclose(sol.x, [-1.25, 1.75], atol=1e-7)
    backend = get_backend(name)
    assert solve_qp(SMALL_QP, backend).status is Status.OPTIMAL
    with pytest.raises(TypeError, match="options can only be given together with a backend name"):
        solve_qp(SMALL_QP, backend, eps_abs=1e-6)


def test_default_backend_of_solve_qp_is_osqp() -> None:
    if not registry.backend_class("osqp").is_installed():
        pytest.skip("osqp not installed")
    assert solve_qp(SMALL_QP).backend == "osqp"


def test_public_names() -> None:
    for name in solvers.__all__:
        assert hasattr(solvers, name), name
