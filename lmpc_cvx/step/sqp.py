"""The LMPC's SQP for ``max_iterations > 1``, globalized by a line search on the nonlinear cost.

Each iteration linearizes problem (12) along the iterate ``U_k`` (the backstepping warm
start first), and the QP's answer ``U_qp``, refined on its active set
(:func:`solvers.polish.polished`), gives the direction ``d = U_qp - U_k``. The step
``U_k + alpha d`` starts from a first trial ``alpha_0`` (1, or less after a step that
overshot: :meth:`LineSearch._first_trial`) and backtracks until Armijo's decrease of the merit
``J``, the cost (12a) of the plan rolled out on the nonlinear model from the measured state
(:func:`~lmpc_cvx.kernels.horizon.plan_cost`, compiled; its NumPy reference is
:func:`~lmpc_cvx.formulation.problem.horizon_cost`)::

    J(U_k + alpha d) <= J(U_k) - ARMIJO alpha (q(z_k) - q(z_qp)) + ROUNDING (size_k + size)

with ``q`` the QP's objective, whose decrease the linearization predicts, and ``size`` what
the merit's rounding scales with, so that two merits the rounding cannot tell apart count as
a decrease. Every point between two iterates is feasible: the box is convex, (12e) is linear
in ``u_0`` with its row fixed at the measured state, and the first iterate's ``u_0 = h_sat(x)``
satisfies it. The iteration has converged when the QP's step is within ``sqp_tol`` times each
thruster's half-width: at ``d = 0`` the QP's gradient is the cost's, so the iterate is a KKT
point of (12).

Three parts let it converge as far as ``sqp_tol`` asks, below its QP solver's tolerance and
below the resolution of its merit, on a vehicle whose thrusts are of 1e6 N (measured on the
supply vessel, whose main propellers' half-width is 8e5 N; docs/performance.md):

* the polish: an interior-point answer is off by its dual residual over the curvature along
  the directions only the thrust weight ``R`` curves (Clarabel: up to 0.41 N, and 3e-7 inside
  an active (12e)), and the iterates converge to the QPs' answers;
* the rounding allowance: near the optimum a step's decrease of ``J ~ 1e7`` falls below its
  rounding (a step of 1 N changes it by ``4e-11``), where Armijo's test alone stalled;
* the first trial: where the Gauss-Newton QP underestimates the curvature (the undamped
  iteration's 2-cycle at BlueROV2's first state), full steps inside that rounding band
  grew by 3x an iteration instead of converging.

Without a step that decreases the merit enough, the first iteration keeps the QP's answer
(the LMPC of the paper) and a later one stops at its iterate, not converged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from solvers.polish import polished
from solvers.qp import QP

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
#: the rounding of a merit per unit of its size (:meth:`LineSearch.evaluate`): the unit roundoff
ROUNDING = float(np.finfo(float).eps)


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
        self._size = 0.0
        self._last: tuple[float, FloatArray, FloatArray] | None = None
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
        return self.evaluate(thrusts)[0]

    def evaluate(self, thrusts: FloatArray) -> tuple[float, float]:
        """The merit of ``thrusts`` and the size its rounding scales with.

        Parameters
        ----------
        thrusts : ndarray, shape (N, n)
            A plan [N].

        Returns
        -------
        merit : float
            :meth:`cost`.
        size : float
            The sum of the magnitudes the merit's rounding scales with
            (:func:`~lmpc_cvx.kernels.horizon.plan_cost`): the merit is exact to a small multiple
            of ``eps * size``.
        """
        c = self.controller
        p = c.pipeline
        us = np.ascontiguousarray(thrusts, dtype=float)
        merit, size = plan_cost(p.buffers.vehicle, self.x, us, self.x_ref, self._W, self._R, c.dt, p._rk4)
        return float(merit), float(size)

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
        qp = p.qp(c.contraction)
        if not getattr(c.solver, "exact_active_set", False):  # an interior-point or first-order answer
            attempt = _polished(qp, attempt, finish)
        assert attempt.plan is not None and attempt.point is not None
        U_k = p.buffers.ws.u_bar.copy()  # the iterate the QP was linearized along
        z_k, z_qp = p.initial_point(), attempt.point
        predicted = max((qp.objective(z_k) - qp.objective(z_qp)) / c.builder.scale, 0.0)
        merit, size = self.evaluate(U_k) if self.merit is None else (self.merit, self._size)
        d = attempt.plan.thrusts - U_k
        self.converged = bool(np.all(np.abs(d) <= c.sqp_tol * c.box.radius))
        dz = z_qp - z_k
        Hdz = qp.P @ dz
        first_trial = self._first_trial(dz, Hdz)
        alpha, trial, trial_size = self._search(U_k, attempt.plan.thrusts, (merit, size), predicted, first_trial)
        if self.stalled and not first:  # no decrease: stop at the iterate
            alpha, trial, trial_size = 0.0, merit, size
        elif self.stalled:  # the first QP's answer as it is, the LMPC of the paper
            alpha, (trial, trial_size) = 1.0, self.evaluate(attempt.plan.thrusts)
        outcome = attempt
        if alpha != 1.0:
            outcome = Outcome(status=attempt.status, message=attempt.message, iterations=attempt.iterations)
            finish(outcome, np.ascontiguousarray(z_k + alpha * dz))
        self.step_size, self.decrease, self.merit = alpha, self.decrease + merit - trial, trial
        self._size, self._last = trial_size, (alpha, dz, Hdz)
        assert outcome.plan is not None
        self.thrusts = outcome.plan.thrusts
        return outcome

    def _search(
        self, U_k: FloatArray, U_qp: FloatArray, start: tuple[float, float], predicted: float, alpha: float
    ) -> tuple[float, float, float]:
        """The backtracking from the step ``alpha`` towards ``U_qp``: the step taken, its merit and size.

        Sets :attr:`stalled`.
        """
        merit, size = start
        d = U_qp - U_k
        trial, trial_size = self.evaluate(U_qp if alpha == 1.0 else U_k + alpha * d)
        while not self._decreased(merit, size, trial, trial_size, alpha * predicted) and alpha > SHORTEST:
            alpha = _interpolated(alpha, merit, trial, predicted)
            trial, trial_size = self.evaluate(U_k + alpha * d)
        self.stalled = not self._decreased(merit, size, trial, trial_size, alpha * predicted)
        return alpha, trial, trial_size

    def _first_trial(self, dz: FloatArray, Hdz: FloatArray) -> float:
        """The first step the line search tries: 1, or less after the last step overshot.

        ``dz`` is this QP's step ``d`` in its variables and ``Hdz`` the QP's Hessian ``H`` times it.

        ``H`` is the Gauss-Newton Hessian: it leaves out the curvature of the dynamics. Along
        the last step ``p`` (taken with ``alpha_p``) the cost's curvature is measured by how
        its slope changed: ``-p'Hp`` before the step and ``-d'Hp`` after it (each QP's step is
        ``-H^-1`` times the gradient), so the curvature is ``lambda = (p'Hp - d'Hp) /
        (alpha_p p'Hp)`` times ``H``'s. With ``lambda > 1`` a full step overshoots along ``p``
        (the undamped iteration's 2-cycle is ``d = -3 p``, ``lambda = 4``); the first trial is
        then the minimizer along ``d`` of the model whose curvature along ``p`` is corrected,
        ``d'Hd / (d'Hd + (lambda - 1) (d'Hp)^2 / p'Hp)`` (``1/4`` in the 2-cycle, 1 for ``d``
        H-orthogonal to ``p``). Near the optimum the merit cannot tell steps apart
        (:meth:`_decreased`), so this trial is the step taken there.
        """
        if self._last is None:
            return 1.0
        alpha, d_last, Hd_last = self._last
        c_last, c_now, cross = float(d_last @ Hd_last), float(dz @ Hdz), float(dz @ Hd_last)
        if not (alpha > 0.0 and c_last > 0.0 and c_now > 0.0):
            return 1.0
        curvature = (c_last - cross) / (alpha * c_last)
        if not curvature > 1.0:
            return 1.0
        return max(c_now / (c_now + (curvature - 1.0) * cross * cross / c_last), SHORTEST)

    @staticmethod
    def _decreased(merit: float, size: float, trial: float, trial_size: float, predicted: float) -> bool:
        """Armijo's condition, the two merits' rounding allowed (``ROUNDING (size + trial_size)``).

        Near the optimum a step's decrease falls below the rounding of the merit (on the supply
        vessel a step of 1 N in a direction only ``R`` weighs changes ``J ~ 1e6`` by ``4e-11``):
        a trial within the rounding counts as decreased, as IPOPT's line search compares.
        """
        return trial <= merit - ARMIJO * predicted + ROUNDING * (size + trial_size)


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


def _polished(qp: QP, attempt: Outcome, finish: Callable[[Outcome, FloatArray], None]) -> Outcome:
    """The QP's answer refined on its active set (:func:`solvers.polish.polished`), or as it is.

    An interior-point answer is off along the directions that only the thrust weight ``R``
    curves by its dual residual over that curvature: on the supply vessel, whose cost's largest
    curvature is ``1e5`` times ``R``'s, Clarabel's answers were off by up to 0.41 N there, and
    sat 3e-7 inside an active (12e). The SQP's iterates converge to the QPs' answers, so
    without the polish they stop at that distance from the optimum of (12). An active-set
    solver's answer (``exact_active_set``: DAQP) is already the polished one and is not
    polished again (the polish costs 8-65 us a QP, from 20 to 60 variables).
    """
    assert attempt.point is not None
    z = polished(qp, attempt.point)
    if z is None:
        return attempt
    outcome = Outcome(status=attempt.status, message=attempt.message, iterations=attempt.iterations)
    finish(outcome, np.ascontiguousarray(z))
    return outcome
