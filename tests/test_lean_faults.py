"""Faults of the answers of the in-place route (``resolve``) and of a backend's own ``solve``.

Every native backend, on both forms, subclassed as a user would: an answer of ``resolve`` that
raises or is malformed is the documented fallback (docs/certification.md's table), never an
exception of the run nor an unchecked thrust; a subclass's ``solve`` is what every step runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from lmpc_cvx import LMPC, run_scenario, scenario
from solvers import registry
from solvers.backend import LeanAnswer
from solvers.qp import Status

STEPS = 6
NATIVE = [
    name
    for name in ("daqp", "osqp", "clarabel", "piqp", "proxqp", "highs")
    if registry.backend_class(name).is_installed()
]
FORMS = ("condensed", "sparse")
#: every native backend in each form it takes (DAQP and ProxQP are dense only)
PAIRS = [(name, form) for name in NATIVE for form in FORMS if form == "condensed" or name not in ("daqp", "proxqp")]


def _spoiled(x: np.ndarray, kind: str) -> Any:
    """The lean answer ``kind`` makes of a good ``x`` (or the exception it raises)."""
    if kind == "raises":
        raise RuntimeError("native crash")
    if kind == "none":
        return LeanAnswer(None, Status.OPTIMAL, 3, "solved")  # type: ignore[arg-type]
    if kind == "half":
        return LeanAnswer(x[: x.shape[0] // 2].copy(), Status.OPTIMAL, 3, "solved")
    if kind == "empty":
        return LeanAnswer(np.zeros(0), Status.OPTIMAL, 3, "solved")
    if kind == "nan":
        return LeanAnswer(np.full_like(x, np.nan), Status.OPTIMAL, 3, "solved")
    if kind == "integer":
        return LeanAnswer(np.zeros(x.shape[0], dtype=np.int64), Status.OPTIMAL, 3, "solved")
    if kind == "infeasible":
        return LeanAnswer(x, Status.PRIMAL_INFEASIBLE, 3, "primal infeasible")
    raise AssertionError(kind)


#: each fault's fallback reason, as docs/certification.md's table gives it
REASONS = {
    "raises": "solver-error",
    "none": "non-finite",
    "half": "wrong-size",
    "empty": "wrong-size",
    "nan": "non-finite",
    "integer": "malformed",
    "infeasible": "infeasible",
}


def _spoiling(name: str, kind: str) -> Any:
    """A subclass of backend ``name`` whose ``resolve`` spoils every answer as ``kind`` says."""
    base: Any = registry.backend_class(name)

    class Spoiling(base):  # type: ignore[misc, valid-type]
        def resolve(self, qp: Any, warm_start: Any = None) -> Any:
            answer = super().resolve(qp, warm_start)
            return _spoiled(np.asarray(answer.x, dtype=float), kind)

    return Spoiling()


@pytest.mark.parametrize(("name", "form"), PAIRS)
@pytest.mark.parametrize("kind", list(REASONS))
def test_a_spoiled_lean_answer_is_its_documented_fallback(name: str, form: str, kind: str) -> None:
    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend=_spoiling(name, kind), form=form)
    run = run_scenario(sc, ctrl, steps=STEPS)  # completes: no fault stops the run
    later = run.records[1:]  # the first step solves through solve (it sets the solver up)
    assert [r.fallback_reason for r in later] == [REASONS[kind]] * (STEPS - 1)
    assert all(r.status == "fallback" for r in later)
    box = ctrl.box
    assert np.all(run.thrust >= box.lower) and np.all(run.thrust <= box.upper)
    assert all(r.solver.contraction_satisfied for r in run.records)


@pytest.mark.parametrize(("name", "form"), PAIRS)
def test_a_subclass_solve_runs_on_every_step(name: str, form: str) -> None:
    """A backend is anything with ``solve``: an override is never passed by for ``resolve`` or DAQP's compiled step."""
    base: Any = registry.backend_class(name)

    class Counting(base):  # type: ignore[misc, valid-type]
        calls = 0

        def solve(self, qp: Any, warm_start: Any = None, **options: Any) -> Any:
            Counting.calls += 1
            return super().solve(qp, warm_start=warm_start, **options)

    sc = scenario("paper-case1-disturbed")
    run = run_scenario(sc, LMPC(sc.model, sc.trajectory, backend=Counting(), form=form), steps=STEPS)
    assert Counting.calls == STEPS
    assert all(r.status == "ok" for r in run.records)
