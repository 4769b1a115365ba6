"""Algorithm 1, steps 2-4, for one LMPC: the loops and checks around the one pipeline.

:class:`Runner` takes every step through :class:`~lmpc_cvx.step.pipeline.Pipeline`:

* prepare (reference, law, warm start, linearization, QP numbers) -> the QP -> the backend's
  solve -> one check of its answer (:func:`~lmpc_cvx.step.answers.checked_answer`) -> finish
  (plan, objective, certification of the first thrust);
* a run's first step chooses the cost scale between prepare and the QP;
* with ``max_iterations > 1`` the same sequence again along the last plan (SQP), keeping the
  last good iteration when a later one fails;
* with a time budget, each phase (prepare, build, solve, finish) started only when its predicted
  cost fits in what is left (:class:`~lmpc_cvx.control.budget.PhaseCosts`, calibrated when the
  controller is built, :mod:`lmpc_cvx.step.budgeted`), the budget checked after each phase (from
  the kernels' clock stamps) and the solve given the rest less the finish's cost;
* a step that needs none of the above takes the same calls once, its phases read from the
  kernels' stamps (:meth:`Runner._usual_step`); with DAQP on the condensed form, or HPIPM's
  active-set guess on the sparse form, in one compiled call (:mod:`lmpc_cvx.step.fused`: the same
  kernels' prepare and finish);
* anything that fails (a diverged warm start, a non-finite QP, a solver error, a malformed or
  unusable answer, a spent budget) is a fallback with its reason
  (:meth:`~lmpc_cvx.control.horizon.RecedingHorizonController.conclude`), never an exception: only a
  state at which the law itself is not finite, and a reference too slow on the horizon, raise.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.backend import BackendBase
from solvers.qp import Status

from .._validation import FloatArray
from ..backstepping import out_of_range
from ..control.base import StepRecord
from ..control.budget import BudgetExceeded, PhaseCosts, SolveTimeout, SolveWorker, StepClock
from ..control.certify import FallbackReason
from ..control.horizon import PHASES, Outcome, Plan
from ..errors import InvalidArgumentError
from ..formulation.problem import Contraction
from ..reference import augmented_reference
from . import compiled, fused
from .answers import checked_answer
from .budgeted import calibrate, law_into_buffers
from .pipeline import Pipeline
from .sqp import LineSearch

if TYPE_CHECKING:
    from ..control.lmpc import LMPC

#: The fallback message of a QP with non-finite numbers.
NON_FINITE_QP = "InvalidArgumentError: the linearization produced a non-finite QP (state or reference out of range)"


class Runner:
    """The steps of one LMPC through its pipeline.

    A controller built with a time budget is calibrated here (:func:`~lmpc_cvx.step.budgeted.calibrate`:
    two steps whose phase times predict its first step's); one given a budget later is calibrated
    before its first budgeted step, outside that step's time.

    Parameters
    ----------
    controller : LMPC
        The controller: its options are read at every step.
    pipeline : Pipeline
        Its kernels and buffers.

    Attributes
    ----------
    costs : PhaseCosts or None
        The predicted phase costs of a budgeted step (``None`` before the calibration).
    """

    def __init__(self, controller: LMPC, pipeline: Pipeline) -> None:
        self.controller = controller
        self.pipeline = pipeline
        self._worker: SolveWorker | None = None
        self._backend: tuple[Any, bool, bool] = (None, False, False)  # (solver, resolve it, DAQP's handles)
        self._warm = True  # whether the solver reads a primal warm start (else it is given None)
        self.costs: PhaseCosts | None = None
        if controller.time_budget is not None:
            self.costs = calibrate(self)

    def close(self) -> None:
        """Release the solve worker thread, if one was started."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def _solver(self) -> tuple[Any, bool, bool]:
        c = self.controller
        cached = self._backend
        if cached[0] is not c.solver:  # an ABC's isinstance costs about 1 us in a closed loop: once per solver
            solver = c.solver
            own = isinstance(solver, BackendBase) and _library_solve(solver)
            cached = self._backend = (solver, own, own and callable(getattr(solver, "native_handles", None)))
            self._warm = bool(getattr(solver, "uses_warm_start", True))
        return cached

    def _initial_point(self) -> FloatArray | None:
        """The warm start as the QP's initial point, or ``None`` for a solver that reads none (an interior point)."""
        self._solver()
        return self.pipeline.initial_point() if self._warm else None

    # --- a step ------------------------------------------------------------------------------------
    def step(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """One step at ``x(t)`` (already validated): the certified thrust and the step's record.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (6,)
            Measured state (finite).

        Returns
        -------
        thrust : ndarray, shape (n,)
            The certified thrust [N].
        record : StepRecord
            The step's record.

        Raises
        ------
        InvalidArgumentError
            If the law is not finite at ``x`` (no admissible thrust can be computed).
        AssumptionViolationError
            If the reference speed falls below ``MIN_REFERENCE_SPEED`` on the horizon.
        """
        c = self.controller
        if c.problem_backend is not None:  # the user's constraints measured on the plan and the applied thrust
            thrust, record = self._step(t, x)
            checks = c.problem_backend.checks(thrust)
            if checks is not None and record.solver is not None:
                record = dataclasses.replace(record, solver=dataclasses.replace(record.solver, constraints=checks))
            return thrust, record
        return self._step(t, x)

    def _step(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """:meth:`step` without the user constraints' checks."""
        c = self.controller
        budget = c.time_budget
        if budget is not None and self.costs is None:  # a budget given after construction
            self.costs = calibrate(self)
        start = time.perf_counter()
        previous = c._previous if c.warm_start == "shifted" else None  # the compiled step shifts it itself
        if c.max_iterations == 1 and budget is None and c.builder.fixed_scale is not None:
            done = self._compiled_step(t, x, previous, start)
            if done is None:
                done = self._usual_step(t, x, c._shifted_guess() if previous is not None else None, start)
            if done is not None:
                return done
        guess = c._shifted_guess() if previous is not None else None
        return self._loop(t, x, guess, StepClock(budget, PHASES, start), None if budget is None else self.costs)

    def _loop(
        self, t: float, x: FloatArray, guess: FloatArray | None, clock: StepClock, costs: PhaseCosts | None
    ) -> tuple[FloatArray, StepRecord]:
        """The step's SQP iterations (one without SQP), each :meth:`_attempt`, and its certified end.

        ``costs``: the phase costs that decide what is started and record what ran (``None``:
        no budget).
        """
        c = self.controller
        if costs is not None:
            costs.next_step()
        best = Outcome()
        iterations = 0
        plan = guess
        search = LineSearch(c, t, x) if c.max_iterations > 1 else None
        for sqp in range(1, c.max_iterations + 1):
            attempt = self._attempt(t, x, plan, clock, sqp == 1, costs)
            iterations += attempt.iterations
            if attempt.reason is not None:  # a later SQP iteration failed: keep the last good one (Remark 1)
                if sqp == 1:
                    best = attempt
                break
            if search is not None:  # the line search on the nonlinear cost (lmpc_cvx.step.sqp)
                settings = self.pipeline.settings(c.builder.scale, c.contraction, c.auxiliary == "saturated")
                finish = functools.partial(self._finished, settings=settings)
                attempt = search.step(self.pipeline, attempt, finish, sqp == 1)
            best = attempt
            best.subproblems = sqp
            if search is None:
                break
            plan = search.thrusts
            remaining = clock.remaining()
            if search.converged or search.stalled or (remaining is not None and remaining <= 0.0):
                break
        best.iterations = iterations
        best.subproblems = max(best.subproblems, 1)
        best.warm_started = guess is not None
        thrust, record = self._end(t, best, clock.phases, clock.start)
        if search is not None and record.solver is not None:  # what the SQP did, in the record
            info = dataclasses.replace(
                record.solver, converged=search.converged, step_size=search.step_size, merit_decrease=search.decrease
            )
            record = dataclasses.replace(record, solver=info)
        return thrust, record

    def _attempt(
        self, t: float, x: FloatArray, plan: FloatArray | None, clock: StepClock, first: bool, costs: PhaseCosts | None
    ) -> Outcome:
        """Prepare, the QP, the solve and finish once (one SQP iteration); a failure is an outcome with a reason.

        With ``costs`` (a budget), a phase whose predicted cost exceeds what is left is not
        started; a prepare not started leaves the law at ``x`` in the buffers for the fallback.
        """
        c, p = self.controller, self.pipeline
        builder = c.builder
        scale = builder.fixed_scale
        on, saturated = c.contraction, c.auxiliary == "saturated"
        settings = p.settings(1.0 if scale is None else scale, on, saturated)
        if costs is not None:
            try:
                costs.admit("prepare", clock.remaining())
            except BudgetExceeded as exc:
                if first:  # the fallback's law at x, which the prepare would have computed
                    law_into_buffers(self, t, x)
                return Outcome(reason=FallbackReason.TIME_BUDGET, message=str(exc))
        tic = time.perf_counter()
        code = p.prepare(t, x, plan, settings)
        if costs is not None:
            costs.measured("prepare", time.perf_counter() - tic)
        stamps = p.buffers.stamps
        clock.lap("warm_start", stamps.item(0))
        if code == compiled.LAW_NOT_FINITE:  # no admissible thrust can be computed: never apply one unchecked
            raise InvalidArgumentError(out_of_range(x, p.buffers.ws.h))
        if code == compiled.SLOW_REFERENCE:
            augmented_reference(c.model, c.trajectory, p.buffers.t.copy())  # raises, naming the time
            raise InvalidArgumentError(f"the reference is not finite on the horizon at t = {t:g} s")
        if code == compiled.DIVERGED:
            speed = float(np.max(np.abs(p.buffers.ws.x_bar[:, 3:])))
            message = (
                f"ArithmeticError: the warm-start prediction diverged (|velocity| up to {speed:.3g});"
                " dt is too long for explicit integration at this state"
            )
            return Outcome(reason=FallbackReason.PREDICTION, message=message)
        try:
            clock.check("warm start", stamps.item(0))
            clock.lap("linearize", stamps.item(1))
            clock.check("linearize", stamps.item(1))
            if code == compiled.NON_FINITE:
                return Outcome(reason=FallbackReason.PREDICTION, message=NON_FINITE_QP)
            qp, start, settings = self._built(clock, costs, on, saturated, settings)
            answer = self._timed_solve(qp, start, clock, costs)
        except BudgetExceeded as exc:
            return Outcome(reason=FallbackReason.TIME_BUDGET, message=str(exc))
        clock.lap("solve")
        left = clock.remaining()
        if left is not None and left <= 0.0:  # the answer came too late: not finished
            message = f"the solve returned {-left * 1e3:.3g} ms after the time budget ran out"
            return Outcome(reason=FallbackReason.TIME_BUDGET, message=message)
        if costs is None:
            return self._answered(answer, qp.n, settings)
        try:
            costs.admit("finish", left)
        except BudgetExceeded as exc:
            return Outcome(reason=FallbackReason.TIME_BUDGET, message=str(exc))
        tic = time.perf_counter()
        outcome = self._answered(answer, qp.n, settings)
        costs.measured("finish", time.perf_counter() - tic)
        return outcome

    def _built(
        self, clock: StepClock, costs: PhaseCosts | None, on: bool, saturated: bool, settings: tuple[Any, ...]
    ) -> tuple[Any, FloatArray | None, tuple[Any, ...]]:
        """The QP of the prepare and its initial point (a run's first QP chooses the cost scale), and the settings."""
        c, p = self.controller, self.pipeline
        if costs is not None:
            costs.admit("build", clock.remaining())
        tic = time.perf_counter()
        builder = c.builder
        if builder.fixed_scale is None:  # the run's first QP chooses the cost scale
            scale = builder.fix_scale(*p.unscaled())
            if scale != 1.0:
                p.rescale(scale)
            settings = p.settings(scale, on, saturated)
        qp = p.qp(on)
        start = self._initial_point()
        clock.lap("build")
        if costs is not None:
            costs.measured("build", time.perf_counter() - tic)
        clock.check("build")
        return qp, start, settings

    def _timed_solve(self, qp: Any, start: FloatArray | None, clock: StepClock, costs: PhaseCosts | None) -> Any:
        """:meth:`_solve` with the remaining budget; with ``costs``, started only when predicted to fit.

        The solve is given what is left less the finish's predicted cost: as the backend's time
        limit, or as the time the worker thread is waited for. The library's own backends
        without a time limit (PIQP, ProxQP, ...) hold the GIL while they solve, so a
        thread could not stop them either: they solve in this thread (no hand-over to a thread
        that a loaded machine may not schedule for milliseconds), and only when predicted to
        fit, as the prepare. A worker still busy with a solve that overran is waited for while
        the prediction still fits.
        """
        if costs is None:
            return self._solve(qp, start, clock.remaining())
        reserve = costs.predict("finish")
        costs.admit("solve", clock.remaining(), reserve)
        limited, inline = self.controller._native_time_limit, self._solver()[1]
        worker = self._worker
        if worker is not None and not limited and not inline:
            left = clock.remaining()
            spare = 0.0 if left is None else left - costs.predict("solve") - reserve
            if not worker.idle(max(spare, 0.0)):
                raise BudgetExceeded("the previous solve is still running past its budget")
        left = clock.remaining()
        tic = time.perf_counter()
        try:
            if inline and not limited:
                answer = self._solve(qp, start, None)
            else:
                answer = self._solve(qp, start, None if left is None else max(left - reserve, 0.0))
        except SolveTimeout:
            costs.measured("solve", time.perf_counter() - tic)
            raise
        costs.measured("solve", time.perf_counter() - tic)
        return answer

    def _solve(self, qp: Any, start: FloatArray | None, remaining: float | None) -> Any:
        """The backend's answer to ``qp`` within ``remaining`` seconds (``None``: no budget).

        An exception is a ``SOLVER_ERROR`` answer, never raised.
        """
        c = self.controller
        solver, lean, _ = self._solver()
        try:
            if remaining is None:
                return solver.resolve(qp, start) if lean else solver.solve(qp, warm_start=start)
            if remaining <= 0.0:
                raise BudgetExceeded("the time budget was spent before the solve")
            if c._native_time_limit:
                if lean:
                    return solver.resolve(qp, start, remaining)
                return solver.solve(qp, warm_start=start, time_limit=remaining)
            if self._worker is None:
                self._worker = SolveWorker()
                self._worker.bind(c)
            return self._worker.call(solver.solve, remaining, qp, warm_start=start)
        except BudgetExceeded:
            raise
        except Exception as exc:  # a solver failure never stops the closed loop (Remark 1)
            return _SolverError(f"{type(exc).__name__}: {exc}")

    def _answered(self, answer: Any, n: int, settings: tuple[Any, ...]) -> Outcome:
        """The outcome of a backend's answer: checked once, then finished (plan, objective, first thrust)."""
        c = self.controller
        if type(answer) is _SolverError:
            return Outcome(reason=FallbackReason.SOLVER_ERROR, message=answer.message)
        outcome = checked_answer(answer, n)
        z = outcome.thrust  # the whole solution vector, checked
        if outcome.reason is None and z is not None:
            self._finished(outcome, z, settings)
        elif outcome.status == Status.TIME_LIMIT.value and c.time_budget is not None:
            outcome.reason = FallbackReason.TIME_BUDGET
        return outcome

    def _finished(self, outcome: Outcome, z: FloatArray, settings: tuple[Any, ...]) -> None:
        """The plan, objective and certified first thrust of the last QP's point ``z`` into ``outcome``."""
        outcome.point = z
        code, violation, scale, objective, thrusts, states, thrust = self.pipeline.finish(z, settings)
        self._accepted(outcome, thrusts, states, objective)
        outcome.certified = (code, violation, scale, thrust)

    def _accepted(self, outcome: Outcome, thrusts: FloatArray, states: FloatArray, objective: float) -> None:
        """A usable answer's plan and objective (in the units of (12a)) into ``outcome``."""
        scale = self.controller.builder.scale
        outcome.thrust = thrusts[0]
        outcome.objective = objective / scale if scale != 1.0 else objective
        outcome.plan = Plan(self.pipeline.buffers.t.copy(), thrusts, states)
        outcome.subproblems = 1

    def _end(self, t: float, outcome: Outcome, phases: dict[str, float], start: float) -> tuple[FloatArray, StepRecord]:
        """The certified end of a step: the finish kernel's acceptance, or the full certification and fallback."""
        c = self.controller
        tic = time.perf_counter()
        certified = outcome.certified
        if outcome.reason is None and certified is not None and certified[0] < 2:
            code, violation, scale, thrust = certified
            plan = outcome.plan
            assert plan is not None
            c._previous = plan.thrusts
            record = c._stepped(
                t, plan, (outcome.status, outcome.message, outcome.iterations, outcome.subproblems, outcome.objective),
                outcome.warm_started, None, code == 1, violation / max(scale, 1e-300), phases, tic - start, tic,
            )  # fmt: skip
            return thrust, record
        ws = self.pipeline.buffers.ws
        h_sat = ws.h_sat.copy()
        contraction = Contraction(g=ws.g.copy(), h_aux=h_sat if c.auxiliary == "saturated" else ws.h.copy())
        thrust, record = c.conclude(t, outcome, contraction, h_sat, phases, tic - start)
        c._previous = c.plan.thrusts if c.plan is not None else None
        return thrust, record

    # --- the usual step: one iteration, no budget, the cost scale chosen ----------------------------
    def _usual_step(
        self, t: float, x: FloatArray, guess: FloatArray | None, start: float
    ) -> tuple[FloatArray, StepRecord] | None:
        """The pipeline's calls once, the phases from the kernels' stamps; ``None``: the loop takes the step.

        The calls and checks of one :meth:`_attempt` without the clock's laps and budget checks:
        prepare, the QP, the solve, :meth:`_answered` (the one check of the answer, finish) and
        :meth:`_end`. A prepare that is not READY leaves the step to the loop (nothing was
        solved; the loop meets the same condition and says why).
        """
        c, p = self.controller, self.pipeline
        on = c.contraction
        settings = p.settings(c.builder.scale, on, c.auxiliary == "saturated")
        if p.prepare(t, x, guess, settings) != compiled.READY:
            return None
        qp = p.qp(on)
        z0 = self._initial_point()
        t3 = time.perf_counter()
        answer = self._solve(qp, z0, None)
        t4 = time.perf_counter()
        stamps = p.buffers.stamps
        t1, t2 = stamps.item(0), stamps.item(1)
        phases = {"warm_start": t1 - start, "linearize": t2 - t1, "build": t3 - t2, "solve": t4 - t3, "certify": 0.0}
        outcome = self._answered(answer, qp.n, settings)
        outcome.subproblems = 1
        outcome.warm_started = guess is not None
        return self._end(t, outcome, phases, start)

    # --- the step in one compiled call (DAQP on the condensed form, HPIPM's guess on the sparse form) ---
    def _compiled_step(
        self, t: float, x: FloatArray, previous: FloatArray | None, start: float
    ) -> tuple[FloatArray, StepRecord] | None:
        """The step in one compiled call (:mod:`lmpc_cvx.step.fused`: it shifts the last plan); ``None``: the loop."""
        if self.pipeline.form == "condensed":
            return fused.daqp_step(self, t, x, previous, start)
        return fused.hpipm_step(self, t, x, previous, start)


def _library_solve(solver: object) -> bool:
    """Whether ``solver``'s ``solve`` is the library's own (no subclass outside :mod:`solvers` overrides it).

    A backend is anything with ``solve(qp, warm_start)``: a subclass that overrides ``solve``
    is called through it on every step, not through the in-place ``resolve`` or DAQP's
    compiled update and solve, which would pass it by.
    """
    for klass in type(solver).__mro__:
        if "solve" in vars(klass):
            return klass.__module__.partition(".")[0] == "solvers"
    return False


class _SolverError:
    """A backend that raised (the message names the exception)."""

    __slots__ = ("message",)

    def __init__(self, message: str) -> None:
        self.message = message
