"""Problem (12) laid out stage by stage, for fatrop, and where the variables sit in either layout.

IPOPT and ``sqpmethod`` solve the NLP of :func:`~lmpc_cvx.control.nlp.horizon_nlp`, whose
variables are blocked (``X_1 .. X_N`` then ``W_0 .. W_{N-1}``) and whose measured state is a
parameter. fatrop, a structure-exploiting interior-point method for optimal control, needs
the stage structure instead (its Riccati recursion runs over the stages), which CasADi's
``structure_detection = "auto"`` reads off the constraint Jacobian: the variables interleaved
``X_0, W_0, X_1, W_1, .., W_{N-1}, X_N``; each stage's constraints starting with its dynamics
``X_{k+1} - F(X_k, W_k) = 0`` (flagged in the ``equality`` option), followed by the stage's
other rows ((12e) at stage 0); and ``X_0`` a variable fixed to the measured state through its
bounds (:func:`stage_nlp`). The cost (12a), the bounds (12d), (12e) and the model are those of
:func:`~lmpc_cvx.control.nlp.horizon_nlp`, term by term: the same problem, another order.

:class:`Blocked` and :class:`Stagewise` say where the states and thrusts of a plan sit in each
layout's variable vector (the initial point, the solution's split, the per-step bounds).
:func:`check_fatrop_options` refuses an option fatrop does not know before the first solve
(CasADi passes them to fatrop only when it solves).
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..errors import InvalidArgumentError
from ..formulation.problem import Weights, stage_weights, thrust_cost
from ..model import NX
from ..thrust import ThrustBox
from ..vehicles.model import VehicleModel
from .nlp import symbolic_step

#: fatrop's options and their kinds (0 real, 1 integer, 2 boolean, 3 string), as the fatrop that
#: CasADi 3.8 ships lists them (``fatrop_ocp_c_option_type``); used when that library cannot be
#: asked directly
FATROP_OPTION_KINDS: dict[str, int] = {
    **dict.fromkeys(("acceptable_iter", "max_soft_resto_iters", "watchdog_trial_iter_max", "max_iter"), 1),
    **dict.fromkeys(("print_level", "watchdog_shortened_iter_trigger", "max_soc", "max_filter_resets"), 1),
    "filter_reset_trigger": 1,
    **dict.fromkeys(("mu_allow_fast_monotone_decrease", "linsol_it_ref", "linsol_perturbed_mode"), 2),
    **dict.fromkeys(("linsol_diagnostic", "linsol_increased_accuracy"), 2),
    **dict.fromkeys(
        (
            "compl_inf_tol mu_superlinear_decrease_power bound_frac barrier_tol_factor lam_max "
            "soft_rest_pd_error_reduction_factor alpha_red_factor obj_max_incr theta_min s_phi tau_min "
            "kappa_c kappa_wplus constr_mult_reset_treshold kappa_wplusem mu_linear_decrease_factor "
            "resto_failure_feasibility_treshold s_theta kappa_wmin bound_push delta_c_stripe delta_wmin "
            "kappa_soc bound_mult_reset_treshold tolerance tol theta_max delta delta_w0 theta_min_fact "
            "tiny_step_tol constr_viol_tol tiny_step_y_tol mu_init eta_phi alpha_min_frac tol_acceptable "
            "gamma_theta gamma_phi theta_max_fact linsol_perturbed_mode_param linsol_lu_fact_tol"
        ).split(),
        0,
    ),
}
_KIND_NAMES = ("a real number", "an integer", "a boolean", "a string")


def _library_kind() -> Any:
    """fatrop's own ``fatrop_ocp_c_option_type`` from the library next to CasADi's, or ``None``."""
    try:
        import casadi

        folder = os.path.dirname(casadi.__file__)
        for name in ("libfatrop.so", "libfatrop.dylib", "fatrop.dll"):
            path = os.path.join(folder, name)
            if os.path.exists(path):
                kind = ctypes.CDLL(path).fatrop_ocp_c_option_type
                kind.argtypes, kind.restype = [ctypes.c_char_p], ctypes.c_int
                return kind
    except (ImportError, OSError, AttributeError):  # pragma: no cover - depends on the build
        pass
    return None  # pragma: no cover - depends on the build


def check_fatrop_options(options: dict[str, Any]) -> None:
    """Refuse fatrop options (the ``"fatrop"`` entry of the ``nlpsol`` options) that fatrop would reject.

    CasADi hands them to fatrop at every solve, where an unknown one is an error, so that a
    misspelt option would make every step fall back; this checks them once, at construction.

    Parameters
    ----------
    options : dict
        The ``casadi.nlpsol`` options of the fatrop solver.

    Raises
    ------
    InvalidArgumentError
        Naming ``solver_options`` and the option, for an option fatrop does not know or a value
        of the wrong kind.
    """
    given = options.get("fatrop", {})
    if not isinstance(given, dict):
        raise InvalidArgumentError(f"solver_options['fatrop'] must be a dict of fatrop options, got {given!r}")
    ask = _library_kind()
    for name, value in given.items():
        kind = int(ask(name.encode())) if ask is not None else FATROP_OPTION_KINDS.get(name, -1)
        if kind < 0:
            raise InvalidArgumentError(f"solver_options: fatrop has no option {name!r}")
        if kind == 0:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, bool, str)[kind - 1]) and (kind != 1 or not isinstance(value, bool))
        if not ok:
            raise InvalidArgumentError(
                f"solver_options: fatrop's option {name!r} must be {_KIND_NAMES[kind]}, got {value!r}"
            )


@dataclass(frozen=True)
class StageProblem:
    """Problem (12) in fatrop's layout, as :func:`stage_nlp` builds it.

    Attributes
    ----------
    nlp : dict
        ``{"x": z, "p": p, "f": s J, "g": constraints}`` for ``casadi.nlpsol``: the cost (12a)
        ``J`` times the objective scale ``s``, the last parameter (:func:`objective_scale`).
    step : casadi.Function
        The discrete model ``F(x, w)`` (:func:`~lmpc_cvx.control.nlp.symbolic_step`).
    gradient : casadi.Function
        ``(z, p) -> grad J``, the unscaled cost's gradient, for :func:`objective_scale`.
    bounds : tuple of ndarray
        ``(lbx, ubx, lbg, ubg)``: the variables' (``X_0`` free until :meth:`Stagewise.bounds`
        fixes it, ``-1 <= W_k <= 1``) and the constraints'.
    equality : list of bool
        Which constraints are equalities (the dynamics), the ``equality`` option of ``nlpsol``.
    """

    nlp: dict[str, Any]
    step: Any
    gradient: Any
    bounds: tuple[FloatArray, FloatArray, FloatArray, FloatArray]
    equality: list[bool]


def objective_scale(gradient: FloatArray) -> float:
    """IPOPT's gradient-based objective scale, ``min(1, 100 / ||grad J||_inf)`` (at least 1e-8).

    IPOPT scales the cost so that its largest gradient entry at the starting point is at most
    100 (``nlp_scaling_method = gradient-based``, ``nlp_scaling_max_gradient = 100``) and applies
    its ``tol`` to the scaled problem; fatrop does not scale, so the fatrop NLP carries the same
    scale as a parameter and fatrop's ``tol`` means what IPOPT's means.

    Parameters
    ----------
    gradient : ndarray
        The unscaled cost's gradient at the initial point.

    Returns
    -------
    float
        The scale ``s`` of the cost.
    """
    largest = float(np.max(np.abs(gradient))) if np.size(gradient) else 0.0
    return 1.0 if not largest > 100.0 else max(100.0 / largest, 1e-8)


def stage_nlp(
    ca: Any,
    model: VehicleModel,
    weights: Weights,
    box: ThrustBox,
    horizon: int,
    dt: float,
    integrator: str,
    contraction: bool,
) -> StageProblem:
    """Problem (12) by multiple shooting, stage by stage (fatrop's layout).

    Variables ``z = (X_0, W_0, X_1, W_1, .., X_{N-1}, W_{N-1}, X_N)``; parameters those of
    :func:`~lmpc_cvx.control.nlp.horizon_nlp` and the objective scale,
    ``p = (x(t), x_d,1 .. x_d,N, a, b, s)`` (``x(t)`` enters through the bounds of ``X_0``,
    :meth:`Stagewise.bounds`); constraints, stage by stage: ``X_{k+1} - F(X_k, W_k) = 0`` and,
    at stage 0 with (12e), ``a W_0 - b <= 0``.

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
    StageProblem
        The NLP, its model, the cost's gradient, the bounds and the ``equality`` flags.
    """
    n, N = box.n, horizon
    p = ca.SX.sym("p", NX + N * NX + n + 2)
    x_ref = [p[NX + k * NX : NX + (k + 1) * NX] for k in range(N)]
    row, rhs = p[NX + N * NX : NX + N * NX + n], p[NX + N * NX + n]
    X = [ca.SX.sym(f"x{k}", NX) for k in range(N + 1)]
    Wv = [ca.SX.sym(f"w{k}", n) for k in range(N)]
    step = symbolic_step(ca, model, box, dt, integrator)
    W = stage_weights(weights, N)
    Rw, q_u = thrust_cost(weights, box, N)  # the thrust term in w, as in horizon_nlp
    cost = 0
    rows: list[Any] = []
    equality: list[bool] = []
    for k in range(N):
        rows.append(X[k + 1] - step(X[k], Wv[k]))
        equality += [True] * NX
        if k == 0 and contraction:
            rows.append(ca.dot(row, Wv[0]) - rhs)
            equality.append(False)
        e = X[k + 1] - x_ref[k]
        cost += ca.dot(e, ca.mtimes(ca.DM(W[k]), e)) + ca.dot(Wv[k], ca.mtimes(ca.DM(Rw), Wv[k]))
        if q_u is not None:
            cost += ca.dot(ca.DM(q_u[k * n : (k + 1) * n]), Wv[k])
    z = ca.vertcat(*[v for k in range(N) for v in (X[k], Wv[k])], X[N])
    layout = Stagewise(N, n)
    lbx, ubx = np.full(layout.size, -np.inf), np.full(layout.size, np.inf)
    lbx[layout.thrusts], ubx[layout.thrusts] = -1.0, 1.0
    lbg = np.array([0.0 if eq else -np.inf for eq in equality])
    nlp = {"x": z, "p": p, "f": p[-1] * cost, "g": ca.vertcat(*rows)}
    gradient = ca.Function("grad_J", [z, p], [ca.gradient(cost, z)])
    return StageProblem(nlp, step, gradient, (lbx, ubx, lbg, np.zeros(len(equality))), equality)


class Blocked:
    """The layout of :func:`~lmpc_cvx.control.nlp.horizon_nlp`: ``(X_1 .. X_N, W_0 .. W_{N-1})``.

    Parameters
    ----------
    horizon : int
        The horizon ``N``.
    n : int
        The number of thrusters.

    Attributes
    ----------
    size : int
        The number of variables, ``(6 + n) N``.
    states : ndarray of int, shape (N, 6)
        The indices of ``X_1 .. X_N``.
    thrusts : ndarray of int, shape (N, n)
        The indices of ``W_0 .. W_{N-1}``.
    """

    def __init__(self, horizon: int, n: int) -> None:
        self.size = horizon * (NX + n)
        self.states = np.arange(horizon * NX).reshape(horizon, NX)
        self.thrusts = horizon * NX + np.arange(horizon * n).reshape(horizon, n)

    def point(self, x_bar: FloatArray, w_bar: FloatArray) -> FloatArray:
        """The variables of the states ``x_bar_0 .. x_bar_N`` and normalized thrusts ``w_bar_0 .. w_bar_{N-1}``.

        Parameters
        ----------
        x_bar : ndarray, shape (N + 1, 6)
            The states (``x_bar_0``, the measured state, is a variable only in :class:`Stagewise`).
        w_bar : ndarray, shape (N, n)
            The normalized thrusts.

        Returns
        -------
        ndarray, shape (size,)
            The NLP point.
        """
        z = np.empty(self.size)
        z[self.states] = x_bar[1:]
        z[self.thrusts] = w_bar
        return z

    def split(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """States ``X_1 .. X_N`` ``(N, 6)`` and normalized thrusts ``W_0 .. W_{N-1}`` ``(N, n)`` of an NLP point.

        Parameters
        ----------
        z : ndarray, shape (size,)
            An NLP point.

        Returns
        -------
        states : ndarray, shape (N, 6)
            ``X_1 .. X_N``.
        thrusts : ndarray, shape (N, n)
            ``W_0 .. W_{N-1}``.
        """
        return z[self.states], z[self.thrusts]

    def bounds(self, lbx: FloatArray, ubx: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The variables' bounds at the measured state ``x`` (here they do not depend on it).

        Parameters
        ----------
        lbx, ubx : ndarray, shape (size,)
            The bounds of the NLP's variables.
        x : ndarray, shape (6,)
            The measured state.

        Returns
        -------
        lbx, ubx : ndarray, shape (size,)
            ``lbx`` and ``ubx`` themselves.
        """
        return lbx, ubx


class Stagewise(Blocked):
    """The layout of :func:`stage_nlp`: ``(X_0, W_0, X_1, W_1, .., W_{N-1}, X_N)``.

    Parameters
    ----------
    horizon : int
        The horizon ``N``.
    n : int
        The number of thrusters.

    Attributes
    ----------
    size : int
        The number of variables, ``(6 + n) N + 6``.
    initial : ndarray of int, shape (6,)
        The indices of ``X_0``, fixed to the measured state by :meth:`bounds`.
    states : ndarray of int, shape (N, 6)
        The indices of ``X_1 .. X_N``.
    thrusts : ndarray of int, shape (N, n)
        The indices of ``W_0 .. W_{N-1}``.
    """

    def __init__(self, horizon: int, n: int) -> None:
        stride = NX + n
        self.size = horizon * stride + NX
        self.initial = np.arange(NX)
        self.states = stride * np.arange(1, horizon + 1)[:, None] + np.arange(NX)
        self.thrusts = stride * np.arange(horizon)[:, None] + NX + np.arange(n)

    def point(self, x_bar: FloatArray, w_bar: FloatArray) -> FloatArray:
        """The variables of the states ``x_bar_0 .. x_bar_N`` and normalized thrusts ``w_bar_0 .. w_bar_{N-1}``.

        Parameters
        ----------
        x_bar : ndarray, shape (N + 1, 6)
            The states, ``x_bar_0`` (the measured state) included.
        w_bar : ndarray, shape (N, n)
            The normalized thrusts.

        Returns
        -------
        ndarray, shape (size,)
            The NLP point.
        """
        z = super().point(x_bar, w_bar)
        z[self.initial] = x_bar[0]
        return z

    def bounds(self, lbx: FloatArray, ubx: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The variables' bounds with ``X_0`` fixed to the measured state ``x`` (copies).

        Parameters
        ----------
        lbx, ubx : ndarray, shape (size,)
            The bounds of the NLP's variables (``X_0`` free).
        x : ndarray, shape (6,)
            The measured state.

        Returns
        -------
        lbx, ubx : ndarray, shape (size,)
            The bounds with ``lbx = ubx = x`` on ``X_0``.
        """
        lower, upper = lbx.copy(), ubx.copy()
        lower[self.initial] = upper[self.initial] = x
        return lower, upper
