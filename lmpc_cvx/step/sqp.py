"""The LMPC's SQP for ``max_iterations > 1``, globalized by a line search on the nonlinear cost.

Each iteration linearizes problem (12) along the iterate ``U_k`` (the backstepping warm
start first), and the QP's answer ``U_qp`` gives the direction ``d = U_qp - U_k``. The step
``U_k + alpha d`` takes the largest ``alpha`` of ``1, 1/2, .., SHORTEST`` with Armijo's
decrease of the merit ``J``, the cost (12a) of the plan rolled out on the nonlinear model
from the measured state (:func:`~lmpc_cvx.kernels.horizon.plan_cost`, compiled; its NumPy
reference is :func:`~lmpc_cvx.formulation.problem.horizon_cost`)::

    J(U_k + alpha d) <= J(U_k) - ARMIJO alpha (q(z_k) - q(z_qp))

with ``q`` the QP's objective, whose decrease the linearization predicts. Every point between
two iterates is feasible: the box is convex, (12e) is linear in ``u_0`` with its row fixed at
the measured state, and the first iterate's ``u_0 = h_sat(x)`` satisfies it. The iteration
has converged when the QP's step is within ``sqp_tol`` times each thruster's half-width: at
``d = 0`` the QP's gradient is the cost's, so the iterate is a KKT point of (12).

Without a step that decreases the merit enough, the first iteration keeps the QP's answer
(the LMPC of the paper) and a later one stops at its iterate, not converged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .._validation import FloatArray
from ..control.horizon import Outcome
from ..formulation.problem import stage_weights
from ..kernels.horizon import plan_cost

if TYPE_CHECKING:
    from ..control.lmpc import LMPC
    from .pipeline import Pipeline

#: the fraction of the predicted decrease a step must achieve (Armijo's constant)
ARMIJO = 1e-4
#: the shortest step the line search tries
SHORTEST = 2.0**-10


class LineSearch:
    """The state of one step's SQP: the iterate, its merit, and what the last iteration did.

    Parameters
    ----------
    controller : LMPC
        The controller (model, weights, integrator, box, ``sqp_tol``).
    t : float
        The step's time [s].
    x : ndarray, shape (6,)
        The measured state.

    Attributes
    ----------
    converged : bool
        Whether the last QP's step was within ``sqp_tol`` (a KKT point of (12)).
    step_size : float
        The last step's ``alpha``.
    decrease : float
        The merit's decrease over the iterations so far.
    thrusts : ndarray or None
        The iterate ``U_k`` [N] after the last iteration.
    stalled : bool
        Whether the last iteration found no step that decreases the merit.
    """

    def __init__(self, controller: LMPC, t: float, x: FloatArray) -> None:
        self.controller, self.x = controller, x
        self.x_ref = np.ascontiguousarray(controller.reference(t).state)
        self._W = stage_weights(controller.weights, controller.horizon)
        self._R = np.ascontiguousarray(controller.weights.R, dtype=float)
        self.merit: float | None = None
        self.converged, self.stalled = False, False
        self.step_size, self.decrease = 1.0, 0.0
        self.thrusts: FloatArray | None = None

    def cost(self, thrusts: FloatArray) -> float:
        """The merit: the cost (12a) of ``thrusts`` rolled out on the nominal model.

        Parameters
        ----------
        thrusts : ndarray, shape (N, n)
            A plan [N].

        Returns
        -------
        float
            :func:`~lmpc_cvx.formulation.problem.horizon_cost` from the measured state, compiled
            (:func:`~lmpc_cvx.kernels.horizon.plan_cost`).
        """
        c = self.controller
        p = c.pipeline
        us = np.ascontiguousarray(thrusts, dtype=float)
        return float(plan_cost(p.buffers.vehicle, self.x, us, self.x_ref, self._W, self._R, c.dt, p._rk4))

    def step(
        self, pipeline: Pipeline, attempt: Outcome, finish: Callable[[Outcome, FloatArray], None], first: bool
    ) -> Outcome:
        """The iteration's accepted outcome: the QP's answer, or the step the line search shortened.

        Parameters
        ----------
        pipeline : Pipeline
            The pipeline, with the iteration's QP and warm start still in its buffers.
        attempt : Outcome
            The iteration's usable answer (its ``point`` the QP's solution vector).
        finish : callable
            ``finish(outcome, z)``: the plan, objective and certified first thrust of the QP's
            point ``z`` into ``outcome`` (the runner's, for a step the line search shortened).
        first : bool
            Whether this is the step's first iteration.

        Returns
        -------
        Outcome
            The outcome whose plan is the new iterate (certified as any answer).
        """
        c, p = self.controller, pipeline
        assert attempt.plan is not None and attempt.point is not None
        U_k = p.buffers.ws.u_bar.copy()  # the iterate the QP was linearized along
        z_k, z_qp = p.initial_point(), attempt.point
        qp = p.qp(c.contraction)
        predicted = max((qp.objective(z_k) - qp.objective(z_qp)) / c.builder.scale, 0.0)
        merit = self.cost(U_k) if self.merit is None else self.merit
        d = attempt.plan.thrusts - U_k
        self.converged = bool(np.all(np.abs(d) <= c.sqp_tol * c.box.radius))
        alpha, trial = 1.0, self.cost(attempt.plan.thrusts)
        while not trial <= merit - ARMIJO * alpha * predicted and alpha > SHORTEST:
            alpha = _interpolated(alpha, merit, trial, predicted)
            trial = self.cost(U_k + alpha * d)
        self.stalled = not trial <= merit - ARMIJO * alpha * predicted
        if self.stalled and not first:  # no decrease: stop at the iterate
            alpha, trial = 0.0, merit
        elif self.stalled:  # the first QP's answer as it is, the LMPC of the paper
            alpha, trial = 1.0, self.cost(attempt.plan.thrusts)
        outcome = attempt
        if alpha != 1.0:
            outcome = Outcome(status=attempt.status, message=attempt.message, iterations=attempt.iterations)
            finish(outcome, np.ascontiguousarray(z_k + alpha * (z_qp - z_k)))
        self.step_size, self.decrease, self.merit = alpha, self.decrease + merit - trial, trial
        assert outcome.plan is not None
        self.thrusts = outcome.plan.thrusts
        return outcome


def _interpolated(alpha: float, merit: float, trial: float, predicted: float) -> float:
    """The next trial step: the minimizer of the quadratic through the merit at 0 and ``alpha``.

    Its slope at 0 is the QP model's, ``-2 predicted`` (for the model's minimizer ``d``,
    ``grad'd = -d'Hd`` and the predicted decrease is ``d'Hd / 2``); the result is kept within
    ``[alpha / 10, alpha / 2]`` (a safeguarded backtracking, as in Nocedal and Wright, 3.5).
    """
    slope = -2.0 * predicted * alpha
    curvature = trial - merit - slope
    best = -slope * alpha / (2.0 * curvature) if curvature > 0.0 else 0.5 * alpha
    return min(max(best, 0.1 * alpha), 0.5 * alpha)
