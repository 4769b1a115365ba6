"""Problem (12) as a cvxpy problem in the step pipeline: its numbers from the kernels, its solve as the backend.

The pipeline prepares every step as for any backend (reference, law, warm start,
linearization, QP numbers, in one kernel); :func:`step_data` reads those numbers from its
buffers and :meth:`~lmpc_cvx.formulation.dpp.Problem12.fill` puts them into the parameters of
problem (12) with the user's constraints. :class:`ProblemBackend` is then the step's backend:
it solves that problem (cvxpy with a registry solver, or the code cvxpygen generated,
:mod:`lmpc_cvx.step.codegen`) and answers with the point of the QP of the controller's form, which the finish
kernel certifies as any answer. After the step, :meth:`ProblemBackend.checks` measures each
user constraint on the plan and on the applied thrust.

:class:`CvxpyProblem` is what :meth:`lmpc_cvx.LMPC.cvxpy_problem` returns: the same problem,
filled for a given ``(t, x)`` by the same kernels.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.qp import QPSolution, Status

from .._validation import FloatArray
from ..control.base import ConstraintCheck
from ..formulation.dpp import Problem12, StepData, applied_point

if TYPE_CHECKING:
    from ..control.lmpc import LMPC

__all__ = ["AnyCvxpySolver", "CvxpyProblem", "CvxpySolver", "ProblemBackend", "step_data"]


def step_data(controller: LMPC, u_prev: FloatArray | None, form: str = "sparse", copy: bool = True) -> StepData:
    """The numbers of problem (12) of the pipeline's last prepare, for a problem of ``form``.

    Parameters
    ----------
    controller : LMPC
        The controller, just prepared.
    u_prev : ndarray, shape (n,) or None
        The thrust applied at the previous step [N] (``None``: a run's first step).
    form : str
        The problem's form: ``"sparse"`` (the linearization ``A``, ``B``, ``c`` and the errors,
        from either pipeline) or ``"condensed"`` (the condensed QP's ``H``, ``f``, ``G`` and
        ``w_bar``, from a condensed pipeline).
    copy : bool
        Copies (True), or views of the buffers, valid until the next prepare (False: a step's
        own use).

    Returns
    -------
    StepData
        The step's numbers (the other form's ``None``).
    """
    p = controller.pipeline
    b, box = p.buffers, p.box
    own = np.copy if copy else np.asarray
    row, rhs = p.contraction()  # the kernels' row of (12e): zeros and inf when it is off
    on = bool(np.isfinite(rhs))
    numbers: dict[str, Any] = {}
    if form == "sparse":
        if p.form == "sparse":  # the kernels' right-hand sides of the dynamics, B_k (c - u_bar_k)
            c = own(b.sparse.beq.reshape(b.lin.error.shape))
        else:
            c = np.einsum("kij,kj->ki", b.lin.B, box.center - b.ws.u_bar)
        numbers = {"A": own(b.lin.A), "B": b.lin.B * box.radius, "c": c, "error": own(b.lin.error)}
    else:
        G = b.condensed.G
        numbers = {
            "H": own(b.condensed.H),
            "f": own(b.condensed.f),
            "G": own(G.reshape(G.shape[0] * G.shape[1], G.shape[2])),
            "w_bar": own(b.condensed.w_bar),
        }
    return StepData(
        t=own(b.t),
        x_bar=own(b.ws.x_bar),
        row=own(row) if on else np.zeros(box.n),
        rhs=rhs if on else 0.0,
        scale=float(controller.builder.scale),
        u_prev=None if u_prev is None else np.array(u_prev, dtype=float),
        **numbers,
    )


class CvxpyProblem:
    """Problem (12) of an LMPC as a DPP cvxpy problem, filled by the LMPC's own kernels.

    Parameters
    ----------
    controller : LMPC
        The controller (its model, reference, weights, box, constraints).
    problem : Problem12
        Its problem (12).

    Attributes
    ----------
    problem : cvxpy.Problem
        The problem (``is_dpp()`` True).
    variables, parameters, expressions, costs, constraints : dict
        As :class:`~lmpc_cvx.formulation.dpp.Problem12` names them.
    formulation : Problem12
        The problem's builder.
    """

    def __init__(self, controller: LMPC, problem: Problem12) -> None:
        self.controller, self.formulation = controller, problem
        self.problem = problem.problem
        self.variables, self.parameters = problem.variables, problem.parameters
        self.expressions, self.costs, self.constraints = problem.expressions, problem.costs, problem.constraints

    def fill(self, t: float, x: FloatArray, u_prev: FloatArray | None = None) -> StepData:
        """Set the parameters to problem (12) at ``x(t)``, as the controller's step would.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (6,)
            The measured state.
        u_prev : ndarray, shape (n,), optional
            The thrust applied before [N] (for a thrust-rate constraint); ``None``: none.

        Returns
        -------
        StepData
            The numbers set.

        Raises
        ------
        InvalidArgumentError
            If the law is not finite at ``x`` or the warm start diverged (nothing to fill).
        """
        from .._validation import as_time
        from ..errors import InvalidArgumentError
        from . import compiled

        c = self.controller
        t, x = as_time("t", t), c.model.check_state(x, "x")
        p = c.pipeline
        scale = c.builder.fixed_scale
        code = p.prepare(
            t, x, None, p.settings(1.0 if scale is None else scale, c.contraction, c.auxiliary == "saturated")
        )
        if code != compiled.READY:
            raise InvalidArgumentError(f"problem (12) at t = {t:g} s cannot be built: prepare returned code {code}")
        data = step_data(c, u_prev, self.formulation.form.name)
        if scale is None:  # outside a run: the cost unscaled
            data = StepData(**{**data.__dict__, "scale": 1.0})
        self.formulation.fill(data)
        return data


class CvxpySolver:
    """Problem (12) solved by cvxpy with a solver and its options.

    Parameters
    ----------
    backend : object
        A ``cvxpy-<solver>`` backend of :mod:`solvers` (its solver, tolerances and
        ``solve_problem``), or :class:`AnyCvxpySolver`.

    Attributes
    ----------
    name : str
        The backend's name.
    """

    def __init__(self, backend: Any) -> None:
        self.backend, self.name = backend, str(backend.name)

    def solve_step(
        self, problem: Problem12, data: StepData, time_limit: float | None
    ) -> tuple[Status, str, int | None, float, FloatArray | None]:
        """Fill the parameters, solve, and read the point of the form's QP.

        Parameters
        ----------
        problem : Problem12
            The problem.
        data : StepData
            The step's numbers.
        time_limit : float or None
            Seconds, where the solver takes a limit.

        Returns
        -------
        tuple
            The status, message, iterations, solve time [s] and the point (``None`` unless usable).
        """
        problem.fill(data)
        status, message, iterations, solve_time = self.backend.solve_problem(problem.problem, time_limit)
        return status, message, iterations, solve_time, problem.point() if status.is_usable else None


class AnyCvxpySolver:
    """Any solver cvxpy has installed (``backend="cvxpy:<SOLVER>"``), with cvxpy's defaults and the given options.

    Parameters
    ----------
    solver : str
        cvxpy's name of the solver (``cvxpy.installed_solvers()``).
    options : dict
        Keyword arguments of ``problem.solve``.

    Attributes
    ----------
    name : str
        ``"cvxpy:<SOLVER>"``.
    """

    def __init__(self, solver: str, options: dict[str, Any]) -> None:
        import cvxpy as cp

        from ..errors import BackendUnavailableError

        installed = cp.installed_solvers()
        if solver.upper() not in installed:
            raise BackendUnavailableError(
                f"backend 'cvxpy:{solver}': cvxpy has no solver {solver.upper()!r} installed"
                f" (installed: {', '.join(installed)})"
            )
        self.solver, self.options, self.name = solver.upper(), dict(options), f"cvxpy:{solver.upper()}"

    def solve_problem(self, problem: Any, time_limit: float | None = None) -> tuple[Status, str, int | None, float]:
        """Solve ``problem`` (see :meth:`solvers.cvxpy_.CvxpyBackend.solve_problem`).

        Parameters
        ----------
        problem : cvxpy.Problem
            The problem.
        time_limit : float, optional
            Not used.

        Returns
        -------
        tuple
            The status, message, iterations and solve time [s].
        """
        import cvxpy as cp

        start = time.perf_counter()
        try:
            problem.solve(solver=self.solver, warm_start=True, **self.options)
        except cp.error.SolverError as exc:
            return Status.SOLVER_ERROR, f"SolverError: {exc}", None, time.perf_counter() - start
        from solvers.cvxpy_ import CvxpyBackend  # cvxpy's statuses as the neutral ones

        stats = problem.solver_stats
        iterations = None if stats is None or stats.num_iters is None else int(stats.num_iters)
        status = CvxpyBackend.status_map.get(problem.status, Status.UNKNOWN)
        return status, f"{problem.status} ({self.solver})", iterations, time.perf_counter() - start


class ProblemBackend:
    """The step's backend for problem (12) with user constraints: cvxpy (or cvxpygen) on the pipeline's numbers.

    It answers ``solve(qp, warm_start=)`` as any backend, with the point of the step's QP ``qp``
    (its slacks left out); the QP itself is not read, its numbers come from the buffers.

    Parameters
    ----------
    controller : LMPC
        The controller whose pipeline prepared the step.
    problem : Problem12
        Its problem (12).
    solver : object
        What solves it, with ``name`` and ``solve_step(problem, data, time_limit)``:
        :class:`CvxpySolver`, or the code cvxpygen generated
        (:class:`lmpc_cvx.step.codegen.GeneratedSolver`).

    Attributes
    ----------
    name : str
        The solver's name (the step record's ``solver``).
    """

    supports_time_limit = False

    def __init__(self, controller: LMPC, problem: Problem12, solver: Any) -> None:
        self.controller, self.problem, self.solver = controller, problem, solver
        self.name = str(solver.name)
        self.applied: FloatArray | None = None  # the thrust applied at the last step
        self._last: tuple[StepData, FloatArray | None, FloatArray] | None = None

    def reset(self) -> None:
        """A new run: no thrust applied before its first step."""
        self.applied, self._last = None, None

    def solve(self, qp: Any, warm_start: FloatArray | None = None, time_limit: float | None = None) -> QPSolution:
        """Problem (12) at the prepared step, as a point of the step's QP (of the controller's form).

        Parameters
        ----------
        qp : solvers.QP
            The step's QP (not read).
        warm_start : ndarray, optional
            Not used (cvxpy keeps its own warm start).
        time_limit : float, optional
            Seconds, passed to the solver where it takes one.

        Returns
        -------
        QPSolution
            The answer.
        """
        data = step_data(self.controller, self.applied, self.problem.form.name, copy=False)
        start = time.perf_counter()
        status, message, iterations, solve_time, z = self.solver.solve_step(self.problem, data, time_limit)
        # without a plan, the applied thrust is checked along the warm start (dx = 0, w = w_bar)
        base = (
            z
            if z is not None
            else self.problem.form.base(self.problem.box.normalize(self.controller.pipeline.buffers.ws.u_bar))
        )
        self._last = (data, z, base)
        return QPSolution(
            x=z,
            status=Status.NUMERICAL_ERROR if z is None and status.is_usable else status,
            iterations=0 if iterations is None else int(iterations),
            solve_time=float(solve_time),
            wall_time=time.perf_counter() - start,
            backend=self.name,
            message=message,
        )

    def checks(self, thrust: FloatArray) -> tuple[ConstraintCheck, ...] | None:
        """Each user constraint on the last plan and on the applied ``thrust``; remembers ``thrust``.

        Parameters
        ----------
        thrust : ndarray, shape (n,)
            The thrust applied at this step [N].

        Returns
        -------
        tuple of ConstraintCheck or None
            One per user constraint; ``None`` when nothing was solved at this step (the step
            ended before its solve).
        """
        last, self._last = self._last, None
        self.applied = np.array(thrust, dtype=float)
        if last is None or not self.problem.checks:
            return None
        data, z, base = last
        plan = dict.fromkeys(self.problem.checks, float("nan")) if z is None else self.problem.violations(z)
        applied = self.problem.violations(applied_point(self.problem, data, base, self.problem.box.normalize(thrust)))
        return tuple(
            ConstraintCheck(name, plan[name], applied[name], self.problem.tolerances[name])
            for name in self.problem.checks
        )


def problem_backend(controller: LMPC, backend: Any, options: dict[str, Any] | None) -> ProblemBackend:
    """The backend of an LMPC that solves problem (12) through cvxpy (user constraints, cvxpygen).

    Parameters
    ----------
    controller : LMPC
        The controller (its horizon, weights, box, constraints and costs).
    backend : str
        ``"cvxpy-<solver>"`` (a registry backend, its tolerances), ``"cvxpy:<SOLVER>"`` (any
        solver cvxpy has installed, cvxpy's defaults) or ``"cvxpygen"``.
    options : dict or None
        The backend's options (``eps_abs``, ...; for ``cvxpy:<SOLVER>`` the keyword arguments of
        ``problem.solve``).

    Returns
    -------
    ProblemBackend
        The backend.

    Raises
    ------
    InvalidArgumentError
        For a backend that cannot solve a cvxpy problem.
    """
    from ..errors import BackendUnavailableError, InvalidArgumentError, UnknownBackendError

    c = controller
    problem = Problem12(c.horizon, c.dt, c.weights, c.box, c.constraints, c.costs, c.form)
    if backend == "cvxpygen":
        from .codegen import GeneratedSolver

        return ProblemBackend(c, problem, GeneratedSolver(problem, options or {}))
    if isinstance(backend, str) and backend.startswith("cvxpy:"):
        return ProblemBackend(c, problem, CvxpySolver(AnyCvxpySolver(backend.partition(":")[2], options or {})))
    import solvers

    if not (isinstance(backend, str) and backend.startswith("cvxpy-")):
        raise InvalidArgumentError(
            f"backend {backend!r} cannot solve problem (12) with user constraints or costs: use a cvxpy backend"
            f" ({', '.join(n for n in solvers.available_backends() if n.startswith('cvxpy-'))}, 'cvxpy:<SOLVER>')"
            " or 'cvxpygen'"
        )
    try:
        registered = solvers.get_backend(backend, **(options or {}))
    except solvers.UnknownBackendError as exc:
        raise UnknownBackendError(str(exc)) from None
    except solvers.BackendNotInstalledError as exc:
        raise BackendUnavailableError(str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"backend_options {options!r} rejected by backend {backend!r}: {exc}") from None
    return ProblemBackend(c, problem, CvxpySolver(registered))
