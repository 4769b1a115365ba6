"""The usual LMPC step in few calls: a kernel per phase, the backend's lean solve, a kernel to certify.

:meth:`lmpc_cvx.LMPC.control` takes this route on the compiled path
(:class:`~lmpc_cvx.steppath.StepPath`) for every step that has nothing unusual to handle.
It makes the same computations as the general route of
:meth:`~lmpc_cvx.LMPC.control` (the same kernels for the warm start, the linearization
and the build; the same native update and solve, through
:meth:`solvers.BackendBase.resolve`; the thrusts and the certification with the same
floating-point operations), so the applied thrust is bitwise the same and so is the
closed loop; only the objective and the plan's states are sums in another order. What it
leaves out is the general route's per-step machinery: no :class:`~solvers.QPSolution`,
no checks of an answer that is already known to be well formed, and the plan, the
objective and the certification of the first thrust in one kernel call
(:func:`~lmpc_cvx.compiled_answer.finish_condensed`,
:func:`~lmpc_cvx.compiled_answer.finish_sparse`).

The general route takes the whole step instead, before anything is solved, for

* the first step of a run (it chooses the cost scale and sets the backend up);
* SQP iterations (``max_iterations > 1``) and a time budget;
* a backend that is not a :class:`solvers.BackendBase` (no ``resolve``);
* the law not finite at the state, a diverging warm start and a non-finite QP (its
  errors and fallbacks).

After the solve, an answer that is not a usable finite one and a first thrust that the
compiled certification does not accept as it is go through the general end of a step
(:func:`~lmpc_cvx.lmpc.checked_answer`, :meth:`~lmpc_cvx.horizon.RecedingHorizonController.conclude`)
with that same answer.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from solvers.base import BackendBase, LeanAnswer

from ._validation import FloatArray
from .certify import BOUND_PROJECTION_RTOL, CONTRACTION_RTOL
from .controller import StepRecord
from .errors import InvalidArgumentError
from .formulation import Contraction
from .horizon import Outcome, Plan

if TYPE_CHECKING:
    from .lmpc import LMPC


class LeanStep:
    """The usual step of one LMPC on its compiled path.

    Parameters
    ----------
    controller : LMPC
        The controller (with a :attr:`~lmpc_cvx.LMPC.path`).
    speed_limit : float
        A predicted speed beyond which the warm start diverged (the general route's
        ``PREDICTION_SPEED_LIMIT``).
    """

    def __init__(self, controller: LMPC, speed_limit: float) -> None:
        assert controller.path is not None
        self.controller = controller
        self.path = controller.path
        self.speed_limit = speed_limit

    def applies(self) -> bool:
        """Whether the controller's configuration lets a step take this route.

        Returns
        -------
        bool
            False with SQP iterations, a time budget, a backend without ``resolve``, or when the
            controller's path is no longer this one's (set to ``None``: the NumPy route).
        """
        c = self.controller
        return (
            c.path is self.path
            and c.max_iterations == 1
            and c.time_budget is None
            and isinstance(c.solver, BackendBase)
        )

    def __call__(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord] | None:
        """One step at ``x(t)`` (already validated), or ``None`` to leave it to the general route.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (6,)
            Measured state (finite).

        Returns
        -------
        tuple of (ndarray, StepRecord) or None
            The certified thrust and the step's record; ``None`` (nothing solved yet) when
            the general route must take the step.
        """
        c = self.controller
        path = self.path
        builder = c.builder
        if builder._fixed_scale is None:  # the first step of a run
            return None
        start = time.perf_counter()
        guess = c._shifted_guess() if c.warm_start == "shifted" else None
        fastest, finite = path.warm_start(t, x, guess)
        if not (finite and fastest <= self.speed_limit):  # NaN fails too
            return None
        t1 = time.perf_counter()
        on = c.contraction
        h_aux = path.h_sat if c.auxiliary == "saturated" else path.h
        path.linearize_at(on, path.g, h_aux)
        t2 = time.perf_counter()
        try:
            qp = path.build()
        except InvalidArgumentError:  # a non-finite QP: the general route's fallback
            return None
        x0 = path.initial_point()
        t3 = time.perf_counter()
        answer = c.solver.resolve(qp, x0)  # type: ignore[attr-defined]
        t4 = time.perf_counter()
        phases = {"warm_start": t1 - start, "linearize": t2 - t1, "build": t3 - t2, "solve": t4 - t3, "certify": 0.0}
        times = path.t.copy()
        if type(answer) is LeanAnswer:
            code, violation, scale, objective, thrusts, states, thrust = path.finish(
                answer.x, on, h_aux, BOUND_PROJECTION_RTOL, CONTRACTION_RTOL
            )
            if builder.scale != 1.0:
                objective /= builder.scale  # in the units of (12a)
            iterations = answer.iterations
            outcome = Outcome(
                thrust=thrusts[0],
                status=answer.status.value,
                message=answer.message,
                iterations=0 if iterations is None else iterations,
                subproblems=1,
                objective=objective,
                warm_started=guess is not None,
                plan=Plan(times, thrusts, states),
            )
            if code < 2:  # accepted as the general certification accepts it
                record = c._record(t, outcome, None, code == 1, violation / max(scale, 1e-300), phases, t4 - start, t4)
                c._previous = thrusts
                return thrust, record
        else:  # a failure or an unusual answer: checked as the general route checks it
            outcome = c._outcome(answer, qp, path.states, times)
            outcome.subproblems = 1
            outcome.warm_started = guess is not None
        contraction = Contraction(g=path.g.copy(), h_aux=h_aux.copy())
        h_sat = path.h_sat.copy()
        thrust, record = c.conclude(t, outcome, contraction, h_sat, phases, time.perf_counter() - start)
        c._previous = c.plan.thrusts if c.plan is not None else None
        return thrust, record
