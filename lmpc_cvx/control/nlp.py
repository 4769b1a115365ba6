"""The NLP of the nonlinear MPC reference in CasADi: its options, its model, its problem, its statuses.

What :class:`~lmpc_cvx.control.nmpc.NMPC` builds once and reads at every step: the solver
options (IPOPT's and ``sqpmethod``'s defaults merged with the user's, :func:`nlp_options`), the
discrete model ``F(x, w)`` in the normalized thrusts (:func:`symbolic_step`), the
multiple-shooting problem of (12) with its bounds (:func:`horizon_nlp`), and the fallback reason
of each return status (:func:`nlp_rejection`). CasADi is imported when a controller is built
(:func:`import_casadi`), not with this module.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import FloatArray
from ..errors import InvalidArgumentError
from ..formulation.problem import Weights, stage_weights, thrust_cost
from ..model import NX
from ..thrust import ThrustBox
from ..vehicles.model import VehicleModel
from ..vehicles.symbolic import symbolic_dynamics
from .certify import FallbackReason

#: NLP methods: IPOPT (interior point, the reference), CasADi's SQP (the cross-check) and fatrop
#: (interior point exploiting the stage structure, on the stage-wise layout of
#: :func:`~lmpc_cvx.control.stages.stage_nlp`)
METHODS: tuple[str, ...] = ("ipopt", "sqpmethod", "fatrop")

#: fatrop's return flags (``IpSolverReturnFlag`` of the fatrop CasADi 3.8 ships, in its order:
#: CasADi reports the flag as the integer ``stats()["fatrop"]["return_flag"]``), the statuses
#: recorded for its steps (:func:`fatrop_status`)
FATROP_FLAGS: tuple[str, ...] = (
    "Success",
    "MaxIterExceeded",
    "StopAtAcceptablePoint",
    "LocalInfeasibility",
    "LineSearchFailed",
    "ErrorInStepComputation",
    "Unknown",
)
#: the status of a fatrop solve that ended in an exception inside fatrop (its C interface's -1)
FATROP_EXCEPTION = "Fatrop_Exception"

#: The fallback reason of every return status of IPOPT 3.14, CasADi's sqpmethod and fatrop
#: (``None``: solved). A status missing from the table (a newer solver) counts as not solved.
STATUS_REASONS: dict[str, str | None] = {
    "Solve_Succeeded": None,
    "Solved_To_Acceptable_Level": None,
    "Feasible_Point_Found": FallbackReason.NOT_SOLVED,
    "Infeasible_Problem_Detected": FallbackReason.INFEASIBLE,
    "Search_Direction_Becomes_Too_Small": FallbackReason.NOT_SOLVED,
    "Diverging_Iterates": FallbackReason.NOT_SOLVED,
    "User_Requested_Stop": FallbackReason.NOT_SOLVED,
    "Maximum_Iterations_Exceeded": FallbackReason.NOT_SOLVED,
    "Maximum_CpuTime_Exceeded": FallbackReason.NOT_SOLVED,
    "Maximum_WallTime_Exceeded": FallbackReason.NOT_SOLVED,
    "Restoration_Failed": FallbackReason.NOT_SOLVED,
    "Non_Regular_Sensitivities": FallbackReason.NOT_SOLVED,
    "Error_In_Step_Computation": FallbackReason.SOLVER_ERROR,
    "Not_Enough_Degrees_Of_Freedom": FallbackReason.SOLVER_ERROR,
    "Invalid_Problem_Definition": FallbackReason.SOLVER_ERROR,
    "Invalid_Option": FallbackReason.SOLVER_ERROR,
    "Invalid_Number_Detected": FallbackReason.SOLVER_ERROR,
    "Unrecoverable_Exception": FallbackReason.SOLVER_ERROR,
    "NonIpopt_Exception_Thrown": FallbackReason.SOLVER_ERROR,
    "Insufficient_Memory": FallbackReason.SOLVER_ERROR,
    "Internal_Error": FallbackReason.SOLVER_ERROR,
    # fatrop (FATROP_FLAGS): its acceptable point is solved, as IPOPT's is
    "Success": None,
    "StopAtAcceptablePoint": None,
    "MaxIterExceeded": FallbackReason.NOT_SOLVED,
    "LocalInfeasibility": FallbackReason.INFEASIBLE,
    "LineSearchFailed": FallbackReason.NOT_SOLVED,
    "ErrorInStepComputation": FallbackReason.SOLVER_ERROR,
    "Unknown": FallbackReason.NOT_SOLVED,
    FATROP_EXCEPTION: FallbackReason.SOLVER_ERROR,
}


def _ipopt_defaults() -> dict[str, Any]:
    """IPOPT as shipped, silenced: exact Hessian, MUMPS, ``tol = 1e-8`` (its default)."""
    return {
        "print_time": False,
        "error_on_fail": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",  # no banner
            "tol": 1e-8,
            "hessian_approximation": "exact",
            "linear_solver": "mumps",
            # IPOPT relaxes every bound by 1e-8 (relative) by default, so its answer can exceed
            # the thrust box by ~5e-6 N and (12e) by ~1e-8; clipping that back onto the box can
            # leave (12e) violated beyond certify's 1e-9, which costs a fallback. With 0 the
            # interior-point iterates stay inside the original bounds (measured on the four
            # paper scenarios: 0 repairs and 0 fallbacks instead of 20-213 repairs and 1-2
            # fallbacks per run, at the same speed).
            "bound_relax_factor": 0.0,
        },
    }


#: IPOPT options of the warm-started solver (previous multipliers available). IPOPT reads
#: lam_x0/lam_g0 only with warm_start_init_point; with its default mu_init = 0.1 that is
#: slower than IPOPT's own initialization (8.2-8.4 iterations per step instead of 6.3 on the
#: disturbed runs), with mu_init = 1e-4 it is faster (4.5-4.7) for the same answers.
IPOPT_WARM_OPTIONS: dict[str, Any] = {"warm_start_init_point": "yes", "mu_init": 1e-4}


def _sqpmethod_defaults() -> dict[str, Any]:
    """CasADi's SQP with the exact Hessian and the QRQP active-set QP solver that ships with it."""
    return {
        "print_time": False,
        "error_on_fail": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "hessian_approximation": "exact",
        "tol_pr": 1e-8,
        "tol_du": 1e-8,
        "max_iter": 100,
        "qpsol": "qrqp",
        "qpsol_options": {
            "print_iter": False,
            "print_header": False,
            "print_info": False,
            "error_on_fail": False,
        },
    }


def _fatrop_defaults() -> dict[str, Any]:
    """fatrop on the stage-wise layout, silenced, to IPOPT's tolerance (``tol = 1e-8``, fatrop's default).

    ``structure_detection = "auto"`` reads the stages off the constraint Jacobian; it needs the
    ``equality`` flags of the constraints, which the NMPC adds with its problem
    (:func:`~lmpc_cvx.control.stages.stage_nlp`).
    """
    return {
        "print_time": False,
        "error_on_fail": False,
        "structure_detection": "auto",
        "fatrop": {"print_level": 0, "tol": 1e-8},
    }


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``extra``, merging nested dictionaries (``ipopt``, ``qpsol_options``)."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _nested(options: dict[str, Any]) -> dict[str, Any]:
    """CasADi's dotted option names (``"ipopt.tol"``) as nested dictionaries (``{"ipopt": {"tol": ..}}``)."""
    out: dict[str, Any] = {}
    for key, value in options.items():
        if not isinstance(key, str):
            raise InvalidArgumentError(f"solver_options keys must be strings, got {key!r}")
        head, dot, rest = key.partition(".")
        if dot:
            out = _merge(out, {head: _nested({rest: value})})
        elif isinstance(value, dict):
            out = _merge(out, {key: _nested(value)})
        else:
            out[key] = value
    return out


def import_casadi() -> Any:
    """CasADi, imported on first use (an ``ImportError`` naming the pip extra when it is missing).

    Returns
    -------
    module
        The ``casadi`` module.
    """
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the nonlinear MPC needs CasADi with IPOPT: pip install 'lmpc-cvx[nmpc]' (casadi>=3.6)"
        ) from exc
    return casadi


def nlp_options(
    method: str, solver_options: dict[str, Any] | None, dual_warm_start: bool
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``casadi.nlpsol`` options of the warm-started and of the cold solver.

    Parameters
    ----------
    method : str
        ``"ipopt"``, ``"sqpmethod"`` or ``"fatrop"``.
    solver_options : dict or None
        The user's options, merged into the defaults key by key (CasADi's dotted names such
        as ``"ipopt.tol"`` are nested first).
    dual_warm_start : bool
        Whether the warm solver gets the previous step's multipliers (IPOPT: with
        :data:`IPOPT_WARM_OPTIONS`; fatrop takes none, see :class:`~lmpc_cvx.control.nmpc.NMPC`).

    Returns
    -------
    warm : dict
        The options of the solver used with multipliers (``cold`` itself when there is no
        second instance).
    cold : dict
        The options of the solver used without them: IPOPT's own initialization.
    """
    user = _nested(solver_options or {})
    if method == "ipopt":
        # cold: IPOPT's own initialization (first step, after a reset or a fallback);
        # warm: the previous multipliers, shifted (every other step)
        cold = _merge(_ipopt_defaults(), user)
        if isinstance(cold.get("ipopt"), dict):
            cold["ipopt"] = {k: v for k, v in cold["ipopt"].items() if k != "warm_start_init_point"}
        if dual_warm_start:
            return _merge(_merge(_ipopt_defaults(), {"ipopt": IPOPT_WARM_OPTIONS}), user), cold
        return cold, cold
    if method == "fatrop":
        options = _merge(_fatrop_defaults(), user)
        return options, options
    defaults = _sqpmethod_defaults()
    if user.get("qpsol", "qrqp") != "qrqp":  # the print options are QRQP's
        defaults["qpsol_options"] = {"error_on_fail": False}
    options = _merge(defaults, user)
    return options, options


def symbolic_step(ca: Any, model: VehicleModel, box: ThrustBox, dt: float, integrator: str) -> Any:
    """``F(x, w)``: the model's ``step`` with the thrust ``c + r w``, as a CasADi function.

    Parameters
    ----------
    ca : module
        The ``casadi`` module.
    model : VehicleModel
        The prediction model (its CasADi form, :func:`~lmpc_cvx.vehicles.symbolic.symbolic_dynamics`).
    box : ThrustBox
        The thrust box: center ``c`` and half-widths ``r`` of the normalized thrusts.
    dt : float
        The sampling period [s].
    integrator : str
        ``"euler"`` or ``"rk4"``.

    Returns
    -------
    casadi.Function
        ``F(x, w) -> x_next``.
    """
    x = ca.SX.sym("x", NX)
    w = ca.SX.sym("w", box.n)
    if box.symmetric:  # c = 0: the thrust is r w (r = u_max), the Falcon's expression as it was
        thrust = w * ca.DM(box.radius)
    else:
        thrust = ca.DM(box.center) + w * ca.DM(box.radius)
    tau = ca.mtimes(ca.DM(model.B), thrust)

    def f(s: Any) -> Any:
        return symbolic_dynamics(model, s, tau)

    if integrator == "euler":
        x_next = x + dt * f(x)
    else:
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x_next = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("F", [x, w], [x_next], ["x", "w"], ["x_next"])


def horizon_nlp(
    ca: Any,
    model: VehicleModel,
    weights: Weights,
    box: ThrustBox,
    horizon: int,
    dt: float,
    integrator: str,
    contraction: bool,
) -> tuple[dict[str, Any], Any, tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """Problem (12) by multiple shooting, in CasADi's form, its model and the bounds of its variables and constraints.

    Variables ``z = (X_1 .. X_N, W_0 .. W_{N-1})``; parameters ``p = (x(t), x_d,1 .. x_d,N, a, b)``
    (the measured state, the reference states and (12e)'s normalized row and right-hand side);
    ``X_{k+1} = F(X_k, W_k)`` with ``F`` of :func:`symbolic_step`.

    Parameters
    ----------
    ca : module
        The ``casadi`` module.
    model : VehicleModel
        The prediction model.
    weights : Weights
        ``Q``, ``R`` and ``P`` of (12a).
    box : ThrustBox
        The thrust box.
    horizon : int
        The horizon ``N``.
    dt : float
        The sampling period [s].
    integrator : str
        ``"euler"`` or ``"rk4"``.
    contraction : bool
        Whether (12e) is a constraint.

    Returns
    -------
    nlp : dict
        ``{"x": z, "p": p, "f": cost, "g": constraints}`` for ``casadi.nlpsol``.
    step : casadi.Function
        The discrete model ``F(x, w)``.
    bounds : tuple of ndarray
        ``(lbx, ubx, lbg, ubg)``: the variables' (free states, ``-1 <= W_k <= 1``) and the
        constraints' (the dynamics' equalities and, with (12e), ``a W_0 - b <= 0``).
    """
    n = box.n
    N, nxs, nws = horizon, horizon * NX, horizon * n
    z = ca.SX.sym("z", nxs + nws)
    p = ca.SX.sym("p", NX + nxs + n + 1)
    x0 = p[:NX]
    x_ref = [p[NX + k * NX : NX + (k + 1) * NX] for k in range(N)]
    row = p[NX + nxs : NX + nxs + n]
    rhs = p[NX + nxs + n]
    X = [x0] + [z[k * NX : (k + 1) * NX] for k in range(N)]
    Wv = [z[nxs + k * n : nxs + (k + 1) * n] for k in range(N)]

    step = symbolic_step(ca, model, box, dt, integrator)
    W = stage_weights(weights, N)
    # ||c + r w||_R^2 = w^T Rw w + q_u^T w + const (q_u is None for a symmetric box, c = 0)
    Rw, q_u = thrust_cost(weights, box, N)
    cost = 0
    residuals = []
    for k in range(N):
        residuals.append(X[k + 1] - step(X[k], Wv[k]))
        e = X[k + 1] - x_ref[k]
        cost += ca.dot(e, ca.mtimes(ca.DM(W[k]), e)) + ca.dot(Wv[k], ca.mtimes(ca.DM(Rw), Wv[k]))
        if q_u is not None:
            cost += ca.dot(ca.DM(q_u[k * n : (k + 1) * n]), Wv[k])
    constraints = list(residuals)
    lbg = [0.0] * nxs
    ubg = [0.0] * nxs
    if contraction:
        constraints.append(ca.dot(row, Wv[0]) - rhs)
        lbg.append(-np.inf)
        ubg.append(0.0)
    nlp = {"x": z, "p": p, "f": cost, "g": ca.vertcat(*constraints)}
    lbx = np.concatenate((np.full(nxs, -np.inf), -np.ones(nws)))
    ubx = np.concatenate((np.full(nxs, np.inf), np.ones(nws)))
    return nlp, step, (lbx, ubx, np.array(lbg), np.array(ubg))


def fatrop_status(stats: dict[str, Any]) -> tuple[bool, str]:
    """Whether a fatrop solve succeeded and its status, a name of :data:`FATROP_FLAGS`, from its ``stats()``.

    CasADi's ``success`` and ``return_status`` of fatrop say only converged (0) or not (1), or an
    exception in fatrop (-1, :data:`FATROP_EXCEPTION`); the reason is fatrop's return flag.

    Parameters
    ----------
    stats : dict
        The solver's ``stats()``.

    Returns
    -------
    success : bool
        Whether the status counts as solved in :data:`STATUS_REASONS` (fatrop's acceptable point
        too, as IPOPT's).
    status : str
        The status.
    """
    if stats.get("return_status") == -1:
        return False, FATROP_EXCEPTION
    flag = (stats.get("fatrop") or {}).get("return_flag")
    if not isinstance(flag, int) or not 0 <= flag < len(FATROP_FLAGS):
        return False, f"return_flag {flag}"
    status = FATROP_FLAGS[flag]
    return STATUS_REASONS.get(status, FallbackReason.NOT_SOLVED) is None, status


def nlp_rejection(success: bool, status: str) -> str | None:
    """The fallback reason of an NLP solver's outcome (:data:`STATUS_REASONS`), or ``None``.

    Parameters
    ----------
    success : bool
        CasADi's ``success`` flag.
    status : str
        The solver's return status.

    Returns
    -------
    str or None
        The fallback reason; ``None`` when the solver succeeded.
    """
    if success:
        return None
    reason = STATUS_REASONS.get(status, FallbackReason.NOT_SOLVED)
    return FallbackReason.NOT_SOLVED if reason is None else reason
