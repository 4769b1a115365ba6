"""``form="auto"`` and ``backend=None``: the rule of lmpc_cvx.control.route, per horizon and per backend.

The rule's numbers (the horizons where the sparse form takes over) are measured
(docs/performance.md); these tests hold the controller to the rule as written, check that an
explicit form is honoured, that a dense-only solver refuses the sparse form with an error naming
the argument and the value, that the user-constraint route is unchanged, and that the paper's
N = 5 keeps the condensed DAQP route and Tables I-II's numbers.
"""

from __future__ import annotations

import pytest

import solvers
from lmpc_cvx import LMPC, run_scenario, scenario
from lmpc_cvx.control import route
from lmpc_cvx.errors import BackendUnavailableError, InvalidArgumentError, UnknownNameError
from lmpc_cvx.experiments.targets import TABLES_MSE

INSTALLED = solvers.available_backends()
needs_daqp = pytest.mark.skipif("daqp" not in INSTALLED, reason="daqp not installed (pip install lmpc-cvx[daqp])")
SC = scenario("paper-case1-disturbed")  # the Falcon: 4 thrusters
VESSEL = scenario("supply-vessel-long")  # 6 thrusters
#: the horizons the rule is checked at on the Falcon: the measured ones and each side of both thresholds
HORIZONS = sorted(
    {1, 5, 10, 20, 50, 100, 200}
    | {size // 4 + d for size in route.SPARSE_FROM.values() for d in (-1, 0)}
    | {route.AUTO_SPARSE_FROM // 4 + d for d in (-1, 0)}
)


def _expected_form(backend: str, horizon: int, thrusters: int = 4) -> str:
    sparse = backend in route.SPARSE_BACKENDS and horizon * thrusters >= route.SPARSE_FROM[backend]
    return "sparse" if sparse else "condensed"


def test_the_thresholds_fall_between_measured_horizons() -> None:
    """On the Falcon the sparse form takes over at N = 5 for HPIPM, at N = 20 for the other named
    backends, and the default route at N = 15."""
    assert route.SPARSE_FROM == {"hpipm": 4 * 5, "piqp": 4 * 20, "osqp": 4 * 20, "clarabel": 4 * 20}
    assert route.AUTO_SPARSE_FROM == 4 * 15
    assert "highs" not in route.SPARSE_BACKENDS and not any(route.is_dense_only(b) for b in route.SPARSE_BACKENDS)


@pytest.mark.parametrize("horizon", HORIZONS)
@pytest.mark.parametrize("backend", [b for b in INSTALLED if not b.startswith("cvxpy")])
def test_a_named_backend_gets_the_form_of_the_rule_at_each_horizon(backend: str, horizon: int) -> None:
    ctrl = LMPC(SC.model, SC.trajectory, backend, horizon=horizon)
    assert ctrl.form == _expected_form(backend, horizon) == route.auto_form(horizon, 4, backend)
    assert ctrl.builder.form == ctrl.form and ctrl.backend == backend


def test_the_rule_counts_the_condensed_variables() -> None:
    """The vessel's six thrusters make its QPs larger at the same N: the sparse form from N = 14, not 20
    (from N = 4 for HPIPM, not 5), and the default route from N = 10, not 15."""
    assert VESSEL.model.n_thrusters == 6
    assert route.auto_form(13, 6, "osqp") == "condensed" and route.auto_form(14, 6, "osqp") == "sparse"
    assert route.auto_form(3, 6, "hpipm") == "condensed" and route.auto_form(4, 6, "hpipm") == "sparse"
    assert route.preference(9, 6) == route.SHORT and route.preference(10, 6) == route.LONG  # with none named
    ctrl = LMPC(VESSEL.model, VESSEL.trajectory, "osqp", **{**VESSEL.settings, "horizon": 14})
    assert ctrl.box.n == 6 and ctrl.form == "sparse"


@pytest.mark.parametrize("backend", ["daqp", "proxqp", "highs", "cvxpy-osqp", "my-own"])
def test_the_other_backends_stay_condensed_at_every_horizon(backend: str) -> None:
    assert all(route.auto_form(n, 6, backend) == "condensed" for n in HORIZONS)


@pytest.mark.parametrize("horizon", HORIZONS)
def test_without_a_backend_the_first_installed_of_the_rule(horizon: int) -> None:
    order = route.LONG if 4 * horizon >= route.AUTO_SPARSE_FROM else route.SHORT
    backend = next(b for b in order if b in INSTALLED)
    assert route.auto_backend(horizon, 4) == (backend, _expected_form(backend, horizon))
    ctrl = LMPC(SC.model, SC.trajectory, horizon=horizon)
    assert (ctrl.backend, ctrl.form) == (backend, _expected_form(backend, horizon))


def test_the_rule_skips_backends_that_are_not_installed() -> None:
    assert route.auto_backend(100, 4, ["daqp", "hpipm"]) == ("hpipm", "sparse")
    assert route.auto_backend(100, 4, ["daqp", "piqp"]) == ("piqp", "sparse")
    assert route.auto_backend(100, 4, ["daqp", "highs"]) == ("daqp", "condensed")
    assert route.auto_backend(4, 4, ["osqp", "hpipm"]) == ("hpipm", "condensed")  # below 20 variables
    assert route.auto_backend(5, 4, ["osqp", "hpipm"]) == ("hpipm", "sparse")  # below 60 variables, above 20
    with pytest.raises(BackendUnavailableError, match="no QP backend of the LMPC's rule is installed"):
        route.auto_backend(5, 4, [])


def test_the_rule_lists_known_backends_once() -> None:
    for order in (route.SHORT, route.LONG):
        assert len(set(order)) == len(order) and set(order) <= set(solvers.all_backends())
    assert set(route.SHORT) == set(route.LONG)
    assert route.SHORT[0] == "daqp" and route.LONG[0] == "hpipm"


@needs_daqp
def test_the_paper_horizon_keeps_the_condensed_daqp_route_and_tables_numbers() -> None:
    """N = 5 without a backend: DAQP, condensed, and Table I's MSE to the regression test's 1e-9."""
    ctrl = LMPC(SC.model, SC.trajectory)
    assert (ctrl.backend, ctrl.form, ctrl.horizon) == ("daqp", "condensed", 5)
    result = run_scenario(SC, "lmpc")
    for axis, recorded in zip(("x", "y", "psi"), TABLES_MSE[SC.name][1]):
        assert result.mse[axis] == pytest.approx(recorded, rel=1e-9)


def test_the_tables_numbers_are_the_regression_tests() -> None:
    from tests.test_falcon_regression import RECORDED

    for name, (_, mse) in TABLES_MSE.items():
        assert RECORDED[(name, "lmpc")][0] == mse


@pytest.mark.parametrize(("backend", "form", "horizon"), [("osqp", "condensed", 100), ("osqp", "sparse", 5)])
def test_an_explicit_form_is_honoured(backend: str, form: str, horizon: int) -> None:
    assert _expected_form(backend, horizon) != form  # the rule would choose the other one
    ctrl = LMPC(SC.model, SC.trajectory, backend, form=form, horizon=horizon)
    assert ctrl.form == ctrl.builder.form == form


@pytest.mark.parametrize("form", ["condensed", "sparse"])
def test_an_explicit_form_without_a_backend_gets_a_backend_that_takes_it(form: str) -> None:
    ctrl = LMPC(SC.model, SC.trajectory, form=form)
    assert ctrl.form == form
    assert not (form == "sparse" and route.is_dense_only(ctrl.solver))


@pytest.mark.parametrize("backend", [b for b in ("daqp", "proxqp") if b in INSTALLED])
def test_a_dense_only_backend_refuses_the_sparse_form(backend: str) -> None:
    with pytest.raises(InvalidArgumentError, match=rf"form='sparse' does not fit backend '{backend}'"):
        LMPC(SC.model, SC.trajectory, backend, form="sparse")
    # an object of the same class too
    with pytest.raises(InvalidArgumentError, match=r"form='sparse'"):
        LMPC(SC.model, SC.trajectory, solvers.get_backend(backend), form="sparse")
    assert LMPC(SC.model, SC.trajectory, backend, form="condensed").form == "condensed"


def test_a_bad_form_names_the_argument_and_the_value() -> None:
    with pytest.raises(UnknownNameError, match=r"form must be one of .*'auto'.*got 'dense'"):
        LMPC(SC.model, SC.trajectory, "osqp", form="dense")


def test_form_none_is_auto() -> None:
    assert LMPC(SC.model, SC.trajectory, "osqp", form=None, horizon=100).form == route.auto_form(100, 4, "osqp")


@pytest.mark.skipif("cvxpy-osqp" not in INSTALLED, reason="cvxpy not installed")
def test_user_constraints_keep_their_route() -> None:
    """With constraints: the condensed form through cvxpy under "auto", either form when named."""
    from lmpc_cvx.constraints import thrust_rate

    limit = [thrust_rate(100.0)]
    ctrl = LMPC(SC.model, SC.trajectory, "cvxpy-osqp", constraints=limit, horizon=100)
    assert ctrl.form == "condensed" and ctrl.problem_backend is not None
    sparse = LMPC(SC.model, SC.trajectory, "cvxpy-osqp", constraints=limit, form="sparse")
    assert sparse.form == "sparse" and sparse.problem_backend is not None
    with pytest.raises(InvalidArgumentError, match=r"backend 'osqp' cannot solve problem \(12\) with user constraints"):
        LMPC(SC.model, SC.trajectory, constraints=limit)  # no backend named: the former default, refused as before
