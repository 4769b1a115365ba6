"""The LMPC controller of Algorithm 1: formulation + QP backend + certified application.

Each step, in the order of Algorithm 1:

1. predict - the reference on the horizon, (12e) at the measured state, and the warm
   start (the backstepping rollout under ``h_sat``, or the previous plan shifted);
2. iterate - linearize along the warm start, build the QP (:mod:`lmpc_cvx.formulation`),
   solve it (:mod:`solvers`); with ``max_iterations > 1``, re-linearize along the
   solution and solve again (SQP);
3. certify - the first thrust against the bounds (12d) and (12e)
   (:meth:`~lmpc_cvx.horizon.RecedingHorizonController.conclude`), or the fallback with
   its reason.

With the default auxiliary law ``h_aux = h_sat``, ``h_sat(x)`` satisfies both by
construction, so the applied thrust is always admissible (Theorem 1's argument) and a
solver failure never stops the closed loop (Remark 1). With the paper's unsaturated
``h`` the fallback is the admissible thrust nearest ``h_sat`` when one exists, and
otherwise a box vertex that violates (12e), recorded as
``SolverInfo.contraction_satisfied = False``
(:func:`~lmpc_cvx.certify.fallback_thrust`).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from solvers.base import Backend
from solvers.qp import QP, QPSolution, Status

from ._validation import FloatArray, all_finite, as_count, as_positive, as_time
from .backstepping import out_of_range
from .budget import BudgetExceeded, SolveWorker, StepClock
from .certify import FallbackReason
from .controller import StepRecord
from .errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError
from .formulation import CondensedQP, Contraction, Linearization, SparseQP, linearize, rollout
from .horizon import PHASES, Outcome, Plan, RecedingHorizonController
from .leanstep import LeanStep
from .model import FalconModel
from .reference import AugmentedReference, Trajectory
from .settings import HorizonSettings, check_name, resolve_settings
from .steppath import StepPath
from .vehicles.model import VehicleModel

FORMS = ("condensed", "sparse")
WARM_STARTS = ("backstepping", "shifted")

#: a predicted speed (m/s or rad/s) beyond this means the discrete prediction diverged
PREDICTION_SPEED_LIMIT = 1e3

#: the fallback reason of each non-usable QP status (usable ones map to None)
STATUS_REASONS: dict[Status, str | None] = {
    Status.OPTIMAL: None,
    Status.OPTIMAL_INACCURATE: None,
    Status.PRIMAL_INFEASIBLE: FallbackReason.INFEASIBLE,
    Status.DUAL_INFEASIBLE: FallbackReason.INFEASIBLE,
    Status.MAX_ITERATIONS: FallbackReason.NOT_SOLVED,
    Status.TIME_LIMIT: FallbackReason.NOT_SOLVED,
    Status.NUMERICAL_ERROR: FallbackReason.NOT_SOLVED,
    Status.SOLVER_ERROR: FallbackReason.SOLVER_ERROR,
    Status.UNKNOWN: FallbackReason.NOT_SOLVED,
}


#: a prepared subproblem: the QP, its initial point and the plan's states of a solution
Prepared = tuple[QP, FloatArray, Callable[[FloatArray], Any]]
#: builds the QP along a warm start: ``(contraction, guess, clock) -> Prepared``
Subproblem = Callable[[Contraction, "FloatArray | None", StepClock], Prepared]


class LMPC(RecedingHorizonController):
    """Lyapunov-based MPC (12) solved as a linearized time-varying QP.

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The controller's (nominal) model, any vehicle.
    trajectory : Trajectory
        The planar reference.
    backend : str or Backend
        Name of a QP backend (``solvers.available_backends()``) or a backend object.
    settings : HorizonSettings, optional
        The options of (12) shared with the NMPC (horizon, dt, weights, gains, bound,
        integrator, contraction, auxiliary); default :class:`HorizonSettings()`.
    warm_start : str
        Linearization trajectory: ``"backstepping"`` (rollout under ``h_sat``) or
        ``"shifted"`` (the previous plan shifted by one step).
    form : str
        ``"condensed"`` (dense, ``nN`` variables for ``n`` thrusters) or ``"sparse"`` (states
        and thrusts).
    max_iterations : int
        SQP iterations: after the first QP, re-linearize along its solution and solve
        again, up to this many QPs (Remark 1: more iterations, better optimum).
    sqp_tol : float
        Stop the SQP iterations when no thrust changes by more than ``sqp_tol`` times its
        box's half-width (``sqp_tol * u_max`` for a symmetric box).
    backend_options : dict, optional
        Options passed to :func:`solvers.get_backend` (tolerances, ``max_iter``, ...).
    time_budget : float, optional
        Seconds allowed per control step (Remark 1), every phase counted. The budget is
        checked after the warm start, the linearization, the build and the solve; the solve
        gets the rest, as the backend's native time limit where it has one, otherwise in a
        worker thread the controller stops waiting for (see :mod:`lmpc_cvx.budget` for what
        a thread cannot interrupt). A budget spent at any of these checks, an answer that
        came late included, applies the fallback (reason ``"time-budget"``); a later SQP
        iteration that does so keeps the previous iteration's solution. Only the
        certification (tens of microseconds) runs after the last check. ``None``: no limit.
    **overrides
        Fields of :class:`~lmpc_cvx.settings.HorizonSettings` given directly (``horizon=10``);
        they override ``settings``.

    Attributes
    ----------
    solver : Backend
        The QP backend, built once.
    builder : CondensedQP or SparseQP
        The QP builder of the configured form.
    plan : Plan or None
        The last accepted plan: the linearized prediction along the QP's solution.
    path : StepPath or None
        The compiled per-step route (:class:`~lmpc_cvx.steppath.StepPath`) that :meth:`control`
        takes; ``None`` when Numba is not installed, and then :meth:`control` takes the readable
        NumPy route (:meth:`linearization`, :meth:`build`), which computes the same QPs.
    lean : LeanStep or None
        The usual step on the compiled path (:class:`~lmpc_cvx.leanstep.LeanStep`), which
        :meth:`control` takes unless the step needs the general route's machinery (the first
        step of a run, SQP iterations, a time budget, a failure); ``None`` without a path.

    Raises
    ------
    UnknownOptionError
        For a keyword that is neither an option of the LMPC nor a settings field.
    UnknownBackendError, BackendUnavailableError
        For an unknown backend name, or one whose package is not installed (the message
        names the pip extra).
    """

    name = "lmpc"

    def __init__(
        self,
        model: FalconModel | VehicleModel,
        trajectory: Trajectory,
        backend: str | Backend = "osqp",
        *,
        settings: HorizonSettings | None = None,
        warm_start: str = "backstepping",
        form: str = "condensed",
        max_iterations: int = 1,
        sqp_tol: float = 1e-6,
        backend_options: dict[str, Any] | None = None,
        time_budget: float | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__(model, trajectory, resolve_settings(settings, overrides, "LMPC"))
        check_name("warm_start", warm_start, WARM_STARTS)
        check_name("form", form, FORMS)
        self.warm_start = warm_start
        self.form = form
        self.max_iterations = as_count("max_iterations", max_iterations, minimum=1)
        self.sqp_tol = as_positive("sqp_tol", sqp_tol)
        self.time_budget = None if time_budget is None else as_positive("time_budget", time_budget)
        self.solver = make_backend(backend, backend_options)
        self.backend = str(self.solver.name)
        self._native_time_limit = accepts_time_limit(self.solver)
        self._worker: SolveWorker | None = None
        builder = CondensedQP if form == "condensed" else SparseQP
        try:
            self.builder = builder(self.horizon, self.weights, self.box)
        except MemoryError:
            raise InvalidArgumentError(
                f"horizon = {self.horizon} is too long: the {form} QP's matrices do not fit in memory"
            ) from None
        self._previous: FloatArray | None = None
        #: the compiled per-step route (set to None, a test takes the readable NumPy route in closed loop)
        self.path: StepPath | None = StepPath(
            self.model,
            self.trajectory,
            self.law.Kp,
            self.law.Kd,
            self.box,
            self.weights,
            self.horizon,
            self.dt,
            self.integrator,
            self.builder,
        )
        #: the usual step on the compiled path (None: every step takes the general route)
        self.lean: LeanStep | None = None if self.path is None else LeanStep(self, PREDICTION_SPEED_LIMIT)

    def __repr__(self) -> str:
        return f"LMPC(backend={self.backend!r}, horizon={self.horizon}, form={self.form!r})"

    def reset(self) -> None:
        """Forget the plan (used by the shifted warm start)."""
        super().reset()
        self._previous = None
        reset_scale = getattr(self.builder, "reset_scale", None)
        if callable(reset_scale):  # a new run chooses its cost scale again
            reset_scale()

    def close(self) -> None:
        """Release the solve worker thread, if one was started (also done on garbage collection)."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def __enter__(self) -> LMPC:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the pieces of one step ---------------------------------------------------------------
    def warm_start_trajectory(
        self,
        x: FloatArray,
        ref: AugmentedReference,
        guess: FloatArray | None = None,
        h_sat: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """The warm start: the nominal model rolled out under ``h_sat`` or along ``guess``.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state.
        ref : AugmentedReference
            The reference over the horizon.
        guess : ndarray, shape (N, n), optional
            Thrusts to roll out along (clipped to the bounds); ``None``: the law ``h_sat``.
        h_sat : ndarray, shape (n,), optional
            ``h_sat(x)`` if already known.

        Returns
        -------
        x_bar : ndarray, shape (N + 1, 6)
            The states.
        u_bar : ndarray, shape (N, n)
            The thrusts [N].

        Raises
        ------
        ArithmeticError
            If the prediction diverged (a speed beyond :data:`PREDICTION_SPEED_LIMIT` or NaN):
            ``dt`` is too long for explicit integration at this state.
        """
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is detected below
            x_bar, u_bar = rollout(self.law, x, ref, self.dt, self.box, self.integrator, guess, h_sat)
            speed = float(np.max(np.abs(x_bar[:, 3:])))
        if not speed <= PREDICTION_SPEED_LIMIT:  # NaN fails too
            raise ArithmeticError(
                f"the warm-start prediction diverged (|velocity| up to {speed:.3g});"
                " dt is too long for explicit integration at this state"
            )
        return x_bar, u_bar

    def linearization(self, x: FloatArray, ref: AugmentedReference, guess: FloatArray | None = None) -> Linearization:
        """Warm start (:meth:`warm_start_trajectory`) and the model linearized along it.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state.
        ref : AugmentedReference
            The reference over the horizon.
        guess : ndarray, shape (N, n), optional
            Thrusts to linearize along; ``None``: the backstepping rollout.

        Returns
        -------
        Linearization
            The warm start and the Jacobians along it.
        """
        x_bar, u_bar = self.warm_start_trajectory(x, ref, guess)
        return self.linearize(x_bar, u_bar, ref)

    def linearize(self, x_bar: FloatArray, u_bar: FloatArray, ref: AugmentedReference) -> Linearization:
        """The discrete model linearized along ``(x_bar, u_bar)``.

        Parameters
        ----------
        x_bar : ndarray, shape (N + 1, 6)
            Warm-start states.
        u_bar : ndarray, shape (N, n)
            Warm-start thrusts [N].
        ref : AugmentedReference
            The reference over the horizon.

        Returns
        -------
        Linearization
            The Jacobians and the tracking error along the warm start.
        """
        with np.errstate(over="ignore", invalid="ignore"):  # a non-finite QP is rejected by build
            return linearize(self.model, x_bar, u_bar, ref.state, self.dt, self.integrator)

    def build(self, x: FloatArray, lin: Linearization, contraction: Contraction) -> QP:
        """The QP of the configured form along ``lin``, with (12e) unless it is switched off.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state.
        lin : Linearization
            The linearization.
        contraction : Contraction
            (12e) at ``x``.

        Returns
        -------
        QP
            The problem, in normalized thrusts.
        """
        return self.builder.build(lin, contraction if self.contraction else None)

    # --- controller interface -------------------------------------------------------------------
    def control(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """Algorithm 1, steps 2-4: solve (12) at ``x(t)`` and return the certified first thrust.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (6,)
            Measured state.

        Returns
        -------
        thrust : ndarray, shape (n,)
            The certified thrust [N].
        record : StepRecord
            The step's record.
        """
        t = as_time("t", t)
        x = self.model.check_state(x, "x")
        lean = self.lean
        first = self.builder._fixed_scale is None  # a run's first step (it chooses the cost scale)
        if lean is not None and lean.applies():
            done = lean(t, x)
            if done is not None:
                return done
        clock = StepClock(self.time_budget, PHASES)
        # 1. predict
        guess = self._shifted_guess() if self.warm_start == "shifted" else None
        path = self.path
        if path is None:
            ref = self.reference(t)
            contraction, h_sat = self.contraction_at(x, t, ref)
            times = ref.t
            subproblem = self._numpy_subproblem(x, ref, h_sat)
        else:  # the compiled route: the law at x and the first warm start in one kernel call
            fastest, finite = path.warm_start(t, x, guess)
            if not finite:  # no admissible thrust can be computed: never apply one unchecked
                raise InvalidArgumentError(out_of_range(x, path.h))
            h_sat = path.h_sat.copy()
            contraction = Contraction(g=path.g.copy(), h_aux=h_sat if self.auxiliary == "saturated" else path.h.copy())
            times = path.t.copy()
            subproblem = self._compiled_subproblem(x, fastest)
        clock.lap("warm_start")
        # 2. iterate
        outcome = self._iterate(subproblem, times, contraction, guess, clock)
        outcome.warm_started = guess is not None
        if lean is not None and first and lean.applies():  # the lean step's kernels: loaded now, not next step
            lean.load_kernels(x)
        # 3. certify
        thrust, record = self.conclude(t, outcome, contraction, h_sat, clock.phases, clock.elapsed())
        self._previous = self.plan.thrusts if self.plan is not None else None
        return thrust, record

    def _numpy_subproblem(self, x: FloatArray, ref: AugmentedReference, h_sat: FloatArray) -> Subproblem:
        """The QP along a warm start on the readable route (rollout, linearize, build)."""

        def subproblem(contraction: Contraction, guess: FloatArray | None, clock: StepClock) -> Prepared:
            x_bar, u_bar = self.warm_start_trajectory(x, ref, guess, h_sat)
            clock.lap("warm_start")
            clock.check("warm start")
            lin = self.linearize(x_bar, u_bar, ref)
            clock.lap("linearize")
            clock.check("linearize")
            qp = self.build(x, lin, contraction)
            clock.lap("build")
            clock.check("build")
            builder = self.builder
            return qp, builder.initial_point(lin), lambda z: lambda: builder.states(lin, z)

        return subproblem

    def _compiled_subproblem(self, x: FloatArray, fastest: float) -> Subproblem:
        """The QP along a warm start on the compiled route (:class:`~lmpc_cvx.steppath.StepPath`)."""
        path = self.path
        assert path is not None
        predicted = [True]  # the first warm start was rolled out with the law at x

        def subproblem(contraction: Contraction, guess: FloatArray | None, clock: StepClock) -> Prepared:
            speed = fastest if predicted[0] else path.predict(x, guess)[0]
            predicted[0] = False
            if not speed <= PREDICTION_SPEED_LIMIT:  # NaN fails too
                raise ArithmeticError(
                    f"the warm-start prediction diverged (|velocity| up to {speed:.3g});"
                    " dt is too long for explicit integration at this state"
                )
            clock.lap("warm_start")
            clock.check("warm start")
            path.linearize(contraction if self.contraction else None)
            clock.lap("linearize")
            clock.check("linearize")
            qp = path.build()
            clock.lap("build")
            clock.check("build")
            return qp, path.initial_point(), path.states  # the buffers change next step: states now

        return subproblem

    def _iterate(
        self,
        subproblem: Subproblem,
        times: FloatArray,
        contraction: Contraction,
        guess: FloatArray | None,
        clock: StepClock,
    ) -> Outcome:
        """Linearize, build and solve, up to ``max_iterations`` times (SQP)."""
        best = Outcome()
        iterations = 0
        for sqp in range(1, self.max_iterations + 1):
            try:
                qp, start, states = subproblem(contraction, guess, clock)
            except BudgetExceeded as exc:
                attempt = Outcome(reason=FallbackReason.TIME_BUDGET, message=str(exc))
            except (ArithmeticError, ValueError) as exc:  # a diverging prediction, a non-finite QP
                attempt = Outcome(reason=FallbackReason.PREDICTION, message=f"{type(exc).__name__}: {exc}")
            else:
                attempt = self._solve(qp, start, states, times, clock)
                clock.lap("solve")
                left = clock.remaining()
                if left is not None and left <= 0.0 and attempt.reason is None:  # the answer came too late
                    attempt.reason = FallbackReason.TIME_BUDGET
                    attempt.message = f"the solve returned {-left * 1e3:.3g} ms after the time budget ran out"
            iterations += attempt.iterations
            if attempt.reason is not None:  # a later SQP iteration failed: keep the last good one (Remark 1)
                if sqp == 1:
                    best = attempt
                break
            if attempt.plan is None:  # not reached: _solve sets a plan on every accepted answer
                break
            new = attempt.plan.thrusts
            converged = best.plan is not None and bool(
                np.all(np.abs(new - best.plan.thrusts) <= self.sqp_tol * self.box.radius)
            )
            best, guess = attempt, new
            best.subproblems = sqp
            remaining = clock.remaining()
            if converged or (remaining is not None and remaining <= 0.0):
                break
        best.iterations = iterations
        best.subproblems = max(best.subproblems, 1)
        return best

    def _solve(
        self,
        qp: QP,
        start: FloatArray,
        states: Callable[[FloatArray], Any],
        times: FloatArray,
        clock: StepClock,
    ) -> Outcome:
        """Call the backend and check its answer; any failure is an :class:`Outcome` with a reason."""
        remaining = clock.remaining()
        try:
            if remaining is None:
                answer = self.solver.solve(qp, warm_start=start)
            elif remaining <= 0.0:
                raise BudgetExceeded("the time budget was spent before the solve")
            elif self._native_time_limit:
                answer = self.solver.solve(qp, warm_start=start, time_limit=remaining)  # type: ignore[call-arg]
            else:
                answer = self._budget_worker().call(self.solver.solve, remaining, qp, warm_start=start)
        except BudgetExceeded as exc:
            return Outcome(reason=FallbackReason.TIME_BUDGET, message=str(exc))
        except Exception as exc:  # a solver failure never stops the closed loop (Remark 1)
            return Outcome(reason=FallbackReason.SOLVER_ERROR, message=f"{type(exc).__name__}: {exc}")
        return self._outcome(answer, qp, states, times)

    def _outcome(self, answer: object, qp: QP, states: Callable[[FloatArray], Any], times: FloatArray) -> Outcome:
        """A backend's answer to ``qp`` checked (:func:`checked_answer`), with its plan when usable."""
        outcome = checked_answer(answer, qp.n)
        if outcome.objective is not None and self.builder.scale != 1.0:
            outcome.objective /= self.builder.scale  # in the units of (12a)
        z = outcome.thrust  # the whole solution vector, checked
        if outcome.reason is None and z is not None:
            thrusts = self.builder.thrusts(z)
            outcome.thrust = thrusts[0]
            outcome.plan = Plan(times, thrusts, states(z))
        elif outcome.status == Status.TIME_LIMIT.value and self.time_budget is not None:
            outcome.reason = FallbackReason.TIME_BUDGET
        return outcome

    def _budget_worker(self) -> SolveWorker:
        if self._worker is None:
            self._worker = SolveWorker()
            self._worker.bind(self)
        return self._worker

    def _shifted_guess(self) -> FloatArray | None:
        if self._previous is None:
            return None
        prev = self._previous
        return np.vstack((prev[1:], prev[-1:]))


def checked_answer(answer: object, n: int) -> Outcome:
    """A backend's answer checked field by field: the solution vector or a fallback reason.

    Anything malformed (not a :class:`~solvers.qp.QPSolution`, a status that is not a
    :class:`~solvers.qp.Status`, ``x`` of the wrong size or type, complex or non-finite)
    is a fallback reason, never an exception; a complex ``x`` is never cast to real.

    Parameters
    ----------
    answer : object
        What the backend's ``solve`` returned.
    n : int
        The number of variables of the QP.

    Returns
    -------
    Outcome
        With ``thrust`` holding the full solution vector ``z`` (shape ``(n,)``) when usable,
        else ``reason`` set.
    """
    if type(answer) is QPSolution:  # the common case: a well-formed usable answer of the right size
        z, status = answer.x, answer.status
        if (
            (status is Status.OPTIMAL or status is Status.OPTIMAL_INACCURATE)
            and type(z) is np.ndarray
            and z.dtype == np.float64
            and z.shape == (n,)
            and type(answer.iterations) is int
            and type(answer.message) is str
            and (answer.objective is None or type(answer.objective) is float)
            and math.isfinite(float(z.sum()))  # finite entries (an overflowing sum takes the full check below)
        ):
            return Outcome(
                thrust=z.copy(),
                status=status.value,
                message=answer.message,
                iterations=answer.iterations,
                objective=answer.objective,
            )
    if not isinstance(answer, QPSolution):
        return Outcome(
            reason=FallbackReason.MALFORMED,
            message=f"the backend returned {type(answer).__name__}, not a solvers.QPSolution",
        )
    status = answer.status
    message = answer.message if isinstance(answer.message, str) else repr(answer.message)
    iterations = answer.iterations if isinstance(answer.iterations, (int, np.integer)) else 0
    if not isinstance(status, Status):
        return Outcome(
            reason=FallbackReason.MALFORMED,
            status=str(status),
            message=f"status {status!r} is not a solvers.Status ({message})",
            iterations=int(iterations),
        )
    base = Outcome(status=status.value, message=message, iterations=int(iterations))
    reason = STATUS_REASONS.get(status, FallbackReason.NOT_SOLVED)
    if reason is not None:
        base.reason = reason
        return base
    z = answer.x
    if z is None:
        base.reason = FallbackReason.NON_FINITE
        return base
    if type(z) is not np.ndarray or z.dtype.kind not in "fiu":  # subclasses (masked, matrix) reshape otherwise
        kind = type(z).__name__ if type(z) is not np.ndarray else f"array of {z.dtype}"
        base.reason, base.message = FallbackReason.MALFORMED, f"x is {kind}, not a real float array ({message})"
        return base
    if z.shape != (n,):
        base.reason, base.message = FallbackReason.WRONG_SIZE, f"x has shape {z.shape}, the QP has {n} variables"
        return base
    z = z.astype(float)
    if not all_finite(z):
        base.reason = FallbackReason.NON_FINITE
        return base
    objective = answer.objective
    base.objective = float(objective) if isinstance(objective, (float, int, np.floating, np.integer)) else None
    base.thrust = z
    return base


def accepts_time_limit(backend: object) -> bool:
    """Whether ``backend.solve`` takes a native ``time_limit`` keyword that the solver honours.

    Parameters
    ----------
    backend : object
        A backend.

    Returns
    -------
    bool
        True for a backend with ``supports_time_limit`` and a ``time_limit`` parameter.
    """
    if not getattr(backend, "supports_time_limit", False):
        return False
    try:
        return "time_limit" in inspect.signature(backend.solve).parameters  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        return False


def make_backend(backend: str | Backend, options: dict[str, Any] | None) -> Backend:
    """A backend object from a registry name (errors in the library's hierarchy) or as given.

    Parameters
    ----------
    backend : str or Backend
        A name of :func:`solvers.available_backends` or an object with ``name`` and ``solve``.
    options : dict or None
        Options for :func:`solvers.get_backend` (only with a name).

    Returns
    -------
    Backend
        The backend.
    """
    if isinstance(backend, str):
        import solvers

        try:
            return solvers.get_backend(backend, **(options or {}))
        except solvers.UnknownBackendError as exc:
            raise UnknownBackendError(str(exc)) from None
        except solvers.BackendNotInstalledError as exc:
            raise BackendUnavailableError(str(exc)) from None
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"backend_options {options!r} rejected by backend {backend!r}: {exc}") from None
    if callable(getattr(backend, "solve", None)) and isinstance(getattr(backend, "name", None), str):
        if options:
            raise InvalidArgumentError("backend_options apply to a backend given by name, not to a backend object")
        return backend
    raise InvalidArgumentError(f"backend must be a backend name or an object with name and solve(), got {backend!r}")
