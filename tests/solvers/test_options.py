"""Backend options and native settings are checked when a backend is created."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from solvers import InvalidOptionError, SolverError, Status, get_backend, registry

from .qp_cases import EXPECT, backend_params, random_qp

BACKENDS = backend_params()

# Names that each backend's native solver documents and that must therefore be
# listed by option_names() (read from the solver, not from a copy in solvers/).
KNOWN_NAMES = {
    "osqp": {"rho", "sigma", "polishing", "adaptive_rho", "check_termination", "solver_type"},
    "clarabel": {"direct_solve_method", "tol_ktratio", "equilibrate_enable", "static_regularization_constant"},
    "piqp": {"kkt_solver", "reg_lower_limit", "preconditioner_iter", "compute_timings"},
    "daqp": {"eps_prox", "dual_tol", "cycle_tol", "time_limit"},
    "proxqp": {"initial_guess", "mu_min_eq", "compute_preconditioner", "check_duality_gap"},
    "highs": {"presolve", "qp_regularization_value", "qp_iteration_limit", "solver"},
    "hpipm": {"mode", "iter_max", "tol_stat", "mu0", "reg_prim", "warm_start"},
    "cvxpy-osqp": {"rho", "polishing", "adaptive_rho"},
    "cvxpy-clarabel": {"direct_solve_method", "tol_ktratio"},
    "cvxpy-piqp": {"kkt_solver", "reg_lower_limit"},
    "cvxpy-daqp": {"eps_prox", "dual_tol", "cycle_tol"},
}

# (backend, settings, regex of the message): values that the native solver (or
# the range of the option they stand for) rejects. Each was accepted at
# construction before, and then made every solve fail or misbehave.
INVALID_VALUES = [
    ("osqp", {"max_iter": -5}, r"'max_iter' of backend 'osqp' must be a positive integer, got -5"),
    ("osqp", {"max_iter": "x"}, r"'max_iter' .* must be a positive integer, got 'x'"),
    ("osqp", {"rho": -1.0}, r"OSQP refused them \(.*rho must be positive"),
    ("osqp", {"alpha": "big"}, r"setting 'alpha' .*wrong type: the native setting is of type float"),
    ("osqp", {"solver_type": "foo"}, r"setting 'solver_type' .* must be 'direct' or 'indirect', got 'foo'"),
    ("osqp", {"sigma": float("nan")}, r"setting 'sigma' of backend 'osqp' must not be NaN"),
    ("clarabel", {"max_iter": -5}, r"must be a positive integer, got -5"),
    ("clarabel", {"tol_feas": "1e-3"}, r"'tol_feas' .* must be a finite number >= 0, got '1e-3'"),
    ("clarabel", {"direct_solve_method": "foo"}, r"Clarabel refused them .*direct_solve_method"),
    ("clarabel", {"equilibrate_max_iter": -1}, r"setting 'equilibrate_max_iter' .*OverflowError"),
    ("piqp", {"reg_lower_limit": -1.0}, r"PIQP \(DenseSolver\) refused them \(PIQP_INVALID_SETTINGS\)"),
    ("piqp", {"kkt_solver": "foo"}, r"setting 'kkt_solver' .*wrong type: the native setting is of type KKTSolver"),
    ("daqp", {"iter_limit": 2.5}, r"'iter_limit' .* must be a positive integer, got 2.5"),
    ("daqp", {"dual_tol": "x"}, r"setting 'dual_tol' .* must be a real number \(DAQP's default is"),
    ("daqp", {"cycle_tol": 1.5}, r"setting 'cycle_tol' .* must be an integer \(DAQP's default is 10\)"),
    ("daqp", {"time_limit": -1.0}, r"'time_limit' of backend 'daqp' must be a number of seconds >= 0"),
    ("proxqp", {"max_iter": -5}, r"must be a positive integer, got -5"),
    ("proxqp", {"initial_guess": "foo"}, r"'initial_guess' .*wrong type: the native setting is of type InitialGuess"),
    ("highs", {"time_limit": 0}, r"'time_limit' of backend 'highs' must be a positive number of seconds, got 0"),
    ("highs", {"presolve": "sometimes"}, r"HiGHS rejects the value 'sometimes' \(HiGHS documents: type: string"),
    ("highs", {"output_flag": "yes"}, r"HiGHS rejects the value 'yes' \(HiGHS documents: type: bool"),
    ("highs", {"primal_feasibility_tolerance": 1e-20}, r"range: \[1e-10, inf\]"),
    ("cvxpy-osqp", {"rho": -1.0}, r"backend 'cvxpy-osqp': OSQP refused them"),
    ("cvxpy-clarabel", {"direct_solve_method": "foo"}, r"backend 'cvxpy-clarabel': Clarabel refused them"),
    ("cvxpy-piqp", {"reg_lower_limit": -1.0}, r"backend 'cvxpy-piqp': PIQP .*refused them"),
    ("cvxpy-daqp", {"iter_limit": 2.5}, r"must be a positive integer, got 2.5"),
]

# A value that each check kind of BackendBase.option_checks must reject.
BAD_FOR_KIND = {"tolerance": -1.0, "iterations": 0, "seconds": 0.0, "seconds_or_zero": -1.0}


def _installed(name: str) -> None:
    missing = registry.backend_class(name).missing_requirement()
    if missing is not None:
        pytest.skip(f"{name}: package {missing[0]!r} not installed")


@pytest.mark.parametrize("name", BACKENDS)
def test_unknown_setting_raises_at_construction(name: str) -> None:
    with pytest.raises(InvalidOptionError) as info:
        get_backend(name, settings={"no_such_setting_xyz": 1})
    error = info.value
    assert isinstance(error, ValueError) and isinstance(error, SolverError)
    assert (error.option, error.backend) == ("no_such_setting_xyz", name)
    valid = registry.backend_class(name).option_names()
    assert error.valid == valid and len(valid) > 0
    message = str(error)
    assert message.startswith(f"unknown setting 'no_such_setting_xyz' for backend '{name}'; valid settings: ")
    assert message.endswith(", ".join(valid))


def test_unknown_setting_suggests_the_closest_name() -> None:
    _installed("osqp")
    with pytest.raises(InvalidOptionError, match=r"'eps_abs_typo' for backend 'osqp' \(did you mean 'eps_abs'\?\)"):
        get_backend("osqp", settings={"eps_abs_typo": 1})
    # osqp's deprecated aliases are refused, with the current name as hint.
    with pytest.raises(InvalidOptionError, match=r"did you mean 'polishing'"):
        get_backend("osqp", settings={"polish": True})


@pytest.mark.parametrize("name", BACKENDS)
def test_option_names_are_read_from_the_solver(name: str) -> None:
    cls = registry.backend_class(name)
    names = cls.option_names()
    assert isinstance(names, tuple) and list(names) == sorted(set(names))
    assert KNOWN_NAMES[name] <= set(names)
    # Every native name the backend derives from eps_abs, max_iter, ... is a real setting.
    assert set(cls.option_checks) <= set(names)


def test_cvxpy_daqp_lists_only_the_options_cvxpy_forwards() -> None:
    _installed("cvxpy-daqp")
    from cvxpy.reductions.solvers.qp_solvers.daqp_qpif import DAQP

    names = set(registry.backend_class("cvxpy-daqp").option_names())
    assert names == set(DAQP.ALLOWED_SOLVER_OPTS) & set(registry.backend_class("daqp").option_names())
    assert "time_limit" not in names  # CVXPY 1.9 drops it
    with pytest.raises(InvalidOptionError, match="unknown setting 'time_limit' for backend 'cvxpy-daqp'"):
        get_backend("cvxpy-daqp", settings={"time_limit": 1.0})


def test_highs_accepts_advanced_options_that_it_does_not_list() -> None:
    _installed("highs")
    assert "less_infeasible_DSE_check" not in registry.backend_class("highs").option_names()
    get_backend("highs", settings={"less_infeasible_DSE_check": True})  # HiGHS's getOptionType knows it
    with pytest.raises(InvalidOptionError, match="unknown setting 'less_infeasible_dse_check'"):
        get_backend("highs", settings={"less_infeasible_dse_check": True})


@pytest.mark.parametrize(
    "name, settings, match",
    [pytest.param(*case, id=f"{case[0]}-{next(iter(case[1]))}") for case in INVALID_VALUES],
)
def test_invalid_native_values_raise_at_construction(name: str, settings: dict, match: str) -> None:
    _installed(name)
    with pytest.raises(InvalidOptionError, match=match) as info:
        get_backend(name, settings=settings)
    assert info.value.backend == name
    # Rejections are not remembered as accepted: the second attempt fails too.
    with pytest.raises(InvalidOptionError):
        get_backend(name, settings=settings)


@pytest.mark.parametrize("name", BACKENDS)
def test_settings_cannot_bypass_the_checks_of_the_generic_options(name: str) -> None:
    cls = registry.backend_class(name)
    assert cls.option_checks, "every built-in maps eps_abs/max_iter to native names"
    for key, kind in cls.option_checks.items():
        bad = BAD_FOR_KIND[kind]
        with pytest.raises(InvalidOptionError, match=rf"setting '{key}' of backend '{name}' must be") as info:
            get_backend(name, settings={key: bad})
        assert info.value.option == key


@pytest.mark.parametrize("name", BACKENDS)
def test_valid_native_settings_are_applied(name: str) -> None:
    cls = registry.backend_class(name)
    (iteration_setting,) = [key for key, kind in cls.option_checks.items() if kind == "iterations"]
    backend = get_backend(name, settings={iteration_setting: 1})
    assert backend.settings == {iteration_setting: 1}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = backend.solve(random_qp(0))
    assert sol.status is Status.MAX_ITERATIONS, sol.message


@pytest.mark.parametrize(
    "settings, match",
    [
        (42, r"settings must be a mapping of native setting names to values, got int"),
        ([("max_iter", 3)], r"settings must be a mapping"),
        ({1: 2}, r"settings keys must be strings, got 1"),
    ],
)
def test_settings_must_be_a_mapping_with_string_keys(settings, match: str) -> None:
    name = next(n for n in EXPECT if registry.backend_class(n).is_installed())
    with pytest.raises(InvalidOptionError, match=match):
        get_backend(name, settings=settings)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"max_iter": -5}, r"max_iter must be a positive integer, got -5"),
        ({"max_iter": True}, r"max_iter must be a positive integer, got True"),
        ({"eps_abs": -1}, r"eps_abs must be finite and >= 0, got -1"),
        ({"time_limit": 0}, r"time_limit must be a positive number of seconds or None, got 0"),
        ({"time_limit": True}, r"time_limit must be a positive number of seconds or None, got True"),
        ({"time_limit": float("nan")}, r"time_limit must be a positive number"),
        ({"verbose": "no"}, r"verbose must be a bool, got 'no'"),
        ({"eps": 1e-6}, r"unknown option 'eps' for backend '.*'; valid options: eps_abs, eps_rel, max_iter"),
    ],
)
@pytest.mark.parametrize("name", BACKENDS)
def test_invalid_generic_options(name: str, options: dict, match: str) -> None:
    with pytest.raises(InvalidOptionError, match=match) as info:
        get_backend(name, **options)
    assert isinstance(info.value, ValueError)
    assert info.value.option == next(iter(options))


def test_numpy_scalars_are_valid_options() -> None:
    name = next(n for n in EXPECT if registry.backend_class(n).is_installed())
    backend = get_backend(name, eps_abs=np.float64(1e-7), max_iter=np.int64(50), time_limit=np.float32(5.0))
    assert (backend.eps_abs, backend.max_iter, backend.time_limit) == (1e-7, 50, 5.0)
    assert get_backend(name, time_limit=float("inf")).time_limit is None
