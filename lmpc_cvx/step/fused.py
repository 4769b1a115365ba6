"""A usual step in one compiled call, where the backend gives a compiled caller its arrays.

Two routes, each the pipeline's own prepare and finish kernels around a solver's update and solve
on the backend's own workspace (:mod:`lmpc_cvx.step.compiled`), so that a closed loop is the same,
bit for bit, as the loop of :class:`~lmpc_cvx.step.runner.Runner` takes it:

* :func:`daqp_step`: the condensed form with DAQP (:meth:`solvers.daqp_.DAQPBackend.native_handles`);
* :func:`hpipm_step`: the sparse form with HPIPM's active-set guess
  (:meth:`solvers.hpipm_.HPIPMBackend.guess_handles`). A QP the guess does not answer (inequalities
  to hold, the interior point) is solved on by the backend from what the call loaded
  (:meth:`~solvers.hpipm_handles.GuessHandles.guess_answer`) and checked as any answer.

Each returns ``None`` where nothing was solved: the runner then takes the step its usual way.
"""

from __future__ import annotations

import time
import warnings
from typing import TYPE_CHECKING, Any

from solvers.qp import Status

from .._validation import FloatArray
from ..control.base import StepRecord
from ..control.horizon import Outcome, Plan
from . import compiled

if TYPE_CHECKING:  # pragma: no cover
    from .runner import Runner

__all__ = ["daqp_step", "hpipm_step"]

#: The status and message of an answer of HPIPM's active-set guess (as its ``resolve`` gives them).
_GUESSED = (Status.OPTIMAL.value, "SUCCESS (active-set guess)")


def daqp_step(
    runner: Runner, t: float, x: FloatArray, previous: FloatArray | None, start: float
) -> tuple[FloatArray, StepRecord] | None:
    """The step in one compiled call when the backend gives DAQP's handles; ``None``: take the loop.

    Parameters
    ----------
    runner : Runner
        The controller's runner (its pipeline, backend and records).
    t : float
        The time [s].
    x : ndarray, shape (6,)
        The measured state (finite).
    previous : ndarray, shape (N, n), optional
        The previous step's plan, rolled out a step on for the warm start (shifted in the
        compiled call, as :meth:`~lmpc_cvx.control.lmpc.LMPC._shifted_guess` shifts it); ``None``:
        under ``h_sat``.
    start : float
        :func:`time.perf_counter` at the step's start.

    Returns
    -------
    tuple or None
        The certified thrust and the step's record, or ``None`` (nothing solved).
    """
    c, p = runner.controller, runner.pipeline
    solver, _, native_handles = runner._solver()
    if not native_handles or p.form != "condensed" or not p._clock:
        return None
    on = c.contraction
    native = solver.native_handles(p.structure(on))
    if native is None:
        return None
    settings = p.settings(c.builder.scale, on, c.auxiliary == "saturated")
    route, flag, iterations, code, violation, scale, objective, thrusts, states, thrust = p.daqp_step(
        t, x, previous, settings, native
    )
    if route == compiled.NOT_PACKED:
        _not_packed(flag)
        return None
    if route == compiled.NOT_PREPARED or route == compiled.NOT_UPDATED:
        return None  # nothing solved: the loop takes the step (and meets the same condition)
    t1, t2, t3, t4, _, updated = p.buffers.stamps.tolist()
    phases = {"warm_start": t1 - start, "linearize": t2 - t1, "build": t3 - t2, "solve": t4 - t3, "certify": 0.0}
    if route == compiled.DONE:
        solver.native_solved()
        status, message = solver.native_status(flag)
        if code < 2:  # accepted as the full certification accepts it
            answer = (status, message, iterations, objective)
            return _record(
                runner, t, previous, answer, thrusts, states, (code, violation, scale, thrust), phases, start, t4
            )
        outcome = Outcome(status=status, message=message, iterations=iterations)
        runner._accepted(outcome, thrusts, states, objective)
        outcome.certified = (code, violation, scale, thrust)
    else:  # an unusual answer or a failed update: the answer resolve would give, checked as any
        qp = p.qp(on)
        answer = solver.native_answer(
            qp, native, flag, iterations if route == compiled.UNUSUAL else -1, (t3, updated, t4)
        )
        outcome = runner._answered(answer, qp.n, settings)
    outcome.subproblems = 1
    outcome.warm_started = previous is not None
    return runner._end(t, outcome, phases, start)


def hpipm_step(
    runner: Runner, t: float, x: FloatArray, previous: FloatArray | None, start: float
) -> tuple[FloatArray, StepRecord] | None:
    """The step in one compiled call when the backend gives HPIPM's guess handles; ``None``: take the loop.

    Parameters
    ----------
    runner : Runner
        The controller's runner (its pipeline, backend and records).
    t : float
        The time [s].
    x : ndarray, shape (6,)
        The measured state (finite).
    previous : ndarray, shape (N, n), optional
        The previous step's plan, rolled out a step on for the warm start (shifted in the
        compiled call, as :meth:`~lmpc_cvx.control.lmpc.LMPC._shifted_guess` shifts it); ``None``:
        under ``h_sat``.
    start : float
        :func:`time.perf_counter` at the step's start.

    Returns
    -------
    tuple or None
        The certified thrust and the step's record, or ``None`` (nothing solved).
    """
    c, p = runner.controller, runner.pipeline
    solver, lean, _ = runner._solver()
    handles_of = getattr(solver, "guess_handles", None)
    if not lean or handles_of is None or p.form != "sparse" or not p._clock:
        return None
    on = c.contraction
    structure = p.structure(on)
    handles = None if structure is None else handles_of(structure, p.hessian())
    if handles is None:
        return None
    settings = p.settings(c.builder.scale, on, c.auxiliary == "saturated")
    if not p.hpipm_ready(x, settings, handles):  # compiled in a second process meanwhile
        return None
    route, flag, held, code, violation, scale, objective, thrusts, states, thrust = p.hpipm_step(
        t, x, previous, settings, handles
    )
    if route == compiled.NOT_PACKED:
        _not_packed(flag)
        return None
    if route == compiled.NOT_PREPARED:
        return None  # nothing solved: the loop takes the step (and meets the same condition)
    t1, t2, t3, t4 = p.buffers.stamps.tolist()[:4]
    if route == compiled.DONE:
        phases = {"warm_start": t1 - start, "linearize": t2 - t1, "build": t3 - t2, "solve": t4 - t3, "certify": 0.0}
        solver.guess_solved()
        if code < 2:  # accepted as the full certification accepts it
            answer = (*_GUESSED, 0, objective)
            return _record(
                runner, t, previous, answer, thrusts, states, (code, violation, scale, thrust), phases, start, t4
            )
        outcome = Outcome(status=_GUESSED[0], message=_GUESSED[1], iterations=0)
        runner._accepted(outcome, thrusts, states, objective)
        outcome.certified = (code, violation, scale, thrust)
    else:  # loaded, not guessed: the backend solves on, and its answer is checked and finished as any
        qp = p.qp(on)
        answer = solver.guess_answer(qp, flag, held, handles)
        solved = time.perf_counter()
        phases = {
            "warm_start": t1 - start,
            "linearize": t2 - t1,
            "build": t3 - t2,
            "solve": solved - t3,
            "certify": 0.0,
        }
        outcome = runner._answered(answer, qp.n, settings)
    outcome.subproblems = 1
    outcome.warm_started = previous is not None
    return runner._end(t, outcome, phases, start)


def _not_packed(flag: int) -> None:
    """Nothing solved (the loop takes the step): the arguments did not pack (``flag`` 0), or the call
    was compiled for other packed arguments (``flag`` :data:`~lmpc_cvx.step.compiled.NOT_PACKED`:
    warned, with what to do)."""
    if flag == compiled.NOT_PACKED:
        warnings.warn(str(compiled.stale("hpipm_step or condensed_step")), RuntimeWarning, stacklevel=4)


def _record(
    runner: Runner,
    t: float,
    previous: FloatArray | None,
    answer: tuple[Any, ...],
    thrusts: FloatArray,
    states: FloatArray,
    certified: tuple[Any, ...],
    phases: dict[str, float],
    start: float,
    end: float,
) -> tuple[FloatArray, StepRecord]:
    """The thrust and record of an accepted compiled step.

    ``answer`` is ``(status, message, iterations, objective)`` (the objective cost-scaled, as
    solved), ``certified`` the finish's ``(code, violation, scale, thrust)``.
    """
    c, p = runner.controller, runner.pipeline
    status, message, iterations, objective = answer
    code, violation, scale, thrust = certified
    cost = c.builder.scale
    c._previous = thrusts
    record = c._stepped(
        t, Plan(p.buffers.t.copy(), thrusts, states),
        (status, message, iterations, 1, objective / cost if cost != 1.0 else objective),
        previous is not None, None, code == 1, violation / max(scale, 1e-300), phases, end - start, end,
    )  # fmt: skip
    return thrust, record
