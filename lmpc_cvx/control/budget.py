"""The per-step time budget of a receding-horizon controller (Remark 1).

:class:`StepClock` measures the phases of one step against an optional budget; every phase
counts. :class:`PhaseCosts` predicts what each phase of the next step will cost, so that a
phase that would not fit in what is left of the budget is not started. :class:`SolveWorker`
runs a solve in a worker thread so that the controller can stop waiting for a backend that
has no time limit of its own.

The prediction
--------------
A phase's predicted cost is :data:`COST_MARGIN` times the second largest of the times it took
in the last :data:`COST_WINDOW` steps that ran it (the largest when it ran once). The times of
one phase hardly change from step to step (the same kernels on arrays of the same size; a
solver's iterations vary a little), so the second largest of ten is about their 90% quantile;
the margin covers an iterative solver's spread between steps. Not the largest: on a shared
machine one time in a few dozen is inflated by milliseconds (a preemption, a garbage
collection), and holding the next ten steps to it would make them fall back for nothing; a
phase that really became slower is slow twice within the window. A window of ten steps
follows the solver's work as the state changes, and a phase skipped for a whole window is
predicted again from the calibration, so one slow time never excludes a phase for good. Before a
controller's first step, and after a phase was skipped for a whole window, the prediction is
the controller's calibration: the phase times of two steps run when the controller was built,
at the problem's own size on this machine (a size model would need constants per backend and
per machine, which a calibration measures instead).

What a budget can and cannot interrupt
--------------------------------------
* The prepare (reference, law, warm start, linearization and the QP's numbers, one compiled
  kernel), the QP build and the finish (the plan and the certification, one kernel) run in the
  caller's thread and cannot be interrupted: each is started only when its predicted cost fits
  in the remaining budget, and a step whose budget is spent, or would be, falls back at once.
  A phase that takes longer than predicted (a preemption, a cache miss) makes the step late by
  the difference.
* A backend with a native time limit (``supports_time_limit``) is given the remaining budget,
  less the finish's predicted cost, as that limit, and stops itself. What it does before its
  iterations (a setup, a factorization) is not limited by every backend: such a backend's
  solve is started only when its predicted cost, setup included, fits. HPIPM's backend
  emulates the limit by capping the interior point's iterations (:mod:`solvers.hpipm_`).
* The library's backends without a time limit (PIQP, ProxQP, the cvxpy ones) solve in
  the caller's thread, started only when predicted to fit, as the prepare: the native ones
  hold the GIL while they solve, so a thread could not stop them, and the hand-over to a
  thread costs what a loaded machine takes to schedule it (milliseconds).
* Any other backend runs in :class:`SolveWorker`'s thread; the controller waits for the
  remaining budget and then falls back. This works only while the backend releases the
  GIL (pure Python code, or a native solver that releases it): a native solver that
  holds the GIL for its whole solve blocks the waiting thread too, and the step ends
  when the solve returns (the step is still a recorded fallback, but late). A solve
  that overruns keeps running in the worker (Python threads cannot be killed); the next
  step waits for it within its own budget (the waiting thread releases the GIL, so the
  worker can end it), and falls back if it is still running, so the backend is never
  entered twice.
"""

from __future__ import annotations

import queue
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

#: The phases of a budgeted step whose cost is predicted before they start, in their order.
BUDGET_PHASES = ("prepare", "build", "solve", "finish")
#: The steps over which a phase's measured times predict its cost.
COST_WINDOW = 10
#: The predicted cost of a phase over the largest of its recent times.
COST_MARGIN = 1.25


class BudgetExceeded(Exception):
    """The step's time budget ran out (the message says where)."""


class StepClock:
    """Wall time of one step, by phase, against an optional budget.

    Parameters
    ----------
    budget : float or None
        Seconds allowed for the step; ``None``: no limit.
    phases : tuple of str
        The phase names, in order (all start at zero).
    start : float, optional
        When the step started (:func:`time.perf_counter`); default: now.
    """

    __slots__ = ("_last", "budget", "phases", "start")

    def __init__(self, budget: float | None, phases: tuple[str, ...], start: float | None = None) -> None:
        self.budget = budget
        self.start = self._last = time.perf_counter() if start is None else start
        self.phases = dict.fromkeys(phases, 0.0)

    def lap(self, phase: str, now: float | None = None) -> None:
        """Add the time since the previous lap to ``phase``.

        Parameters
        ----------
        phase : str
            The phase that just ended.
        now : float, optional
            When it ended (:func:`time.perf_counter`'s time base, e.g. a compiled kernel's
            stamp); default: now.
        """
        if now is None:
            now = time.perf_counter()
        self.phases[phase] = self.phases.get(phase, 0.0) + now - self._last
        self._last = now

    def elapsed(self) -> float:
        """Seconds since the step started.

        Returns
        -------
        float
            The elapsed time [s].
        """
        return time.perf_counter() - self.start

    def remaining(self) -> float | None:
        """Seconds left in the budget (may be negative), ``None`` without a budget.

        Returns
        -------
        float or None
            The remaining time [s].
        """
        return None if self.budget is None else self.budget - self.elapsed()

    def check(self, after: str, now: float | None = None) -> None:
        """Raise :class:`BudgetExceeded` if the budget is spent.

        Parameters
        ----------
        after : str
            The phase just finished (for the message).
        now : float, optional
            When it finished (as :meth:`lap`); default: now.
        """
        left = self.remaining() if now is None or self.budget is None else self.budget - (now - self.start)
        if left is not None and left <= 0.0:
            raise BudgetExceeded(
                f"the time budget of {self.budget * 1e3:.3g} ms was spent after the {after} phase"  # type: ignore[operator]
            )


class PhaseCosts:
    """The predicted cost of each phase of a step, from the previous steps' measured times.

    ``predict(phase)`` is ``margin`` times the second largest time measured for ``phase`` in
    the last ``window`` steps (:meth:`next_step` counts them; the largest when there is one), or
    times its calibrated time (:attr:`prior`) when there is none.

    Parameters
    ----------
    prior : dict of str to float, optional
        The calibrated time of each phase [s] (missing: 0, no prediction).
    window : int
        :data:`COST_WINDOW`.
    margin : float
        :data:`COST_MARGIN`.
    phases : iterable of str
        The phases (:data:`BUDGET_PHASES`).
    """

    __slots__ = ("_times", "margin", "prior", "steps", "window")

    def __init__(
        self,
        prior: dict[str, float] | None = None,
        window: int = COST_WINDOW,
        margin: float = COST_MARGIN,
        phases: Iterable[str] = BUDGET_PHASES,
    ) -> None:
        self.prior = dict(prior or {})
        self.window, self.margin, self.steps = int(window), float(margin), 0
        self._times: dict[str, deque[tuple[int, float]]] = {p: deque(maxlen=self.window) for p in phases}

    def next_step(self) -> None:
        """Count a step: times measured more than ``window`` steps ago no longer predict."""
        self.steps += 1

    def measured(self, phase: str, seconds: float) -> None:
        """Record that ``phase`` took ``seconds`` at this step.

        Parameters
        ----------
        phase : str
            The phase.
        seconds : float
            Its time [s].
        """
        self._times[phase].append((self.steps, float(seconds)))

    def predict(self, phase: str) -> float:
        """The predicted cost of ``phase`` at this step [s].

        Parameters
        ----------
        phase : str
            The phase.

        Returns
        -------
        float
            ``margin`` times its second largest recent time, or its calibrated time.
        """
        oldest = self.steps - self.window
        recent = sorted(seconds for step, seconds in self._times[phase] if step > oldest)
        if not recent:
            return self.margin * self.prior.get(phase, 0.0)
        return self.margin * recent[-2 if len(recent) > 1 else -1]

    def longest(self, phase: str) -> float:
        """The longest time of ``phase`` measured since the last :meth:`calibrated` [s] (0 if none).

        Parameters
        ----------
        phase : str
            The phase.

        Returns
        -------
        float
            The time [s].
        """
        return max((seconds for _, seconds in self._times.get(phase, ())), default=0.0)

    def calibrated(self) -> None:
        """Make the times measured so far the calibration (:attr:`prior`), and forget them."""
        for phase, times in self._times.items():
            if times:
                self.prior[phase] = max(seconds for _, seconds in times)
            times.clear()
        self.steps = 0

    def admit(self, phase: str, remaining: float | None, reserve: float = 0.0) -> None:
        """Raise :class:`BudgetExceeded` unless ``phase``'s predicted cost fits in ``remaining``.

        Parameters
        ----------
        phase : str
            The phase about to start.
        remaining : float or None
            What is left of the budget [s]; ``None``: no budget (always admitted).
        reserve : float
            Time to keep for the phases after it [s] (the finish, for a solve).
        """
        if remaining is None:
            return
        cost = self.predict(phase)
        if cost + reserve > remaining:
            kept = f" and {reserve * 1e3:.3g} ms kept for the finish" if reserve > 0.0 else ""
            raise BudgetExceeded(
                f"the {phase} phase was not started: its predicted cost of {cost * 1e3:.3g} ms{kept}"
                f" exceeds the {max(remaining, 0.0) * 1e3:.3g} ms left of the time budget"
            )


class SolveTimeout(BudgetExceeded):
    """A solve handed to :class:`SolveWorker` did not return within its time."""


class SolveWorker:
    """One daemon thread that runs solves; the caller stops waiting after a deadline.

    The thread holds no reference to the controller that owns the worker; :meth:`close`
    (called when the owner is garbage collected, see :meth:`bind`) ends it once the
    solve in flight, if any, returns.
    """

    def __init__(self) -> None:
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self._pending: _Job | None = None
        self._thread = threading.Thread(target=_work, args=(self._jobs,), name="lmpc-solve", daemon=True)
        self._thread.start()

    def bind(self, owner: object) -> None:
        """Close this worker when ``owner`` is garbage collected.

        Parameters
        ----------
        owner : object
            The controller that uses the worker.
        """
        weakref.finalize(owner, self._jobs.put, None)

    def close(self) -> None:
        """Let the thread end (after the solve in flight, if any; with none, wait up to 1 s for it to end)."""
        self._jobs.put(None)
        if self._pending is None or self._pending.done.is_set():
            self._thread.join(timeout=1.0)

    def idle(self, timeout: float) -> bool:
        """Whether no solve is running, after waiting up to ``timeout`` s for one that overran to end.

        Waiting releases the GIL, so a worker that the caller's thread starved of it can end
        its solve.

        Parameters
        ----------
        timeout : float
            Seconds to wait at most (0: do not wait).

        Returns
        -------
        bool
            True when the worker is free.
        """
        pending = self._pending
        if pending is not None:
            if not (pending.done.is_set() or (timeout > 0.0 and pending.done.wait(timeout))):
                return False
            self._pending = None
        return True

    def call(self, fn: Callable[..., Any], timeout: float, *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` in the worker; raise :class:`BudgetExceeded` after ``timeout`` s.

        Parameters
        ----------
        fn : callable
            The function to run.
        timeout : float
            Seconds to wait.
        *args, **kwargs
            Its arguments.

        Returns
        -------
        object
            What ``fn`` returned; an exception it raised is raised again here.
        """
        if not self.idle(0.0):
            raise BudgetExceeded("the previous solve is still running past its budget")
        if timeout <= 0:
            raise BudgetExceeded("the time budget was spent before the solve")
        job = _Job(fn, args, kwargs)
        self._jobs.put(job)
        if not job.done.wait(timeout):
            self._pending = job
            raise SolveTimeout(f"the solve did not return within {timeout * 1e3:.3g} ms")
        if job.error is not None:
            raise job.error
        return job.result


def _work(jobs: queue.Queue[_Job | None]) -> None:
    while True:
        job = jobs.get()
        if job is None:
            return
        try:
            job.result = job.fn(*job.args, **job.kwargs)
        except BaseException as exc:  # handed back to the caller
            job.error = exc
        job.done.set()
        del job


class _Job:
    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self.done = threading.Event()
        self.result: Any = None
        self.error: BaseException | None = None
