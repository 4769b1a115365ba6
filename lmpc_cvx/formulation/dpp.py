"""Problem (12) at one step as a DPP cvxpy problem, with the user's constraints and costs.

What changes from step to step is a :class:`cvxpy.Parameter`, so the problem is compiled
once (``is_dpp()``) and each step only sets numbers (:meth:`Problem12.fill`):

* the linearization of the dynamics (6) along the warm start: ``A_k``, ``B_k diag(r)`` and
  ``c_k = B_k (c - u_bar_k)`` in the sparse form, the prediction matrix ``G`` and the condensed
  QP's ``H``, ``f`` in the condensed one (:mod:`lmpc_cvx.formulation.dpp_forms`);
* the warm start ``x_bar`` (its row 0 the measured state) and its errors ``e_k`` from the
  reference (7)-(10), which the cost (12a) ``sum ||e_k + dx_k||^2_{W_k} + ||u_k||^2_R`` reads
  (``W_k = Q``, ``W_N = Q + P``);
* the row of (12e) in ``w_0`` (normalized, :func:`~lmpc_cvx.formulation.problem.normalized_contraction_row`);
* the stages' times and the last applied thrust, for the user's constraints
  (:mod:`lmpc_cvx.constraints`);
* the run's cost scale ``s`` (:func:`~lmpc_cvx.formulation.problem.cost_scale`): the objective is
  ``s`` times (12a) up to a constant, as the QP the other backends solve.

Its minimizer is the minimizer of the QP of the same form and step (the tests hold them to the
solvers' tolerance), and with user constraints it is problem (12) with them.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from .._validation import FloatArray
from ..constraints import Built, Constraint, HorizonVariables
from ..errors import InvalidArgumentError
from ..thrust import ThrustBox
from .dpp_forms import Form, form_of, square_root
from .problem import Weights

__all__ = ["Problem12", "StepData", "applied_point", "square_root"]


@dataclass(frozen=True)
class StepData:
    """The numbers of problem (12) at one step, as the pipeline's prepare computed them.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        The stages' times [s].
    x_bar : ndarray, shape (N + 1, 6)
        The warm start (row 0: the measured state).
    row : ndarray, shape (n,)
        (12e) in ``w_0``: ``row . w_0 <= rhs`` (zero when (12e) is off).
    rhs : float
        Its right-hand side (``0`` when (12e) is off).
    scale : float
        The run's cost scale.
    u_prev : ndarray, shape (n,) or None
        The thrust applied at the previous step [N]; ``None`` at a run's first step.
    A : ndarray, shape (N, 6, 6) or None
        ``A_k`` (the sparse form's; else ``None``, as the next three).
    B : ndarray, shape (N, 6, n) or None
        ``B_k diag(r)``: the Jacobian in the normalized thrusts.
    c : ndarray, shape (N, 6) or None
        ``B_k (c - u_bar_k)``.
    error : ndarray, shape (N, 6) or None
        ``e_k``, the warm start's errors at stages ``1..N``.
    H, f : ndarray, shape (nN, nN) and (nN,), or None
        The condensed QP's Hessian and gradient, cost-scaled (a condensed pipeline's; else ``None``).
    G : ndarray, shape (6N, nN) or None
        The prediction matrix: ``dx = G (w - w_bar)`` (a condensed pipeline's; else ``None``).
    w_bar : ndarray, shape (nN,) or None
        The warm start's normalized thrusts (a condensed pipeline's; else ``None``).
    """

    t: FloatArray
    x_bar: FloatArray
    row: FloatArray
    rhs: float
    scale: float
    u_prev: FloatArray | None
    A: FloatArray | None = None
    B: FloatArray | None = None
    c: FloatArray | None = None
    error: FloatArray | None = None
    H: FloatArray | None = None
    f: FloatArray | None = None
    G: FloatArray | None = None
    w_bar: FloatArray | None = None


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
    form : str
        ``"sparse"`` (default: the states are variables) or ``"condensed"`` (the thrusts only;
        filled from a condensed pipeline), :mod:`lmpc_cvx.formulation.dpp_forms`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The problem (``is_dpp()`` is True).
    variables : dict of str to cvxpy.Variable
        ``w`` (N, n), in the sparse form ``dx`` (N, 6), and the slacks of soft user constraints.
    parameters : dict of str to cvxpy.Parameter
        Both forms: ``x_bar`` (N + 1, 6), ``row`` (n,), ``rhs``, ``t`` (N + 1,), ``u_prev`` (n,),
        ``scale``. Sparse: ``A`` (6N, 6) and ``B`` (6N, n) (the ``A_k``, ``B_k diag(r)``
        stacked), ``c`` (N, 6), ``scaled_error`` (N, 6), ``root_scale``. Condensed: ``L``
        (nN (nN + 1) / 2,): the upper triangle of the Hessian's Cholesky factor, ``f`` (nN,), ``G``
        (6N, nN), ``d`` (N, 6). And the user constraints' own.
    expressions : dict of str to cvxpy.Expression
        ``x`` (N + 1, 6): the predicted states, ``u`` (N, n): the planned thrusts [N].
    costs : dict of str to cvxpy.Expression
        (12a) times the cost scale (sparse: ``tracking``, ``effort``; condensed: ``objective``),
        the soft constraints' penalties by constraint name, and the user's costs (``cost_<i>``
        or their function's name).
    constraints : dict of str to list of cvxpy.Constraint
        ``dynamics`` (sparse), ``box``, ``contraction`` (12e) and the user's, by name.
    checks : dict of str to list of cvxpy.Constraint
        The user constraints' hard forms (not in the problem), for :meth:`violations`.
    tolerances : dict of str to float
        The violation up to which each counts as held (:attr:`lmpc_cvx.constraints.Built.tolerance`).
    horizon_variables : HorizonVariables
        What the user's constraints and costs were built from.
    form : SparseForm or CondensedForm
        The form (its points, values and applied points).
    """

    def __init__(
        self,
        horizon: int,
        dt: float,
        weights: Weights,
        box: ThrustBox,
        constraints: Sequence[Constraint] = (),
        costs: Sequence[Callable[[HorizonVariables], Any]] = (),
        form: str = "sparse",
    ) -> None:
        self.horizon, self.box = horizon, box
        self.form: Form = form_of(form, horizon, box)
        terms = self.form.terms(weights)
        p = self.parameters = terms.parameters
        self.variables: dict[str, Any] = dict(terms.variables)
        self.expressions = {"x": terms.x, "u": terms.u}
        self.horizon_variables = v = HorizonVariables(
            horizon, float(dt), box, weights, terms.dx, terms.w, terms.x, terms.u, p["t"], p["u_prev"]
        )
        self.constraints: dict[str, list[Any]] = dict(terms.constraints)
        self.costs: dict[str, Any] = dict(terms.costs)
        self.checks: dict[str, list[Any]] = {}
        self.tolerances: dict[str, float] = {}
        self.user = list(constraints)
        self._updates: list[Callable[[bool], None]] = []
        for item in self.user:
            self._add_constraint(item, v)
        for i, function in enumerate(costs):
            self._add_cost(function, i)
        rows = [row for group in self.constraints.values() for row in group]
        self.problem = cp.Problem(cp.Minimize(sum(self.costs.values())), rows)
        if not self.problem.is_dpp():
            raise InvalidArgumentError(
                "problem (12) with these constraints and costs is not DPP: a constraint multiplies two"
                " parameters or a parameter with a non-affine expression (see cvxpy's DPP rules)"
            )

    def _add_constraint(self, item: Constraint, v: HorizonVariables) -> None:
        if item.name in self.constraints or item.name in self.costs:
            raise InvalidArgumentError(f"constraint name {item.name!r} is taken by problem (12)'s own terms")
        built: Built = item.build(v)
        self.constraints[item.name] = built.constraints
        self.checks[item.name] = built.checks
        self.tolerances[item.name] = built.tolerance
        if built.penalty is not None:
            self.costs[item.name] = self.parameters["scale"] * built.penalty
        if built.update is not None:
            self._updates.append(built.update)
        self.variables.update({var.name(): var for var in _slacks(built)})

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

    def values(self, data: StepData, names: Collection[str] | None = None) -> dict[str, Any]:
        """The values of problem (12)'s own parameters at a step (arrays in the parameters' shapes).

        Parameters
        ----------
        data : StepData
            The step's numbers.
        names : collection of str, optional
            The parameters wanted (default: all; others may be left out).

        Returns
        -------
        dict of str to ndarray or float
            By parameter name.
        """
        return self.form.values(data, names)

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
        """The solution as a point of the form's QP; ``None`` without one.

        Returns
        -------
        ndarray or None
            Sparse: ``(dx_1, .., dx_N, w_0, .., w_{N-1})``; condensed: ``(w_0, .., w_{N-1})``.
        """
        return self.form.point({name: self.variables[name].value for name in ("dx", "w") if name in self.variables})

    def violations(self, z: FloatArray) -> dict[str, float]:
        """The largest violation of each user constraint's hard form at the point ``z``.

        Parameters
        ----------
        z : ndarray
            A point of the form's QP (the parameters set to its step).

        Returns
        -------
        dict of str to float
            Per constraint, ``max(0, row)`` over its rows (units of the constraint: N, m/s, m).
        """
        self.form.set_point(self.variables, z)
        return {
            name: max((float(np.max(c.violation(), initial=0.0)) for c in checks), default=0.0)
            for name, checks in self.checks.items()
        }


def applied_point(problem: Problem12, data: StepData, z: FloatArray, w0: FloatArray) -> FloatArray:
    """The plan ``z`` with its first thrust replaced by ``w0`` and the states predicted again.

    Parameters
    ----------
    problem : Problem12
        The problem (its form).
    data : StepData
        The step's numbers.
    z : ndarray
        The plan, a point of the form's QP.
    w0 : ndarray, shape (n,)
        The normalized applied thrust.

    Returns
    -------
    ndarray
        The point (:meth:`~lmpc_cvx.formulation.dpp_forms.SparseForm.applied`).
    """
    return problem.form.applied(data, z, w0)


def _slacks(built: Built) -> list[Any]:
    """The slack variables of a soft constraint (those of its rows that are not in its checks)."""
    inside = {var.id for row in built.checks for var in row.variables()}
    return [var for row in built.constraints for var in row.variables() if var.id not in inside]
