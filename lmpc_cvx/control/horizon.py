"""What the LMPC and the nonlinear reference share: the data of problem (12) and the end of a step.

Both controllers solve (12) over the same horizon with the same cost (12a), bounds
(12d) and contraction constraint (12e) (:class:`~lmpc_cvx.settings.HorizonSettings`);
they differ only in the prediction model (linearized QP or nonlinear NLP). This base
class evaluates the reference and (12e) at the measured state and ends every step the
same way (Algorithm 1, step 4): certify the optimizer's first thrust or fall back,
measure the contraction margin, record the step.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validation import all_finite
from ..backstepping import Backstepping, out_of_range
from ..errors import InvalidArgumentError
from ..formulation.problem import Contraction, Weights
from ..kernels import records
from ..kernels.finish import certified_first
from ..model import FalconModel
from ..reference import AugmentedReference, Trajectory, augmented_reference
from ..settings import HorizonSettings
from ..thrust import ThrustBox
from ..vehicles.model import VehicleModel, as_vehicle_model
from .base import STATUS_FALLBACK, STATUS_OK, Controller, SolverInfo, StepRecord
from .certify import BOUND_PROJECTION_RTOL, CONTRACTION_RTOL, certify, fallback_thrust

#: phases of a step, in the order of Algorithm 1, as keys of ``StepRecord.phases_s``
PHASES = ("warm_start", "linearize", "build", "solve", "certify")

#: The solver's fields of a step's :class:`~lmpc_cvx.SolverInfo`, in its order:
#: ``(status, message, iterations, subproblems, objective)``.
Solved = tuple[str | None, str | None, int, int, float | None]


class Plan:
    """The optimizer's predicted plan over the horizon, as of the last accepted step.

    Parameters
    ----------
    t : ndarray, shape (N + 1,)
        Times ``t, t + dt, .., t + N dt`` [s].
    thrusts : ndarray, shape (N, n)
        Planned thrusts ``u_0 .. u_{N-1}`` [N] (``u_0`` as the optimizer returned it, before
        certification).
    states : ndarray, shape (N + 1, 6) or callable
        Predicted states ``x_0 .. x_N`` (``x_0`` the measured state): the linearized
        prediction for the LMPC, the nonlinear one for the NMPC; or a function computing
        them, called once on first access (so that a step that nobody inspects does not
        pay for it).

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        The times [s].
    thrusts : ndarray, shape (N, n)
        The planned thrusts [N].
    """

    def __init__(self, t: np.ndarray, thrusts: np.ndarray, states: np.ndarray | Callable[[], np.ndarray]) -> None:
        self.t = t
        self.thrusts = thrusts
        self._states = states

    @cached_property
    def states(self) -> np.ndarray:
        """ndarray, shape (N + 1, 6): The predicted states ``x_0 .. x_N``."""
        states = self._states
        return np.asarray(states() if callable(states) else states)

    def __repr__(self) -> str:
        return f"Plan(t={self.t[0]:g}..{self.t[-1]:g} s, horizon={len(self.thrusts)})"


@dataclass(slots=True)
class Outcome:
    """What an optimizer produced at one step, before certification.

    Attributes
    ----------
    thrust : ndarray or None
        The candidate first thrust, or ``None`` when there is none to certify.
    reason : str or None
        The fallback reason when the optimizer failed (then ``thrust`` is ignored).
    status, message : str or None
        The solver's status and message (see :class:`~lmpc_cvx.SolverInfo`).
    iterations, subproblems : int
        Solver iterations and subproblems solved.
    objective : float or None
        The accepted solution's objective.
    warm_started : bool
        Whether the solver started from the previous step's solution.
    plan : Plan or None
        The predicted plan, kept when the step is accepted.
    certified : tuple or None
        What the compiled end of a solution found for ``thrust`` (the LMPC's finish kernel):
        ``(code, violation, scale, clipped thrust)`` with ``code < 2`` an accepted thrust
        (see :func:`~lmpc_cvx.kernels.finish.certify_first`); ``None``: certify it in full.
    point : ndarray or None
        The LMPC's QP solution vector the plan was finished from (for its SQP).
    """

    thrust: np.ndarray | None = None
    reason: str | None = None
    status: str | None = None
    message: str | None = None
    iterations: int = 0
    subproblems: int = 0
    objective: float | None = None
    warm_started: bool = False
    plan: Plan | None = None
    certified: tuple[int, float, float, np.ndarray] | None = None
    point: np.ndarray | None = None


class RecedingHorizonController(Controller):
    """Common options and the certified end of a step of problem (12).

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The controller's (nominal) model, any vehicle.
    trajectory : Trajectory
        The planar reference.
    settings : HorizonSettings
        The options of (12).

    Attributes
    ----------
    settings : HorizonSettings
        The options of (12).
    law : Backstepping
        The auxiliary law (23) with the settings' gains.
    box : ThrustBox
        The thrust box (12d) in use: the model's bounds, or ``+-u_max`` from the settings.
    u_max : ndarray, shape (n,)
        The largest thrust magnitude per thruster [N], ``box.reach`` (the bound itself for
        a symmetric box such as the Falcon's).
    n_thrusters : int
        The number of thrusters ``n``.
    weights : Weights
        ``Q``, ``R`` (``n x n``), ``P`` of (12a).
    plan : Plan or None
        The plan of the last accepted step; ``None`` before the first step, after
        :meth:`reset` and after a fallback.
    """

    def __init__(self, model: FalconModel | VehicleModel, trajectory: Trajectory, settings: HorizonSettings) -> None:
        model = as_vehicle_model("model", model)
        if not isinstance(trajectory, Trajectory):
            raise InvalidArgumentError(f"trajectory must be a Trajectory, got {type(trajectory).__name__}")
        self.model = model
        self.trajectory = trajectory
        self.settings = settings
        self.law = Backstepping(model, trajectory, Kp=settings.Kp, Kd=settings.Kd)
        self.box: ThrustBox = settings.thrust_box(model)
        self.u_max = self.box.reach
        self.n_thrusters = self.box.n
        self.weights = Weights(Q=settings.Q, R=settings.thrust_weight(self.box.n), P=settings.P)
        self._offsets = np.arange(settings.horizon + 1) * settings.dt
        self.plan: Plan | None = None
        self._box_record: tuple[ThrustBox, records.Box] | None = None

    @property
    def _kernel_box(self) -> records.Box:
        """The thrust box as the kernels' record (made again when :attr:`box` is replaced)."""
        cached = self._box_record
        if cached is None or cached[0] is not self.box:
            cached = self._box_record = (self.box, records.box(self.box))
        return cached[1]

    # the settings' fields, read-only, under the names the paper uses
    @property
    def horizon(self) -> int:
        """int: The prediction horizon ``N``."""
        return self.settings.horizon

    @property
    def dt(self) -> float:
        """float: The sampling period and prediction step [s]."""
        return self.settings.dt

    @property
    def lookahead(self) -> float:
        """float: How far past ``t`` the reference is evaluated, ``N dt`` [s]."""
        return float(self._offsets[-1])

    @property
    def integrator(self) -> str:
        """str: The prediction model's discretization (``"euler"`` or ``"rk4"``)."""
        return self.settings.integrator

    @property
    def contraction(self) -> bool:
        """bool: Whether (12e) is imposed."""
        return self.settings.contraction

    @property
    def auxiliary(self) -> str:
        """str: The auxiliary law of (12e) (``"saturated"`` or ``"unsaturated"``)."""
        return self.settings.auxiliary

    def reset(self) -> None:
        """Forget the plan (and any other warm start kept between steps)."""
        self.plan = None

    def reference(self, t: float) -> AugmentedReference:
        """The augmented reference (7) at ``t, t + dt, .., t + N dt``.

        Parameters
        ----------
        t : float
            The current time [s].

        Returns
        -------
        AugmentedReference
            The reference over the horizon.
        """
        return augmented_reference(self.model, self.trajectory, t + self._offsets)

    def contraction_at(
        self, x: np.ndarray, t: float, ref: AugmentedReference | None = None
    ) -> tuple[Contraction, np.ndarray]:
        """(12e) at the measured state, ``g (u_0 - h_aux) <= 0``, and ``h_sat(x)``.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state.
        t : float
            The current time [s].
        ref : AugmentedReference, optional
            The reference over the horizon, if already evaluated.

        Returns
        -------
        contraction : Contraction
            The row ``g`` and the auxiliary thrust ``h_aux``.
        h_sat : ndarray, shape (n,)
            The saturated auxiliary thrust [N].

        Raises
        ------
        InvalidArgumentError
            If the law overflows at ``x`` (a finite state far outside the model's range).
        """
        ref0 = (self.reference(t) if ref is None else ref).at(0)
        h, g = self.law.auxiliary(x, t, ref0)
        if not all_finite(h, g):  # no admissible thrust can be computed: never apply one unchecked
            raise InvalidArgumentError(out_of_range(x, h))
        h_sat = self.box.clip(h)
        return Contraction(g=g, h_aux=h_sat if self.auxiliary == "saturated" else h), h_sat

    def conclude(
        self,
        t: float,
        outcome: Outcome,
        contraction: Contraction,
        h_sat: np.ndarray,
        phases: dict[str, float],
        elapsed: float,
    ) -> tuple[np.ndarray, StepRecord]:
        """The certified end of a step: the thrust to apply and the step's record.

        The candidate is applied only if :func:`~lmpc_cvx.control.certify.certify` accepts it;
        otherwise (or when ``outcome.reason`` is set) the fallback of
        :func:`~lmpc_cvx.control.certify.fallback_thrust` is applied and the reason recorded.
        The plan is kept only for an accepted step.

        Parameters
        ----------
        t : float
            Time of the step [s].
        outcome : Outcome
            What the optimizer produced.
        contraction : Contraction
            (12e) at the measured state.
        h_sat : ndarray, shape (n,)
            The saturated auxiliary thrust.
        phases : dict of str to float
            Time per phase so far [s]; the certification's time is added.
        elapsed : float
            Controller time of the step up to now [s].

        Returns
        -------
        thrust : ndarray, shape (n,)
            The thrust to apply [N].
        record : StepRecord
            The step's record, with a :class:`~lmpc_cvx.SolverInfo`.
        """
        tic = time.perf_counter()
        active = contraction if self.contraction else None
        reason, repaired = outcome.reason, False
        candidate = outcome.thrust
        code = 2
        if reason is None and outcome.certified is not None:  # the finish kernel's, of this candidate
            code, violation, scale, thrust = outcome.certified
        elif reason is None and type(candidate) is np.ndarray and candidate.shape == h_sat.shape:
            thrust = np.empty(self.box.n)
            code, violation, scale = certified_first(
                candidate.astype(float, copy=False),
                contraction.g,
                contraction.h_aux,
                self._kernel_box,
                (BOUND_PROJECTION_RTOL, CONTRACTION_RTOL),
                active is not None,
                thrust,
            )
        if code < 2:  # accepted (the common case), as certify would accept it
            repaired = code == 1
            margin = violation / max(scale, 1e-300)
        else:
            if reason is None and candidate is not None:
                thrust, reason, repaired = certify(candidate, active, h_sat, self.box)
            else:
                thrust = fallback_thrust(active, h_sat, self.box)
            margin = contraction.violation(thrust) / max(contraction.scale(self.box), 1e-300)
        return thrust, self._record(t, outcome, reason, repaired, margin, phases, elapsed, tic)

    def _record(
        self,
        t: float,
        outcome: Outcome,
        reason: str | None,
        repaired: bool,
        margin: float,
        phases: dict[str, float],
        elapsed: float,
        tic: float,
    ) -> StepRecord:
        """The record of a certified step (the end of :meth:`conclude`); keeps the plan of an accepted one.

        Parameters
        ----------
        t : float
            Time of the step [s].
        outcome : Outcome
            What the optimizer produced.
        reason : str or None
            The fallback reason, ``None`` for an accepted step.
        repaired : bool
            Whether the applied thrust was repaired.
        margin : float
            The contraction margin of the applied thrust.
        phases : dict of str to float
            Time per phase [s]; the certification's time (since ``tic``) is added.
        elapsed : float
            Controller time of the step before the certification [s].
        tic : float
            ``time.perf_counter()`` when the certification started.

        Returns
        -------
        StepRecord
            With a :class:`~lmpc_cvx.SolverInfo`.
        """
        solved = (outcome.status, outcome.message, int(outcome.iterations), int(outcome.subproblems), outcome.objective)
        return self._stepped(
            t, outcome.plan, solved, outcome.warm_started, reason, repaired, margin, phases, elapsed, tic
        )

    def _stepped(
        self,
        t: float,
        plan: Plan | None,
        solved: Solved,
        warm_started: bool,
        reason: str | None,
        repaired: bool,
        margin: float,
        phases: dict[str, float],
        elapsed: float,
        tic: float,
    ) -> StepRecord:
        """:meth:`_record` from the outcome's fields (a compiled step has no :class:`Outcome`).

        ``solved`` is ``(status, message, iterations, subproblems, objective)``
        (:data:`Solved`), the solver's fields of :class:`~lmpc_cvx.SolverInfo` in
        their order: a plain tuple, cheap to make at every step.
        """
        self.plan = plan if reason is None else None
        now = time.perf_counter()
        phases["certify"] = phases.get("certify", 0.0) + now - tic
        # The fields in the order of the classes (SolverInfo.of and StepRecord.of name them).
        status, message, iterations, subproblems, objective = solved
        info = SolverInfo._in_order(
            self.solver_name,
            status,
            message,
            iterations,
            subproblems,
            objective,
            margin,
            (not self.contraction) or margin <= CONTRACTION_RTOL,
            repaired,
            warm_started,
        )
        status = STATUS_OK if reason is None else STATUS_FALLBACK
        return StepRecord._in_order(float(t), status, reason, elapsed + now - tic, phases, info)

    @property
    def solver_name(self) -> str:
        """str: The name recorded in :attr:`SolverInfo.solver` (the QP backend or the NLP method)."""
        return str(self.backend)
