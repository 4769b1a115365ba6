"""``lmpc_cvx.testing``: the checks of (12d) and (12e) for users' tests, and the pytest plugin."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from lmpc_cvx import LMPC, Backstepping, SimulationResult, run_scenario
from lmpc_cvx.control.certify import CONTRACTION_RTOL
from lmpc_cvx.scenarios import scenario
from lmpc_cvx.testing import (
    ConstraintViolation,
    assert_contraction,
    assert_thrust_within_box,
    box_margins,
    constraint_report,
    contraction_margins,
)
from lmpc_cvx.testing.plugin import backends
from solvers import available_backends

pytest_plugins = ["pytester"]

SC = scenario("paper-case1-disturbed")


@cache
def run() -> SimulationResult:
    return run_scenario(SC, LMPC(SC.model, SC.trajectory, backend="clarabel"), steps=40)


def test_a_certified_run_passes_and_its_margins_are_the_records() -> None:
    result = run()
    assert_thrust_within_box(result, SC.model)
    assert_contraction(result, SC.model, SC.trajectory)
    margins = contraction_margins(result, SC.model, SC.trajectory)
    recorded = np.array([r.solver.contraction_margin for r in result.records])
    # the NumPy law and the controller's compiled one agree to rounding (the margins are relative)
    np.testing.assert_allclose(margins, recorded, rtol=0.0, atol=1e-12)
    report = constraint_report(result, SC.model, SC.trajectory)
    assert report.failures() == {"box": 0, "contraction": 0}
    assert len(report.rows()) == 40 and report.rows()[3]["step"] == 3
    assert report.table(every=10).count("\n") == 4  # the header and steps 0, 10, 20, 30


def _with_thrust(result: SimulationResult, k: int, thrust: np.ndarray) -> SimulationResult:
    changed = result.thrust.copy()
    changed[k] = thrust
    return dataclasses.replace(result, thrust=changed)


def test_a_thrust_outside_the_box_names_the_step_time_and_margin() -> None:
    result = _with_thrust(run(), 7, np.array([510.0, 0.0, 0.0, 0.0]))  # u_max = 500 N
    assert box_margins(result, SC.model)[7] == pytest.approx(10.0 / 500.0)
    with pytest.raises(
        ConstraintViolation, match=r"thrust box \(12d\) fails at step 7 \(t = 0.7 s\): margin 0.02 > 0"
    ) as err:
        assert_thrust_within_box(result, SC.model)
    assert (err.value.step, err.value.t) == (7, pytest.approx(0.7))
    assert_thrust_within_box(result, SC.model, box=600.0)  # the controller's own box, wider


def test_a_thrust_that_does_not_contract_is_found() -> None:
    """At step 12 the thrust replaced by the vertex that raises dV2/dt most: (12e) fails there alone."""
    base = run()
    law = Backstepping(SC.model, SC.trajectory)
    _, g = law.auxiliary(base.x[12], base.t[12])
    result = _with_thrust(base, 12, 500.0 * np.sign(g))
    with pytest.raises(
        ConstraintViolation, match=r"\(12e\) fails at step 12 \(t = 1.2 s\).* \(1 failing step in all\)"
    ):
        assert_contraction(result, SC.model, SC.trajectory)
    assert contraction_margins(result, SC.model, SC.trajectory)[12] > 0.1
    assert constraint_report(result, SC.model, SC.trajectory).failures()["contraction"] == 1
    assert_contraction(result, SC.model, SC.trajectory, rtol=2.0)  # |g u - g h_sat| <= 2 sum |g_i| reach_i


def test_bad_arguments_are_named() -> None:
    with pytest.raises(Exception, match="result must be a SimulationResult, got dict"):
        assert_thrust_within_box({}, SC.model)
    with pytest.raises(Exception, match=r"auxiliary must be one of \('saturated', 'unsaturated'\), got 'h'"):
        contraction_margins(run(), SC.model, SC.trajectory, auxiliary="h")
    assert CONTRACTION_RTOL == 1e-9


def test_the_plugin_runs_a_test_once_per_backend(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        """
        def test_backend(lmpc_backend):
            assert isinstance(lmpc_backend, str)
        """
    )
    installed = available_backends()
    result = pytester.runpytest_inprocess("--lmpc-backends=all", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=len(installed))
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)  # the default, osqp
    result = pytester.runpytest_inprocess("--lmpc-backends=daqp,gurobi", "-p", "no:cacheprovider")
    assert result.ret != 0
    result.stderr.fnmatch_lines(["*--lmpc-backends: unknown backend gurobi; known: *"])


def test_a_backend_that_is_not_installed_is_skipped_with_its_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import solvers.registry

    monkeypatch.setattr(solvers.registry, "available_backends", lambda: ["clarabel"])
    params = backends("clarabel,highs")
    assert [p.values[0] for p in params] == ["clarabel", "highs"]
    assert not params[0].marks
    assert params[1].marks[0].kwargs["reason"] == "highs is not installed (pip install 'lmpc-cvx[highs]')"
