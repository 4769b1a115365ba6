"""What a time budget adds to the runner: the calibration of the phases' costs, and the law without a prepare.

* :func:`calibrate` runs a controller's steps at construction (the kernels of the budgeted path
  loaded, the backend set up) and measures their phases at the problem's own size on this
  machine: the predicted costs of the first step (:class:`~lmpc_cvx.control.budget.PhaseCosts`).
* :func:`law_into_buffers` puts the law at the measured state into the buffers where the
  prepare would have put it, so that a step whose prepare was not started falls back to it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .._validation import FloatArray, all_finite
from ..backstepping import out_of_range
from ..control.budget import BUDGET_PHASES, PhaseCosts, StepClock
from ..control.horizon import PHASES
from ..errors import InvalidArgumentError
from ..reference import augmented_reference

if TYPE_CHECKING:
    from .runner import Runner

#: The steps of a calibration, and the first of them that only warm the kernels and the backend up.
CALIBRATION_STEPS, CALIBRATION_WARMUP = 5, 2
#: A calibration step's time budget: this many times the controller's, and at least
#: :data:`CALIBRATION_MIN_S`, so that a backend that would not return is not waited for long.
CALIBRATION_FACTOR = 10.0
#: The least time budget of a calibration step [s].
CALIBRATION_MIN_S = 1.0


def calibration_point(runner: Runner) -> tuple[float, FloatArray]:
    """The time and state a calibration step is taken at: the reference at ``t = 0``, one step's travel off it.

    Off the reference, so that (12e)'s row is not zero and the QP is a usual one; one step's
    travel (the reference speed times ``dt``) is an offset of the vehicle's own scale.

    Parameters
    ----------
    runner : Runner
        The runner.

    Returns
    -------
    t : float
        0.0.
    x : ndarray, shape (6,)
        The state.
    """
    c = runner.controller
    ref = augmented_reference(c.model, c.trajectory, 0.0)
    x = np.array(ref.state, dtype=float)
    x[1] += float(ref.nu[0]) * c.dt  # across the path, at the reference heading of t = 0
    return 0.0, x


def calibrate(runner: Runner) -> PhaseCosts:
    """The phase costs of the controller's first step, measured on steps taken now.

    :data:`CALIBRATION_STEPS` steps at :func:`calibration_point`: the first
    :data:`CALIBRATION_WARMUP` load the kernels of the budgeted path, set the backend up and
    make its first update (a first call of each costs milliseconds, once); the median of the
    others is each phase's calibrated time (robust to one step that an other process slowed).
    A step longer than its own budget (:data:`CALIBRATION_FACTOR` times the controller's, at
    least :data:`CALIBRATION_MIN_S`) ends the calibration, unless it is a warm-up step whose
    solve did not overrun (with an empty Numba cache a warm-up step compiles the kernels): such
    a solve would not be started anyway, and is not waited for again. A last step, whose
    prepare is not started, loads what such a fallback calls. The controller is reset
    afterwards (no plan, no cost scale: its first step is a run's first step). A calibration
    that fails (the reference or the law not defined at the calibration point) leaves the
    prediction to the steps.

    Parameters
    ----------
    runner : Runner
        The runner of a controller with a time budget.

    Returns
    -------
    PhaseCosts
        With the calibrated times as :attr:`~lmpc_cvx.control.budget.PhaseCosts.prior`.
    """
    c = runner.controller
    limit = max(CALIBRATION_FACTOR * (c.time_budget or 0.0), CALIBRATION_MIN_S)
    runs: list[PhaseCosts] = []
    try:
        t, x = calibration_point(runner)
        for i in range(CALIBRATION_STEPS):
            c.reset()
            runs.append(PhaseCosts())
            clock = StepClock(limit, PHASES)
            runner._loop(t, x, None, clock, runs[-1])
            # a solve that overran is not waited for again; a warm-up step may overrun compiling
            overran = runs[-1].longest("solve") >= 0.5 * limit
            if clock.elapsed() > limit and (i >= CALIBRATION_WARMUP or overran):
                break
        c.reset()
        runner._loop(t, x, None, StepClock(limit, PHASES), PhaseCosts(prior={"prepare": math.inf}))
    except Exception:  # no calibration point (the reference or the law not defined there): the steps say
        pass
    finally:
        c.reset()
    for costs in runs:
        costs.calibrated()
    measured = runs[CALIBRATION_WARMUP:] or runs[-1:]
    prior = {}
    for phase in BUDGET_PHASES:
        times = [costs.prior[phase] for costs in measured if phase in costs.prior]
        if times:
            prior[phase] = float(np.median(times))
    return PhaseCosts(prior=prior)


def law_into_buffers(runner: Runner, t: float, x: FloatArray) -> None:
    """The law at ``x(t)`` into the buffers' ``h``, ``g`` and ``h_sat``, as the prepare computes them.

    The compiled law (:meth:`~lmpc_cvx.backstepping.Backstepping.auxiliary` at one state),
    on the reference at ``t`` alone: what a fallback needs when the prepare was not started.

    Parameters
    ----------
    runner : Runner
        The runner.
    t : float
        The time [s].
    x : ndarray, shape (6,)
        The measured state.

    Raises
    ------
    InvalidArgumentError
        If the law is not finite at ``x`` (as the prepare would find).
    """
    c = runner.controller
    h, g = c.law.auxiliary(x, t)
    if not all_finite(h, g):  # no admissible thrust can be computed: never apply one unchecked
        raise InvalidArgumentError(out_of_range(x, h))
    ws = runner.pipeline.buffers.ws
    ws.h[...] = h
    ws.g[...] = g
    ws.h_sat[...] = c.box.clip(h)
