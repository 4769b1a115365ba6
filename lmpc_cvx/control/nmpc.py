"""The nonlinear MPC reference: problem (12) itself, solved as an NLP with CasADi.

Where the LMPC (:mod:`lmpc_cvx.control.lmpc`) solves (12) as a QP linearized along the
backstepping warm start, this controller keeps the nonlinear discrete model (the
same Euler or RK4 step as :meth:`VehicleModel.step <lmpc_cvx.vehicles.VehicleModel.step>`,
on the CasADi form of the model, :func:`~lmpc_cvx.vehicles.symbolic.symbolic_dynamics`) and solves the NLP
with IPOPT (the reference), CasADi's ``sqpmethod`` (the cross-check) or fatrop (an
interior-point method exploiting the stage structure of optimal control). Any planar
vehicle with ``n >= 3`` thrusters works. Cost, bounds and the contraction constraint
are exactly the LMPC's:

* multiple shooting: decision variables ``X_1 .. X_N`` (6 each) and the normalized
  thrusts ``W_0 .. W_{N-1}`` (``n`` each), ``w = (u - c) / r`` with the thrust box's
  center ``c`` and half-widths ``r`` (:class:`~lmpc_cvx.thrust.ThrustBox`; ``c = 0``,
  ``r = u_max`` for a symmetric box such as the Falcon's); ``X_0`` is the measured
  state (a parameter); equality constraints ``X_{k+1} = F(X_k, c + r W_k)``;
* cost (12a) ``sum_{k=1}^{N} ||X_k - x_d,k||_{W_k}^2 + sum_{k=0}^{N-1} ||u_k||_R^2``
  with ``W_k = Q`` and ``W_N = Q + P`` (:func:`~lmpc_cvx.formulation.problem.stage_weights`);
  the thrust term in ``w`` is ``W_k^T Rw W_k + q_u^T W_k`` (+ a constant) of
  :func:`~lmpc_cvx.formulation.problem.thrust_cost` (``q_u = 0`` for a symmetric box). The cost
  is in its own units: IPOPT's gradient-based scaling (its default) scales it per solve,
  which measured more accurate than any fixed divisor (on the Falcon, a fixed
  1/max(Q+P) left the optimum 5e-5 relative and 0.3 N away at tol 1e-8; unscaled, 1e-8
  and 1e-3 N);
* the bounds (12d) as variable bounds ``-1 <= W_k <= 1``;
* (12e) ``g (c + r W_0) <= g h_aux``, normalized as the LMPC normalizes its row (unit
  2-norm in ``w``, :func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`); dropped
  when ``contraction=False``.

The reference heading is passed unwrapped to the branch nearest the measured heading,
``psi_d,k -> psi + wrap(psi_d,k - psi)``, so the heading error is smooth in the NLP
and never asks for a full turn.

The NLP is built once (``casadi.nlpsol`` with a parameter vector holding ``x(t)``,
the reference states on the horizon and the contraction row and right-hand side);
each step only assembles the parameter vector and the initial point: the
backstepping rollout under ``h_sat`` (primal; it satisfies the dynamics, the bounds
and (12e) exactly) and, for IPOPT, the previous step's multipliers shifted by one
stage. IPOPT reads multipliers only with ``warm_start_init_point = "yes"``, so two
IPOPT instances are built at construction: a warm one (``warm_start_init_point``,
``mu_init = 1e-4``) for steps with multipliers and a cold one (IPOPT's own
initialization) for the first step and after a reset or fallback. The first thrust is
applied only after :func:`~lmpc_cvx.control.certify.certify`; any solver failure (including an
exception) applies ``h_sat(x)`` with the reason recorded.

fatrop solves the same problem in another layout (:func:`~lmpc_cvx.control.stages.stage_nlp`):
the variables interleaved stage by stage ``X_0, W_0, X_1, .., X_N``, each stage's dynamics
first in its constraints (``equality`` flags, ``structure_detection = "auto"``), ``X_0``
fixed to ``x(t)`` through its bounds; IPOPT's and ``sqpmethod``'s problem is unchanged. fatrop
does not scale the problem, so its cost carries IPOPT's gradient-based scale, computed at the
initial point of every step (:func:`~lmpc_cvx.control.stages.objective_scale`), and its
``tol = 1e-8`` is IPOPT's (unscaled, 21 of the 195 steps of ``paper-case1-disturbed`` stalled
at an acceptable point or in the line search short of it). Its warm start is IPOPT's primal
one, the backstepping rollout; fatrop takes no initial multipliers (CasADi's interface ignores
``lam_x0`` and ``lam_g0`` and fatrop initializes them itself), so there is no dual warm start
and one instance. Its return flag (``stats()["fatrop"]["return_flag"]``) is the recorded status
(:data:`~lmpc_cvx.control.nlp.FATROP_FLAGS`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import FloatArray, as_time
from ..errors import InvalidArgumentError
from ..formulation.linearization import rollout
from ..formulation.problem import Contraction, normalized_contraction_row
from ..model import NX, wrap_angle
from ..reference import AugmentedReference, Trajectory
from ..settings import HorizonSettings, check_name, resolve_settings
from ..vehicles.model import VehicleModel
from .base import StepRecord
from .budget import StepClock
from .certify import FallbackReason
from .horizon import Outcome, Plan, RecedingHorizonController
from .nlp import (
    IPOPT_WARM_OPTIONS,
    METHODS,
    STATUS_REASONS,
    fatrop_status,
    horizon_nlp,
    import_casadi,
    nlp_options,
    nlp_rejection,
)
from .stages import Blocked, Stagewise, check_fatrop_options, objective_scale, stage_nlp

#: phases of an NMPC step (no linearization: the NLP keeps the nonlinear model)
NLP_PHASES = ("warm_start", "build", "solve", "certify")

__all__ = ["IPOPT_WARM_OPTIONS", "METHODS", "NLP_PHASES", "NMPC", "STATUS_REASONS", "nlp_rejection"]


class NMPC(RecedingHorizonController):
    """Problem (12) on the nonlinear discrete model, solved by IPOPT, CasADi's SQP or fatrop.

    Parameters
    ----------
    model : VehicleModel
        The controller's (nominal) model, any planar vehicle with ``n >= 3`` thrusters.
    trajectory : Trajectory
        The planar reference.
    settings : HorizonSettings, optional
        The options of (12), shared with :class:`~lmpc_cvx.LMPC`: the same cost (12a),
        bounds (12d) and contraction constraint (12e); ``integrator`` is the prediction model.
        ``R`` is ``n x n`` (a scalar ``R`` is ``R I``); for a vehicle whose thrusts are far from
        the Falcon's 500 N, scale it with the box (e.g. ``R_i ~ 1e-4 (500 / r_i)^2``) so that
        the thrust term weighs as in the paper.
    method : str
        ``"ipopt"`` (interior point, the reference), ``"sqpmethod"`` (CasADi's SQP
        with the exact Hessian and the ``qrqp`` QP solver, the cross-check) or ``"fatrop"``
        (interior point on the stage structure, the same problem in the stage-wise layout).
    solver_options : dict, optional
        Options merged into the ``casadi.nlpsol`` options (nested dictionaries such as
        ``{"ipopt": {"max_iter": 20}}`` or ``{"qpsol_options": {...}}`` are merged key
        by key). Defaults: silent, exact Hessian; IPOPT with MUMPS and ``tol = 1e-8``;
        ``sqpmethod`` with ``tol_pr = tol_du = 1e-8``; fatrop with ``tol = 1e-8`` (fatrop's own
        options under ``"fatrop"``, checked against those fatrop knows). IPOPT's ``tol`` is on
        the NLP scaled by its gradient at the start: on the supply vessel its defaults leave
        the first thrust up to 2 N from the optimum (the Falcon: 8.5e-5 N), and
        ``{"ipopt": {"tol": 1e-10, "acceptable_iter": 0, "nlp_scaling_method": "none"}}``
        within 1.2e-6 N on every preset (docs/performance.md).
    dual_warm_start : bool, optional
        Pass the previous step's multipliers, shifted by one stage, as ``lam_x0`` and
        ``lam_g0``. ``None`` (default): what measured faster for the same answers, i.e.
        yes for IPOPT (4.5 instead of 6.3 iterations per step on the disturbed runs) and
        no for ``sqpmethod`` (about 3.1 iterations either way); fatrop takes no multipliers,
        so ``True`` is refused for it.
    **overrides
        Fields of :class:`~lmpc_cvx.settings.HorizonSettings` given directly; they override
        ``settings``.

    Attributes
    ----------
    method : str
        The NLP method (``backend`` is ``None``: there is no QP backend).
    solver : casadi.Function
        The ``nlpsol`` instance, built once (the warm-started instance for IPOPT).
    cold_solver : casadi.Function
        The instance used without multipliers (``solver`` itself for ``sqpmethod``, fatrop or
        without dual warm start).
    layout : Blocked
        Where the states and thrusts sit in the NLP's variables:
        :class:`~lmpc_cvx.control.stages.Blocked` (IPOPT, ``sqpmethod``) or
        :class:`~lmpc_cvx.control.stages.Stagewise` (fatrop).
    step_function : casadi.Function
        The prediction model ``F(x, w) -> x+`` in the normalized thrusts ``w = (u - c) / r``
        of :attr:`box` (``w = u / u_max`` for a symmetric box): the model's ``step`` with the
        configured integrator.
    plan : Plan or None
        The last accepted solution (states ``x_0 .. x_N`` of the nonlinear prediction and
        thrusts ``u_0 .. u_{N-1}``), or ``None`` (before the first step, after a fallback).
    """

    name = "nmpc"
    backend = None

    def __init__(
        self,
        model: VehicleModel,
        trajectory: Trajectory,
        *,
        settings: HorizonSettings | None = None,
        method: str = "ipopt",
        solver_options: dict[str, Any] | None = None,
        dual_warm_start: bool | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__(model, trajectory, resolve_settings(settings, overrides, "NMPC"))
        check_name("method", method, METHODS)
        if solver_options is not None and not isinstance(solver_options, dict):
            raise InvalidArgumentError(f"solver_options must be a dict or None, got {solver_options!r}")
        if method == "fatrop" and dual_warm_start:
            raise InvalidArgumentError(
                "dual_warm_start: fatrop takes no initial multipliers (CasADi's interface to it ignores "
                "lam_x0 and lam_g0); leave it None or False"
            )
        self.method = method
        self.dual_warm_start = (method == "ipopt") if dual_warm_start is None else bool(dual_warm_start)
        self.solver_options, self.cold_solver_options = nlp_options(method, solver_options, self.dual_warm_start)
        self._build()
        self.reset()

    def __repr__(self) -> str:
        return f"NMPC(method={self.method!r}, horizon={self.horizon}, integrator={self.integrator!r})"

    # --- the NLP, built once ----------------------------------------------------------------
    def _build(self) -> None:
        ca = import_casadi()
        problem = (ca, self.model, self.weights, self.box, self.horizon, self.dt, self.integrator, self.contraction)
        if self.method == "fatrop":  # the same problem, stage by stage (control/stages.py)
            check_fatrop_options(self.solver_options)
            staged = stage_nlp(*problem)
            nlp, self.step_function, bounds, self._gradient = staged.nlp, staged.step, staged.bounds, staged.gradient
            self.solver_options = self.cold_solver_options = {**self.solver_options, "equality": staged.equality}
            self.layout: Blocked = Stagewise(self.horizon, self.n_thrusters)
        else:
            nlp, self.step_function, bounds = horizon_nlp(*problem)
            self.layout = Blocked(self.horizon, self.n_thrusters)
        self._lbx, self._ubx, self._lbg, self._ubg = bounds
        try:
            self.solver = ca.nlpsol("nmpc", self.method, nlp, self.solver_options)
            if self.cold_solver_options is self.solver_options:
                self.cold_solver = self.solver
            else:
                self.cold_solver = ca.nlpsol("nmpc_cold", self.method, nlp, self.cold_solver_options)
        except RuntimeError as exc:
            raise InvalidArgumentError(f"solver_options rejected by casadi.nlpsol({self.method!r}): {exc}") from exc

    # --- the pieces shared with the LMPC ----------------------------------------------------------
    def reset(self) -> None:
        """Forget the previous step's multipliers and plan."""
        super().reset()
        self._lam_x: FloatArray | None = None
        self._lam_g: FloatArray | None = None

    @property
    def solver_name(self) -> str:
        """str: The NLP method, recorded in :attr:`SolverInfo.solver`."""
        return self.method

    def reference_states(self, x: FloatArray, ref: AugmentedReference) -> FloatArray:
        """``x_d,1 .. x_d,N`` with the heading on the branch nearest the measured one, shape ``(N, 6)``.

        ``psi_d,k`` is unwrapped along the horizon and shifted by a multiple of ``2 pi`` so
        that ``psi_d,1`` lies within ``pi`` of the measured ``psi``.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state ``x(t) = [eta, nu]``.
        ref : AugmentedReference
            The reference at ``t_0 .. t_N`` (batched, ``N + 1`` samples).

        Returns
        -------
        ndarray, shape (N, 6)
            The reference states ``x_d,1 .. x_d,N``, the heading continuous in ``k``.
        """
        x_ref = np.array(ref.state[1:], dtype=float)
        # the first stage on the branch nearest the measured heading, then continuous along the
        # horizon (a reference crossing +-pi inside the horizon must not jump by 2 pi)
        psi_d = np.unwrap(x_ref[:, 2])
        x_ref[:, 2] = psi_d + (x[2] + wrap_angle(psi_d[0] - x[2]) - psi_d[0])
        return x_ref

    def parameters(self, x: FloatArray, ref: AugmentedReference, contraction: Contraction) -> FloatArray:
        """The NLP's parameter vector: ``x(t)``, the reference states, (12e)'s row and rhs in ``w``.

        With ``u_0 = c + r w_0``, (12e) ``g (u_0 - h_aux) <= 0`` is ``a w_0 <= b`` with
        ``a = g r / ||g r||`` and ``b = g (h_aux - c) / ||g r||``.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state ``x(t)``, the NLP's ``X_0``.
        ref : AugmentedReference
            The reference at ``t_0 .. t_N`` (batched, ``N + 1`` samples).
        contraction : Contraction
            (12e) at the measured state, ``g (u_0 - h_aux) <= 0``.

        Returns
        -------
        ndarray, shape (6N + n + 7,)
            ``x(t)`` (6), :meth:`reference_states` flattened (``6N``), the unit row ``a`` (``n``)
            and the right-hand side ``b`` (1) of
            :func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`.
        """
        row, rhs = normalized_contraction_row(contraction, self.box)
        return np.concatenate((x, self.reference_states(x, ref).reshape(-1), row, [rhs]))

    def initial_point(self, x_bar: FloatArray, u_bar: FloatArray) -> FloatArray:
        """The NLP variables of a state and thrust trajectory, in the method's layout.

        ``(X_1 .. X_N, W_0 .. W_{N-1})`` for IPOPT and ``sqpmethod``; ``(X_0, W_0, X_1, .., X_N)``
        for fatrop (:class:`~lmpc_cvx.control.stages.Stagewise`).

        Parameters
        ----------
        x_bar : ndarray, shape (N + 1, 6)
            States ``x_bar_0 .. x_bar_N`` (``x_bar_0``, the measured state, is a variable only for fatrop).
        u_bar : ndarray, shape (N, n)
            Thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].

        Returns
        -------
        ndarray, shape ((6 + n) N,) or ((6 + n) N + 6,)
            The states and the normalized thrusts ``w_bar_k = (u_bar_k - c) / r`` (``u_bar_k / u_max``
            for a symmetric box), in the layout's order.
        """
        return self.layout.point(x_bar, self.box.normalize(u_bar))

    def split(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """States ``X_1 .. X_N`` ``(N, 6)`` and thrusts ``u_0 .. u_{N-1}`` ``(N, n)`` [N] of an NLP point.

        Parameters
        ----------
        z : ndarray, shape ((6 + n) N,) or ((6 + n) N + 6,)
            An NLP point in the method's layout (see :meth:`initial_point`).

        Returns
        -------
        states : ndarray, shape (N, 6)
            ``X_1 .. X_N``.
        thrusts : ndarray, shape (N, n)
            ``u_k = c + r W_k`` for ``k = 0 .. N-1`` [N] (``u_max W_k`` for a symmetric box).
        """
        states, w = self.layout.split(z)
        return states, self.box.thrust(w)

    def _shifted_multipliers(self) -> tuple[FloatArray, FloatArray] | None:
        if not self.dual_warm_start or self._lam_x is None or self._lam_g is None:
            return None
        N, nxs = self.horizon, self.horizon * NX

        def shift(v: FloatArray, size: int) -> FloatArray:
            blocks = v.reshape(N, size)
            return np.vstack((blocks[1:], blocks[-1:])).reshape(-1)

        lam_x = np.concatenate((shift(self._lam_x[:nxs], NX), shift(self._lam_x[nxs:], self.n_thrusters)))
        lam_g = np.concatenate((shift(self._lam_g[:nxs], NX), self._lam_g[nxs:]))
        return lam_x, lam_g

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
            The certified thrust [N], inside the thrust box.
        record : StepRecord
            The step's record.
        """
        t = as_time("t", t)
        x = self.model.check_state(x, "x")
        clock = StepClock(None, NLP_PHASES)
        # 1. predict: the reference, (12e) and the backstepping rollout as the initial point
        ref = self.reference(t)
        contraction, h_sat = self.contraction_at(x, t, ref)
        x_bar, u_bar = rollout(self.law, x, ref, self.dt, self.box, self.integrator, first=h_sat)
        clock.lap("warm_start")
        lbx, ubx = self.layout.bounds(self._lbx, self._ubx, x)  # fatrop: X_0 = x(t) through its bounds
        args: dict[str, Any] = {
            "x0": self.initial_point(x_bar, u_bar),
            "lbx": lbx,
            "ubx": ubx,
            "p": self.parameters(x, ref, contraction),
            "lbg": self._lbg,
            "ubg": self._ubg,
        }
        if self.method == "fatrop":  # IPOPT's scaling of the cost, at the initial point (stages.objective_scale)
            args["p"] = np.append(args["p"], 1.0)
            args["p"][-1] = objective_scale(np.asarray(self._gradient(args["x0"], args["p"])).reshape(-1))
        duals = self._shifted_multipliers()
        solver = self.cold_solver
        if duals is not None:
            args["lam_x0"], args["lam_g0"] = duals
            solver = self.solver
        clock.lap("build")
        # 2. solve the NLP
        outcome = self._solve(solver, args, x, ref)
        outcome.warm_started = duals is not None
        clock.lap("solve")
        # 3. certify
        thrust, record = self.conclude(t, outcome, contraction, h_sat, clock.phases, clock.elapsed())
        if record.fallback_reason is not None:
            self.reset()
        return thrust, record

    def _solve(self, solver: Any, args: dict[str, Any], x: FloatArray, ref: AugmentedReference) -> Outcome:
        """Run the NLP solver; any failure, an exception included, is an outcome with a reason."""
        try:
            sol = solver(**args)
            stats = solver.stats()
        except Exception as exc:  # a solver failure never stops the closed loop (Remark 1)
            return Outcome(reason=FallbackReason.SOLVER_ERROR, message=f"{type(exc).__name__}: {exc}", subproblems=1)
        success, status = (
            fatrop_status(stats)
            if self.method == "fatrop"
            else (bool(stats.get("success")), str(stats.get("return_status")))
        )
        outcome = Outcome(status=status, iterations=int(stats.get("iter_count", 0)), subproblems=1)
        outcome.reason = nlp_rejection(success, status)
        z = np.asarray(sol["x"], dtype=float).reshape(-1)
        outcome.objective = float(sol["f"]) / (float(args["p"][-1]) if self.method == "fatrop" else 1.0)
        if not self.box.symmetric:  # the constant N c^T R c of ||c + r w||_R^2, so that it is (12a)
            c = self.box.center
            outcome.objective += self.horizon * float(c @ self.weights.R @ c)
        states, thrusts = self.split(z)
        outcome.thrust = thrusts[0]
        if outcome.reason is None:
            self._lam_x = np.asarray(sol["lam_x"], dtype=float).reshape(-1)
            self._lam_g = np.asarray(sol["lam_g"], dtype=float).reshape(-1)
            outcome.plan = Plan(ref.t.copy(), thrusts, np.vstack((x, states)))
        return outcome
