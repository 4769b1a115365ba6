"""The usual LMPC step in few calls: a kernel up to the QP, the backend's lean solve, a kernel to certify.

:meth:`lmpc_cvx.LMPC.control` takes this route on the compiled path
(:class:`~lmpc_cvx.steppath.StepPath`) for every step that has nothing unusual to handle.
It makes the same computations as the general route of
:meth:`~lmpc_cvx.LMPC.control` (the same kernels for the warm start, the linearization
and the build; the same native update and solve, through
:meth:`solvers.BackendBase.resolve`; the thrusts and the certification with the same
floating-point operations), so the applied thrust is bitwise the same and so is the
closed loop; only the objective and the plan's states are sums in another order. What it
leaves out is the general route's per-step machinery: on the condensed form the warm start,
the linearization and condensing in one kernel call
(:func:`~lmpc_cvx.compiled_step.condensed_prepare`; one call per phase on the sparse form),
no :class:`~solvers.QPSolution`, no checks of an answer that is already known to be well
formed, and the plan, the objective and the certification of the first thrust in one kernel
call (:func:`~lmpc_cvx.compiled_step.condensed_finish` on the condensed form's block,
:mod:`lmpc_cvx.kernels.finish` on the sparse form).

With DAQP on the condensed form, the whole step is one compiled call instead
(:func:`~lmpc_cvx.compiled_step.condensed_daqp_step`, DAQP's own update and solve on the
backend's workspace included): the same kernels in the same order, so again bitwise the
same closed loop.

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
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.base import BackendBase, LeanAnswer
from solvers.errors import NativeSolverError

from ._validation import FloatArray
from .certify import BOUND_PROJECTION_RTOL, CONTRACTION_RTOL
from .compiled_step import DONE, GENERAL, UPDATE_FAILED, condensed_daqp_step, condensed_finish, condensed_prepare
from .controller import StepRecord
from .errors import InvalidArgumentError
from .formulation import Contraction
from .horizon import Outcome, Plan
from .kernels import reference as reference_kernels
from .model import NX
from .reference import _MIN_SPEED2 as MIN_SPEED2

if TYPE_CHECKING:
    from .lmpc import LMPC


def _clock() -> int:
    """:func:`solvers.native.clock` (0 where the platform's clock cannot be read: no phase times)."""
    from solvers.native import clock

    return clock()


#: The trajectory kernels that the compiled step calls itself, by their kind.
_TRAJECTORIES: dict[Any, int] = {
    reference_kernels.sine_derivatives: reference_kernels.SINE,
    reference_kernels.figure_eight_derivatives: reference_kernels.FIGURE_EIGHT,
}
#: The kind of a trajectory whose derivatives are computed in Python.
DERIVATIVES_GIVEN = 0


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
        self._clock = _clock()
        self._timespec = np.zeros(2, dtype=np.int64)
        self._no_params = np.zeros(0)
        #: the native handles of (a solver, its model, whether (12e) is on), the model set up for
        #: the path's QP structure (a new setup makes a new model)
        self._handles: tuple[Any, Any, Any, Any] = (None, None, None, None)
        #: per backend: DAQP's exit flags as (status, message)
        self._flags: tuple[Any, dict[int, tuple[str, str]]] = (None, {})
        #: the controller's solver and whether it is a solvers.BackendBase (it has resolve)
        self._backend: tuple[Any, bool] = (None, False)
        #: condensed_prepare's arguments, as (settings, cost scale, arguments)
        self._prepared: tuple[Any, ...] | None = None
        #: the compiled step's arguments, as (native handles, condensed_prepare's, arguments)
        self._args: tuple[Any, ...] | None = None

    def applies(self) -> bool:
        """Whether the controller's configuration lets a step take this route.

        Returns
        -------
        bool
            False with SQP iterations, a time budget, a backend without ``resolve``, or when the
            controller's path is no longer this one's (set to ``None``: the NumPy route).
        """
        c = self.controller
        solver = c.solver
        backend = self._backend
        if backend[0] is not solver:  # an ABC's isinstance costs about 1 us in a closed loop: once per solver
            backend = self._backend = (solver, isinstance(solver, BackendBase))
        return c.path is self.path and c.max_iterations == 1 and c.time_budget is None and backend[1]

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
        native = self._native()
        if native is not None:
            return self._compiled(t, x, start, guess, native)
        on = c.contraction
        saturated = c.auxiliary == "saturated"
        h_aux = path.h_sat if saturated else path.h
        condensed = self._clock and path.form == "condensed"
        if condensed:  # the warm start and the linearization in one call
            args = self._prepare_args()
            if args[0] == DERIVATIVES_GIVEN:
                path._D[...] = path._derivatives(t)
            stamps = path._stamps
            prepare: Any = condensed_prepare
            ready, rhs = prepare(path._block, path._layout, x, path._plan(guess), t, args, self._clock, self._timespec)
            if not ready:
                return None
            t1, t2 = stamps.item(0), stamps.item(1)
            qp, x0 = path.built_in_kernel(on, rhs)
        else:
            fastest, finite = path.warm_start(t, x, guess)
            if not (finite and fastest <= self.speed_limit):  # NaN fails too
                return None
            t1 = time.perf_counter()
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
        if type(answer) is LeanAnswer:
            if condensed:  # the end of the step on the block's arrays
                N, n = path.horizon, path.box.n
                thrusts, states, thrust = np.empty((N, n)), np.empty((N + 1, NX)), np.empty(n)
                finish: Any = condensed_finish
                code, violation, scale, objective = finish(
                    path._block, path._layout, answer.x, self._prepare_args(), (thrusts, states, thrust)
                )
            else:
                code, violation, scale, objective, thrusts, states, thrust = path.finish(
                    answer.x, on, h_aux, BOUND_PROJECTION_RTOL, CONTRACTION_RTOL
                )
            iterations = 0 if answer.iterations is None else answer.iterations
            status, message = answer.status.value, answer.message
            if code < 2:  # accepted as the general certification accepts it (the record of _outcome's Outcome)
                if c.builder.scale != 1.0:
                    objective /= c.builder.scale  # in the units of (12a)
                c._previous = thrusts
                plan = Plan(path.t.copy(), thrusts, states)
                margin = violation / max(scale, 1e-300)
                record = c._stepped(
                    t, plan, status, message, iterations, 1, objective, guess is not None, None, code == 1, margin,
                    phases, t4 - start, t4,
                )  # fmt: skip
                return thrust, record
            outcome = self._outcome(thrusts, states, status, message, iterations, objective, guess is not None)
        else:  # a failure or an unusual answer: checked as the general route checks it
            outcome = c._outcome(answer, qp, path.states, path.t.copy())
            outcome.subproblems = 1
            outcome.warm_started = guess is not None
        return self._conclude(t, outcome, h_aux, phases, start)

    def _outcome(
        self,
        thrusts: FloatArray,
        states: FloatArray,
        status: str,
        message: str,
        iterations: int | None,
        objective: float,
        warm_started: bool,
    ) -> Outcome:
        """The outcome of a usable answer (the objective in the units of (12a))."""
        scale = self.controller.builder.scale
        if scale != 1.0:
            objective /= scale
        return Outcome(
            thrust=thrusts[0],
            status=status,
            message=message,
            iterations=0 if iterations is None else iterations,
            subproblems=1,
            objective=objective,
            warm_started=warm_started,
            plan=Plan(self.path.t.copy(), thrusts, states),
        )

    def _conclude(
        self, t: float, outcome: Outcome, h_aux: FloatArray, phases: dict[str, float], start: float
    ) -> tuple[FloatArray, StepRecord]:
        """The general end of a step (certification, fallback) for an answer the lean end does not accept."""
        c = self.controller
        path = self.path
        contraction = Contraction(g=path.g.copy(), h_aux=h_aux.copy())
        h_sat = path.h_sat.copy()
        thrust, record = c.conclude(t, outcome, contraction, h_sat, phases, time.perf_counter() - start)
        c._previous = c.plan.thrusts if c.plan is not None else None
        return thrust, record

    # --- the step in one compiled call (the condensed form with DAQP) ----------------------------
    def _flag(self, solver: Any, flag: int) -> tuple[str, str]:
        """The status and message of a DAQP exit flag, as ``resolve`` gives them (cached per backend)."""
        table = self._flags
        if table[0] is not solver:
            table = self._flags = (solver, {})
        known = table[1].get(flag)
        if known is None:
            message = solver._messages.get(flag)
            known = table[1][flag] = (
                solver.status_map[flag].value,
                f"exit flag {flag}" if message is None else message,
            )
        return known

    def _native(self) -> Any:
        """The DAQP handles for :func:`~lmpc_cvx.compiled_step.condensed_daqp_step`, or None.

        Only for the condensed form, a backend that gives native handles
        (:meth:`solvers.daqp_.DAQPBackend.native_handles`) and is set up for this path's QP
        structure with no time limit loaded, and the clock of :func:`time.perf_counter`
        readable from compiled code.
        """
        c = self.controller
        solver: Any = c.solver
        model = getattr(solver, "_model", None)
        on = c.contraction
        cached = self._handles
        if cached[0] is solver and cached[1] is model and cached[2] is on:
            handles = cached[3]  # checked against the structure of this setup when cached
        else:
            get = getattr(solver, "native_handles", None)
            handles = get() if callable(get) and self.path.form == "condensed" and self._clock else None
            structure = self.path._structures.get(not on)
            if handles is not None and (
                structure is None or (structure is not solver._structure and structure != solver._structure)
            ):
                return None  # the backend is set up for another structure (resolve would set it up anew)
            self._handles = (solver, model, on, handles)
        if handles is None or solver._loaded_time_limit is not None:
            return None
        return handles

    def load_kernels(self, x: FloatArray) -> None:
        """Load (or compile) the lean step's kernels for this path's arguments, on a run's first step.

        The lean step calls them from a run's second step on; loading them on the first, which
        the general route takes (it loads the other kernels and sets the solver up), keeps that
        cost out of the steady state. :meth:`~lmpc_cvx.LMPC.control` calls this after the first
        step's solve, when the backend's native handles exist.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state (its type is the steps').
        """
        path = self.path
        if not (self._clock and path.form == "condensed" and self.controller.builder._fixed_scale is not None):
            return
        head = (path._block, path._layout, x, path._plan(None), 0.0)
        tail = (self._clock, self._timespec)
        _load(condensed_prepare, (*head, self._prepare_args(), *tail))
        N, n = path.horizon, path.box.n
        outputs = (np.empty((N, n)), np.empty((N + 1, NX)), np.empty(n))
        native = self._native()
        if native is not None:
            _load(condensed_daqp_step, (*head, *self._compiled_args(native), outputs, *tail))
        else:  # the end of a step on the other backends
            _load(condensed_finish, (path._block, path._layout, path.w_bar.copy(), self._prepare_args(), outputs))

    def _prepare_args(self) -> tuple[Any, ...]:
        """The arguments of :func:`~lmpc_cvx.compiled_step.condensed_prepare` after ``x``, ``plan`` and ``t``.

        Built once per setting and cost scale.
        """
        c = self.controller
        path = self.path
        settings, scale = c.settings, c.builder._fixed_scale  # (12e) and its auxiliary law: the settings'
        cached = self._prepared
        if cached is not None and cached[0] is settings and cached[1] == scale:
            return cached[2]
        assert scale is not None  # set by the first step of the run
        trajectory: Any = path.trajectory._kernel
        kind = DERIVATIVES_GIVEN if trajectory is None else _TRAJECTORIES.get(trajectory[0], DERIVATIVES_GIVEN)
        params = self._no_params if kind == DERIVATIVES_GIVEN else np.ascontiguousarray(trajectory[1], dtype=float)
        args = (
            kind,
            params,
            path.dt,
            path._rk4,
            bool(path._arrays[4]),  # the model's Coriolis terms
            bool(path.box.symmetric),
            MIN_SPEED2,
            self.speed_limit,
            c.auxiliary == "saturated",
            bool(c.contraction),
            float(scale),
            (BOUND_PROJECTION_RTOL, CONTRACTION_RTOL),
        )
        self._prepared = (settings, scale, args)
        return args

    def _compiled_args(self, native: Any) -> tuple[Any, ...]:
        """The arguments of the compiled step after ``x``, ``plan`` and ``t`` (built once per setting)."""
        prepared = self._prepare_args()
        cached = self._args
        if cached is not None and cached[0] is native and cached[1] is prepared:
            return cached[2]
        daqp = (
            *native.arrays,
            native.functions,
            native.work,
            native.qp,
            native.mask,
            native.pointers,
            native.expected,
            native.result,
            native.x,
            native.lam,
            native.ldp,
            native.L,
            native.U,
            native.y,
        )
        args = (prepared, daqp)
        self._args = (native, prepared, args)
        return args

    def _compiled(
        self, t: float, x: FloatArray, start: float, guess: FloatArray | None, native: Any
    ) -> tuple[FloatArray, StepRecord] | None:
        """The step in one compiled call (:func:`~lmpc_cvx.compiled_step.condensed_daqp_step`)."""
        c = self.controller
        path = self.path
        args = self._compiled_args(native)
        if args[0][0] == DERIVATIVES_GIVEN:
            path._D[...] = path._derivatives(t)
        N, n = path.horizon, path.box.n
        thrusts, states, thrust = np.empty((N, n)), np.empty((N + 1, NX)), np.empty(n)
        kernel: Any = condensed_daqp_step
        route, flag, iterations, code, violation, scale, objective = kernel(
            path._block,
            path._layout,
            x,
            path._plan(guess),
            t,
            *args,
            (thrusts, states, thrust),
            self._clock,
            self._timespec,
        )
        if route == GENERAL:
            return None
        solver: Any = c.solver
        t1, t2, t3, t4, _, updated = path._stamps.tolist()
        phases = {"warm_start": t1 - start, "linearize": t2 - t1, "build": t3 - t2, "solve": t4 - t3, "certify": 0.0}
        if route == DONE:
            solver.updates += 1
            solver._call_time_limit = None
            flags = self._flags
            known = flags[1].get(flag) if flags[0] is solver else None
            status, message = self._flag(solver, flag) if known is None else known
            if code < 2:  # accepted as the general certification accepts it
                if c.builder.scale != 1.0:
                    objective /= c.builder.scale  # in the units of (12a)
                c._previous = thrusts
                margin = violation / max(scale, 1e-300)
                plan = Plan(path.t.copy(), thrusts, states)
                record = c._stepped(
                    t, plan, status, message, iterations, 1, objective, guess is not None, None, code == 1, margin,
                    phases, t4 - start, t4,
                )  # fmt: skip
                return thrust, record
            outcome = self._outcome(thrusts, states, status, message, iterations, objective, guess is not None)
        else:  # what resolve answers for an update that failed or an unusual answer
            path.linearized_in_kernel(c.contraction, float(path._u[0]))
            qp = path.build()
            if route == UPDATE_FAILED:
                error = NativeSolverError(f"DAQP update failed with exit flag {flag}")
                answer: Any = solver._crashed(qp, error, t3, updated)
            else:
                solver.updates += 1
                solver._call_time_limit = None
                result = native.result
                info = {  # what Model.solve returns
                    "solve_time": float(result[6]),
                    "setup_time": 0.0,
                    "iterations": int(iterations),
                    "nodes": int(result.view(np.int32)[10]),
                    "lam": native.lam.copy(),
                }
                handle = (native.y.copy(), float(result[2]), int(flag), info)  # DAQP's answer (y = x but in ldp)
                try:  # as resolve ends an unusual answer
                    answer = solver._finish(qp, solver._complete(qp, handle), updated - t3, t4 - updated, t3)
                except Exception as exc:
                    answer = solver._crashed(qp, exc, t3, updated)
            outcome = c._outcome(answer, qp, path.states, path.t.copy())
            outcome.subproblems = 1
            outcome.warm_started = guess is not None
        h_aux = path.h_sat if c.auxiliary == "saturated" else path.h
        return self._conclude(t, outcome, h_aux, phases, start)


def _load(kernel: Any, arguments: tuple[Any, ...]) -> None:
    """Load (or compile) a Numba kernel for the types of ``arguments``, without calling it."""
    compile_ = getattr(kernel, "compile", None)  # a kernel replaced by a plain function (tests) has none
    if compile_ is not None:
        from numba import typeof

        compile_(tuple(typeof(a) for a in arguments))
