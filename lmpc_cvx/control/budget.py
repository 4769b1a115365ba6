"""The per-step time budget of a receding-horizon controller (Remark 1).

:class:`StepClock` measures the phases of one step against an optional budget;
every phase counts. :class:`SolveWorker` runs a solve in a worker thread so that
the controller can stop waiting for a backend that has no time limit of its own.

What a budget can and cannot interrupt
--------------------------------------
* The warm start, the linearization and the QP build run in the caller's thread and
  cannot be interrupted: the budget is checked after each of them, and a step whose
  budget is spent there falls back without solving. It is checked again after the
  solve, so an answer that came late is a fallback too; only the certification runs
  after the last check.
* A backend with a native time limit (``supports_time_limit``) is given the remaining
  budget as that limit, and stops itself.
* Any other backend runs in :class:`SolveWorker`'s thread; the controller waits for the
  remaining budget and then falls back. This works only while the backend releases the
  GIL (pure Python code, or a native solver that releases it): a native solver that
  holds the GIL for its whole solve blocks the waiting thread too, and the step ends
  when the solve returns (the step is still a recorded fallback, but late). A solve
  that overruns keeps running in the worker (Python threads cannot be killed); until
  it returns, later solves are refused at once, so the backend is never entered twice.
"""

from __future__ import annotations

import queue
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any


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
        if self._pending is not None:
            if not self._pending.done.is_set():
                raise BudgetExceeded("the previous solve is still running past its budget")
            self._pending = None
        if timeout <= 0:
            raise BudgetExceeded("the time budget was spent before the solve")
        job = _Job(fn, args, kwargs)
        self._jobs.put(job)
        if not job.done.wait(timeout):
            self._pending = job
            raise BudgetExceeded(f"the solve did not return within {timeout * 1e3:.3g} ms")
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
