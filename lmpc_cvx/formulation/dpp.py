"""Problem (12) at one step as a DPP cvxpy problem, in the sparse form's variables.

The variables are those of :class:`~lmpc_cvx.formulation.sparse.SparseQP`: the state
deviations ``dx_1 .. dx_N`` from the warm start and the normalized thrusts ``w_0 .. w_{N-1}``
(``u_k = c + diag(r) w_k``, :mod:`lmpc_cvx.thrust`). What changes from step to step is a
:class:`cvxpy.Parameter`, so the problem is compiled once (``is_dpp()``) and each step only
sets numbers (:meth:`Problem12.fill`):

* the linearization ``A_k``, ``B_k diag(r)`` and ``c_k = B_k (c - u_bar_k)`` of the
  dynamics (6) along the warm start, ``dx_{k+1} = A_k dx_k + B_k diag(r) w_k + c_k``;
* the warm start ``x_bar`` (its row 0 the measured state) and its errors ``e_k`` from the
  reference (7)-(10), which the cost (12a) ``sum ||e_k + dx_k||^2_{W_k} + ||u_k||^2_R`` reads
  (``W_k = Q``, ``W_N = Q + P``);
* the row of (12e) in ``w_0`` (normalized, :func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`);
* the stages' times and the last applied thrust, for the user's constraints
  (:mod:`lmpc_cvx.constraints`);
* the run's cost scale ``s`` (:func:`~lmpc_cvx.formulation.problem.cost_scale`): the objective is
  ``s`` times (12a) up to a constant, as the QP the other backends solve. DPP allows no product
  of two parameters, so the errors enter as ``sqrt(s) e_k`` (the parameter ``scaled_error``).

Its minimizer is the minimizer of the sparse QP of the same step (the tests hold them to the
solvers' tolerance), and with user constraints it is problem (12) with them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from .._validation import FloatArray
from ..constraints import Built, Constraint, HorizonVariables
from ..errors import InvalidArgumentError
from ..thrust import ThrustBox
from ..vehicles.frames import NX
from .problem import Weights

__all__ = ["Problem12", "StepData", "square_root"]


@dataclass(frozen=True)
class StepData:
    """The numbers of problem (12) at one step, as the pipeline's prepare computed them.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        The stages' times [s].
    x_bar : ndarray, shape (N + 1, 6)
        The warm start (row 0: the measured state).
    A : ndarray, shape (N, 6, 6)
        ``A_k``.
    B : ndarray, shape (N, 6, n)
        ``B_k diag(r)``: the Jacobian in the normalized thrusts.
    c : ndarray, shape (N, 6)
        ``B_k (c - u_bar_k)``.
    error : ndarray, shape (N, 6)
        ``e_k``, the warm start's errors at stages ``1..N``.
    row : ndarray, shape (n,)
        (12e) in ``w_0``: ``row . w_0 <= rhs`` (zero when (12e) is off).
    rhs : float
        Its right-hand side (``0`` when (12e) is off).
    scale : float
        The run's cost scale.
    u_prev : ndarray, shape (n,) or None
        The thrust applied at the previous step [N]; ``None`` at a run's first step.
    """

    t: FloatArray
    x_bar: FloatArray
    A: FloatArray
    B: FloatArray
    c: FloatArray
    error: FloatArray
    row: FloatArray
    rhs: float
    scale: float
    u_prev: FloatArray | None


def square_root(W: FloatArray) -> FloatArray:
    """``L`` with ``L' L = W`` for a symmetric positive semidefinite ``W`` (from its eigenvalues).

    Parameters
    ----------
    W : ndarray, shape (m, m)
        The weight.

    Returns
    -------
    ndarray, shape (m, m)
        ``diag(sqrt(max(lambda, 0))) V'``.
    """
    lam, V = np.linalg.eigh(0.5 * (W + W.T))
    return np.sqrt(np.maximum(lam, 0.0))[:, None] * V.T


class Problem12:
    """Problem (12) with its constraints and costs as named cvxpy expressions.

    Parameters
    ----------
    horizon : int
        ``N``.
    dt : float
        The sampling period [s].
    weights : Weights
        ``Q``, ``R``, ``P`` of (12a).
    box : ThrustBox
        The thrust box of (12d).
    constraints : sequence of Constraint
        The user's constraints (:mod:`lmpc_cvx.constraints`).
    costs : sequence of callable
        The user's cost terms: ``f(v) -> cvxpy expression`` (convex, in units of (12a), without
        parameters of its own), for ``v`` the :class:`~lmpc_cvx.constraints.HorizonVariables`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The problem (``is_dpp()`` is True).
    variables : dict of str to cvxpy.Variable
        ``dx`` (N, 6) and ``w`` (N, n), and the slacks of soft user constraints.
    parameters : dict of str to cvxpy.Parameter
        ``A`` (6N, 6) and ``B`` (6N, n) (the ``A_k``, ``B_k diag(r)`` stacked), ``c`` (N, 6),
        ``x_bar`` (N + 1, 6), ``scaled_error`` (N, 6), ``row`` (n,), ``rhs``, ``t`` (N + 1,),
        ``u_prev`` (n,), ``scale`` and ``root_scale``; and the user constraints' own.
    expressions : dict of str to cvxpy.Expression
        ``x`` (N + 1, 6): the predicted states, ``u`` (N, n): the planned thrusts [N].
    costs : dict of str to cvxpy.Expression
        ``tracking``, ``effort`` (each times the cost scale), the soft constraints' penalties
        by constraint name, and the user's costs (``cost_<i>`` or their function's name).
    constraints : dict of str to list of cvxpy.Constraint
        ``dynamics``, ``box``, ``contraction`` (12e) and the user's, by name.
    checks : dict of str to list of cvxpy.Constraint
        The user constraints' hard forms (not in the problem), for :meth:`violations`.
    tolerances : dict of str to float
        The violation up to which each counts as held (:attr:`lmpc_cvx.constraints.Built.tolerance`).
    horizon_variables : HorizonVariables
        What the user's constraints and costs were built from.
    """

    def __init__(
        self,
        horizon: int,
        dt: float,
        weights: Weights,
        box: ThrustBox,
        constraints: Sequence[Constraint] = (),
        costs: Sequence[Callable[[HorizonVariables], Any]] = (),
    ) -> None:
        N, n = horizon, box.n
        self.horizon, self.box = N, box
        dx, w = cp.Variable((N, NX), name="dx"), cp.Variable((N, n), name="w")
        p = self.parameters = _parameters(N, n)
        x = p["x_bar"] + cp.vstack([np.zeros((1, NX)), dx])
        u = cp.multiply(w, np.broadcast_to(box.radius, (N, n))) + np.broadcast_to(box.center, (N, n))
        self.variables: dict[str, Any] = {"dx": dx, "w": w}
        self.expressions = {"x": x, "u": u}
        self.horizon_variables = v = HorizonVariables(N, float(dt), box, weights, dx, w, x, u, p["t"], p["u_prev"])
        self.constraints: dict[str, list[Any]] = {
            "dynamics": _dynamics(N, dx, w, p),
            "box": [w <= 1.0, w >= -1.0],
            "contraction": [p["row"] @ w[0] <= p["rhs"]],
        }
        self.costs = _costs(N, weights, box, dx, w, p)
        self.checks: dict[str, list[Any]] = {}
        self.tolerances: dict[str, float] = {}
        self.user = list(constraints)
        self._updates: list[Callable[[bool], None]] = []
        for item in self.user:
            if item.name in self.constraints or item.name in self.costs:
                raise InvalidArgumentError(f"constraint name {item.name!r} is taken by problem (12)'s own terms")
            built: Built = item.build(v)
            self.constraints[item.name] = built.constraints
            self.checks[item.name] = built.checks
            self.tolerances[item.name] = built.tolerance
            if built.penalty is not None:
                self.costs[item.name] = p["scale"] * built.penalty
            if built.update is not None:
                self._updates.append(built.update)
            self.variables.update({var.name(): var for var in _slacks(built)})
        for i, function in enumerate(costs):
            self._add_cost(function, i)
        rows = [row for group in self.constraints.values() for row in group]
        self.problem = cp.Problem(cp.Minimize(sum(self.costs.values())), rows)
        if not self.problem.is_dpp():
            raise InvalidArgumentError(
                "problem (12) with these constraints and costs is not DPP: a constraint multiplies two"
                " parameters or a parameter with a non-affine expression (see cvxpy's DPP rules)"
            )

    def _add_cost(self, function: Callable[[HorizonVariables], Any], i: int) -> None:
        if not callable(function):
            raise InvalidArgumentError(f"costs[{i}] must be a callable f(v) -> cvxpy expression, got {function!r}")
        name = getattr(function, "__name__", "")
        name = name if name.isidentifier() and name != "<lambda>" and name not in self.costs else f"cost_{i}"
        term = function(self.horizon_variables)
        if not isinstance(term, cp.Expression) or term.size != 1 or not term.is_convex():
            raise InvalidArgumentError(f"cost {name!r} must return a scalar convex cvxpy expression, got {term!r}")
        if term.parameters():
            raise InvalidArgumentError(
                f"cost {name!r} has parameters of its own: it is multiplied by the run's cost scale, a parameter,"
                " and DPP allows no product of two parameters"
            )
        self.costs[name] = self.parameters["scale"] * term

    # --- a step's numbers -----------------------------------------------------------------------
    def fill(self, data: StepData) -> None:
        """Set the parameters from a step's numbers, and the user constraints' own.

        Parameters
        ----------
        data : StepData
            The step's numbers.
        """
        for name, value in self.values(data).items():
            self.parameters[name].value = value
        self.update_user(data.u_prev is None)

    def values(self, data: StepData) -> dict[str, Any]:
        """The values of problem (12)'s own parameters at a step (arrays in the parameters' shapes).

        Parameters
        ----------
        data : StepData
            The step's numbers.

        Returns
        -------
        dict of str to ndarray or float
            By parameter name.
        """
        N, n = self.horizon, self.box.n
        root = float(np.sqrt(data.scale))
        return {
            "A": data.A.reshape(N * NX, NX),
            "B": data.B.reshape(N * NX, n),
            "c": data.c,
            "x_bar": data.x_bar,
            "scaled_error": root * data.error,
            "row": data.row,
            "rhs": data.rhs,
            "t": data.t,
            "u_prev": self.box.center.copy() if data.u_prev is None else data.u_prev,
            "scale": float(data.scale),
            "root_scale": root,
        }

    def update_user(self, first: bool) -> None:
        """Set the user constraints' own parameters (:attr:`lmpc_cvx.constraints.Built.update`).

        Parameters
        ----------
        first : bool
            Whether this is a run's first step (no thrust applied before it).
        """
        for update in self._updates:
            update(first)

    def point(self) -> FloatArray | None:
        """The solution as a point of the sparse QP, ``(dx_1, .., dx_N, w_0, .., w_{N-1})``; ``None`` without one.

        Returns
        -------
        ndarray, shape ((6 + n) N,) or None
            The point.
        """
        dx, w = self.variables["dx"].value, self.variables["w"].value
        if dx is None or w is None:
            return None
        return np.concatenate((np.ravel(dx), np.ravel(w))).astype(float)

    def violations(self, z: FloatArray) -> dict[str, float]:
        """The largest violation of each user constraint's hard form at the point ``z``.

        Parameters
        ----------
        z : ndarray, shape ((6 + n) N,)
            A point of the sparse QP.

        Returns
        -------
        dict of str to float
            Per constraint, ``max(0, row)`` over its rows (units of the constraint: N, m/s, m).
        """
        N, n = self.horizon, self.box.n
        self.variables["dx"].value = z[: N * NX].reshape(N, NX)
        self.variables["w"].value = z[N * NX :].reshape(N, n)
        return {
            name: max((float(np.max(c.violation(), initial=0.0)) for c in checks), default=0.0)
            for name, checks in self.checks.items()
        }


def applied_point(data: StepData, z: FloatArray, w0: FloatArray) -> FloatArray:
    """The plan ``z`` with its first thrust replaced by ``w0`` and the states predicted again.

    The states follow the linearized dynamics of the step, ``dx_{k+1} = A_k dx_k + B_k diag(r)
    w_k + c_k``, from ``dx_0 = 0``: the plan's later thrusts applied after ``w0``.

    Parameters
    ----------
    data : StepData
        The step's numbers.
    z : ndarray, shape ((6 + n) N,)
        The plan, a point of the sparse QP.
    w0 : ndarray, shape (n,)
        The normalized applied thrust.

    Returns
    -------
    ndarray, shape ((6 + n) N,)
        The point.
    """
    N = data.A.shape[0]
    out = z.copy()
    w = out[N * NX :].reshape(N, -1)
    w[0] = w0
    dx = out[: N * NX].reshape(N, NX)
    previous = np.zeros(NX)
    for k in range(N):
        previous = dx[k] = data.A[k] @ previous + data.B[k] @ w[k] + data.c[k]
    return out


def _parameters(N: int, n: int) -> dict[str, Any]:
    """The parameters of problem (12) (see :class:`Problem12`), zero-valued."""
    shapes: dict[str, tuple[int, ...]] = {
        "A": (N * NX, NX),
        "B": (N * NX, n),
        "c": (N, NX),
        "x_bar": (N + 1, NX),
        "scaled_error": (N, NX),
        "row": (n,),
        "rhs": (),
        "t": (N + 1,),
        "u_prev": (n,),
    }
    p = {name: cp.Parameter(shape, name=name, value=np.zeros(shape)) for name, shape in shapes.items()}
    p["scale"] = cp.Parameter(name="scale", nonneg=True, value=1.0)
    p["root_scale"] = cp.Parameter(name="root_scale", nonneg=True, value=1.0)
    return p


def _dynamics(N: int, dx: Any, w: Any, p: dict[str, Any]) -> list[Any]:
    """``dx_{k+1} = A_k dx_k + B_k diag(r) w_k + c_k`` with ``dx_0 = 0`` (the rows of ``dx`` are stages 1..N)."""
    A, B, c = p["A"], p["B"], p["c"]
    rows = [dx[0] == B[0:NX] @ w[0] + c[0]]
    for k in range(1, N):
        block = slice(k * NX, (k + 1) * NX)
        rows.append(dx[k] == A[block] @ dx[k - 1] + B[block] @ w[k] + c[k])
    return rows


def _costs(N: int, weights: Weights, box: ThrustBox, dx: Any, w: Any, p: dict[str, Any]) -> dict[str, Any]:
    """(12a) times the cost scale: ``tracking`` (the states') and ``effort`` (the thrusts')."""
    LQ, LQP, LR = square_root(weights.Q), square_root(weights.Q + weights.P), square_root(weights.R)
    errors = p["scaled_error"] + p["root_scale"] * dx  # sqrt(s) (e_k + dx_k)
    tracking = cp.sum_squares(errors[N - 1 :] @ LQP.T)
    if N > 1:
        tracking = cp.sum_squares(errors[: N - 1] @ LQ.T) + tracking
    thrust = cp.multiply(w, np.broadcast_to(box.radius, w.shape)) + np.broadcast_to(box.center, w.shape)
    effort = cp.sum_squares((p["root_scale"] * thrust) @ LR.T)
    return {"tracking": tracking, "effort": effort}


def _slacks(built: Built) -> list[Any]:
    """The slack variables of a soft constraint (those of its rows that are not in its checks)."""
    inside = {var.id for row in built.checks for var in row.variables()}
    return [var for row in built.constraints for var in row.variables() if var.id not in inside]
