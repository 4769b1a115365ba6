"""The LMPC controller of Algorithm 1: formulation + QP backend + certified application.

Each step goes through one pipeline (:mod:`lmpc_cvx.step`), in the order of Algorithm 1:

1. prepare - the reference on the horizon, (12e) at the measured state, the warm start (the
   backstepping rollout under ``h_sat``, or the previous plan shifted), the linearization along
   it and the QP's numbers, in one compiled kernel;
2. solve - the QP (:mod:`solvers`); with ``max_iterations > 1``, a step along the solution
   chosen by a line search on the nonlinear cost, then prepare again along it (SQP,
   :mod:`lmpc_cvx.step.sqp`);
3. certify - the first thrust against the bounds (12d) and (12e) in the finish kernel, or
   (:meth:`~lmpc_cvx.control.horizon.RecedingHorizonController.conclude`) the full certification and the
   fallback with its reason.

With the default auxiliary law ``h_aux = h_sat``, ``h_sat(x)`` satisfies both by
construction, so the applied thrust is always admissible (Theorem 1's argument) and a
solver failure never stops the closed loop (Remark 1). With the paper's unsaturated
``h`` the fallback is the admissible thrust nearest ``h_sat`` when one exists, and
otherwise a box vertex that violates (12e), recorded as
``SolverInfo.contraction_satisfied = False``
(:func:`~lmpc_cvx.control.certify.fallback_thrust`).

The readable NumPy formulation of the same problem (:meth:`LMPC.linearization`,
:meth:`LMPC.build`, :mod:`lmpc_cvx.formulation`) is the documented reference that the tests
hold the kernels to; :meth:`LMPC.control` does not use it.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

import numpy as np

from solvers.base import Backend
from solvers.qp import QP

from .._validation import FloatArray, as_count, as_positive, as_time
from ..constraints import as_constraint, unique_names
from ..errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError
from ..formulation.condensed import CondensedQP
from ..formulation.linearization import linearize, rollout
from ..formulation.problem import Contraction, Linearization
from ..formulation.sparse import SparseQP
from ..model import FalconModel
from ..reference import AugmentedReference, Trajectory
from ..settings import HorizonSettings, check_name, resolve_settings
from ..step.answers import STATUS_REASONS, checked_answer
from ..step.pipeline import Pipeline
from ..step.runner import Runner
from ..vehicles.model import VehicleModel
from .base import StepRecord
from .horizon import RecedingHorizonController
from .route import FORMS, check_form, choose_route

WARM_STARTS = ("backstepping", "shifted")

#: a predicted speed (m/s or rad/s) beyond this means the discrete prediction diverged
PREDICTION_SPEED_LIMIT = 1e3

__all__ = ["FORMS", "LMPC", "PREDICTION_SPEED_LIMIT", "STATUS_REASONS", "WARM_STARTS", "checked_answer"]


class LMPC(RecedingHorizonController):
    """Lyapunov-based MPC (12) solved as a linearized time-varying QP.

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The controller's (nominal) model, any vehicle.
    trajectory : Trajectory
        The planar reference.
    backend : str, Backend or None
        Name of a QP backend (``solvers.available_backends()``) or a backend object. ``None``
        (the default): chosen with the form from the horizon and the installed solvers
        (:mod:`lmpc_cvx.control.route`); at the paper's N = 5, DAQP on the condensed form.
    settings : HorizonSettings, optional
        The options of (12) shared with the NMPC (horizon, dt, weights, gains, bound,
        integrator, contraction, auxiliary); default :class:`HorizonSettings()`.
    warm_start : str
        Linearization trajectory: ``"backstepping"`` (rollout under ``h_sat``) or
        ``"shifted"`` (the previous plan shifted by one step).
    form : str
        ``"condensed"`` (dense, ``nN`` variables for ``n`` thrusters), ``"sparse"`` (states
        and thrusts) or ``"auto"`` (the default): the form measured fastest for the backend at
        this horizon (:func:`~lmpc_cvx.control.route.choose_route`); through cvxpy (user
        constraints or costs, cvxpygen) the condensed form. Through cvxpy either form is
        problem (12) with the same constraints: in the condensed form the states are
        expressions of the thrusts (:mod:`lmpc_cvx.formulation.dpp_forms`). A dense-only
        backend (DAQP, ProxQP) refuses ``"sparse"``.
    max_iterations : int
        SQP iterations (Remark 1: more iterations, better optimum): after the first QP,
        re-linearize along the new iterate and solve again, up to this many QPs. Each QP's
        answer is a direction from the iterate it was linearized along, and a line search on
        the cost (12a) of the nonlinear model takes the step (:mod:`lmpc_cvx.step.sqp`), so
        the iterates converge to a KKT point of (12), the NMPC's optimum, instead of cycling.
        ``record.solver`` says whether they converged, the last step size and the merit's
        decrease. 1 (the default): the paper's LMPC, one QP along the backstepping warm start.
    sqp_tol : float
        The SQP has converged when the QP's step changes no thrust by more than ``sqp_tol``
        times its box's half-width (``sqp_tol * u_max`` for a symmetric box): a KKT point of
        (12) to that tolerance, in normalized thrusts. The default, ``1e-6``, leaves the first
        thrust within 1.4e-5 N of the NMPC's optimum on the Falcon and the BlueROV2 and within
        5e-3 N on the supply vessel's 8e5 N propellers; ``1e-9`` within 1e-5 N on all three, for
        about one more QP a step (docs/performance.md).
    backend_options : dict, optional
        Options passed to :func:`solvers.get_backend` (tolerances, ``max_iter``, ...).
    time_budget : float, optional
        Seconds allowed per control step (Remark 1), every phase counted. Each phase of a
        step (the prepare kernel, the QP build, the solve, the finish) is started only when
        its predicted cost (:class:`~lmpc_cvx.control.budget.PhaseCosts`: from the previous
        steps' phase times, and for the first step from a calibration of five steps made
        here, at the problem's size) fits in what is left; otherwise the fallback is applied
        at once (reason ``"time-budget"``, the message naming the phase, its predicted cost
        and the time left). The solve gets the rest, less the finish's predicted cost, as the
        backend's native time limit where it has one; the library's backends without one
        solve in this thread (they hold the GIL: a thread could not stop them), any other
        backend in a worker thread the controller stops waiting for. The budget is checked
        again after each phase, so an answer that came late is a fallback too; a later SQP
        iteration that runs out keeps the previous iteration's solution. What cannot be
        interrupted (the kernels, the build, a solve in this thread, a native solver's setup)
        makes a step late when it takes longer than predicted: see
        :mod:`lmpc_cvx.control.budget` and the certification guide. ``None``: no limit (and
        no calibration).
    constraints : sequence, optional
        Your own constraints of (12) (:mod:`lmpc_cvx.constraints`: ready ones such as
        ``thrust_rate``, ``velocity_bounds``, ``half_plane``, or callables ``f(v)`` returning
        cvxpy constraints in the :class:`~lmpc_cvx.constraints.HorizonVariables` ``v``).
        Problem (12) with them is solved through cvxpy: ``backend`` must then be a
        ``"cvxpy-<solver>"`` backend, ``"cvxpy:<SOLVER>"`` (any solver cvxpy has) or
        ``"cvxpygen"``. The certification is unchanged (the box and (12e) on the applied thrust,
        else the fallback), and ``record.solver.constraints`` says whether each held on the plan
        and on the applied thrust.
    costs : sequence of callable, optional
        Your own cost terms ``f(v) -> cvxpy expression`` (convex, in the units of (12a)), added
        to (12a); as ``constraints``, they need a cvxpy backend.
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
    pipeline : Pipeline
        The step's kernels and buffers (:class:`~lmpc_cvx.step.pipeline.Pipeline`).
    runner : Runner
        The loops and checks of a step around them (:class:`~lmpc_cvx.step.runner.Runner`).

    Raises
    ------
    UnknownOptionError
        For a keyword that is neither an option of the LMPC nor a settings field.
    UnknownBackendError, BackendUnavailableError
        For an unknown backend name, or one whose package is not installed (the message
        names the pip extra).
    InvalidArgumentError
        For user constraints with a backend that is not a cvxpy one, or with
        ``max_iterations > 1``; for ``form="sparse"`` with a dense-only backend.
    """

    name = "lmpc"

    def __init__(
        self,
        model: FalconModel | VehicleModel,
        trajectory: Trajectory,
        backend: str | Backend | None = None,
        *,
        settings: HorizonSettings | None = None,
        warm_start: str = "backstepping",
        form: str | None = "auto",
        max_iterations: int = 1,
        sqp_tol: float = 1e-6,
        backend_options: dict[str, Any] | None = None,
        time_budget: float | None = None,
        constraints: Sequence[Any] = (),
        costs: Sequence[Any] = (),
        **overrides: Any,
    ) -> None:
        super().__init__(model, trajectory, resolve_settings(settings, overrides, "LMPC"))
        check_name("warm_start", warm_start, WARM_STARTS)
        self.constraints = unique_names([as_constraint(item, i) for i, item in enumerate(constraints)])
        self.costs = list(costs)
        cvxpy_route = bool(self.constraints or self.costs) or is_problem_backend(backend)
        backend, form = choose_route(self.horizon, self.box.n, backend, form, cvxpy_route)  # "auto", None
        self.warm_start = warm_start
        self.form = form
        self.max_iterations = as_count("max_iterations", max_iterations, minimum=1)
        self.sqp_tol = as_positive("sqp_tol", sqp_tol)
        self.time_budget = None if time_budget is None else as_positive("time_budget", time_budget)
        #: problem (12) through cvxpy as the step's backend (user constraints, cvxpygen), or None
        self.problem_backend: Any = None
        self.solver: Backend
        if cvxpy_route:
            from ..step.cvxpy_step import problem_backend

            if self.max_iterations > 1:
                raise InvalidArgumentError(
                    f"user constraints, costs and backend {backend!r} need max_iterations=1,"
                    f" got max_iterations={self.max_iterations}"
                )
            self.solver = self.problem_backend = problem_backend(self, backend, backend_options)
        else:
            self.solver = make_backend(backend, backend_options)
            check_form(self.solver, form)  # never the sparse form on a dense-only solver
        self.backend = str(self.solver.name)
        self._native_time_limit = accepts_time_limit(self.solver)
        builder = CondensedQP if form == "condensed" else SparseQP
        try:
            self.builder = builder(self.horizon, self.weights, self.box)
        except MemoryError:
            raise InvalidArgumentError(
                f"horizon = {self.horizon} is too long: the {form} QP's matrices do not fit in memory"
            ) from None
        self._previous: FloatArray | None = None
        self.pipeline = Pipeline(
            self.model,
            self.trajectory,
            (self.law.Kp, self.law.Kd),
            self.box,
            self.weights,
            self.horizon,
            self.dt,
            self.integrator,
            self.builder,
            PREDICTION_SPEED_LIMIT,
        )
        self.runner = Runner(self, self.pipeline)

    def __repr__(self) -> str:
        return f"LMPC(backend={self.backend!r}, horizon={self.horizon}, form={self.form!r})"

    def reset(self) -> None:
        """Forget the plan (used by the shifted warm start)."""
        super().reset()
        self._previous = None
        if self.problem_backend is not None:  # no thrust applied before the run's first step
            self.problem_backend.reset()
        reset_scale = getattr(self.builder, "reset_scale", None)
        if callable(reset_scale):  # a new run chooses its cost scale again
            reset_scale()

    def close(self) -> None:
        """Release the solve worker thread, if one was started (also done on garbage collection)."""
        self.runner.close()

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
        return self.runner.step(t, x)

    def cvxpy_problem(self, form: str = "sparse") -> Any:
        """Problem (12) at a step as a DPP cvxpy problem, with this LMPC's constraints and costs.

        A new problem each call (the controller's own is not shared), whose ``fill(t, x)``
        sets its parameters from the same kernels a step runs::

            p = lmpc.cvxpy_problem()
            p.fill(0.0, x0)
            p.problem.solve()
            w0 = p.variables["w"].value[0]      # the first normalized thrust

        Parameters
        ----------
        form : str
            ``"sparse"`` (the states ``dx`` and thrusts ``w`` as variables; from either form's
            kernels) or ``"condensed"`` (the thrusts only, the states expressions of them; for a
            controller of the condensed form), :mod:`lmpc_cvx.formulation.dpp_forms`.

        Returns
        -------
        lmpc_cvx.step.cvxpy_step.CvxpyProblem
            ``.problem`` (the ``cvxpy.Problem``), ``.variables``, ``.parameters``,
            ``.expressions``, ``.costs``, ``.constraints`` (dicts by name) and ``.fill``.
        """
        from ..formulation.dpp import Problem12
        from ..step.cvxpy_step import CvxpyProblem

        if form == "condensed" and self.form != "condensed":
            raise InvalidArgumentError(
                f"cvxpy_problem(form='condensed') reads a condensed pipeline's QP: this LMPC has form={self.form!r}"
            )
        problem = Problem12(self.horizon, self.dt, self.weights, self.box, self.constraints, self.costs, form)
        return CvxpyProblem(self, problem)

    def _shifted_guess(self) -> FloatArray | None:
        if self._previous is None:
            return None
        prev = self._previous
        return np.vstack((prev[1:], prev[-1:]))


def is_problem_backend(backend: object) -> bool:
    """Whether ``backend`` names a solver of problem (12) as a cvxpy problem (``cvxpygen``, ``cvxpy:<SOLVER>``).

    Parameters
    ----------
    backend : object
        A backend name or object.

    Returns
    -------
    bool
        True for those names.
    """
    return isinstance(backend, str) and (backend == "cvxpygen" or backend.startswith("cvxpy:"))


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
