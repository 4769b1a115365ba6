"""What a user constraint is: the variables it is built from, what building it gives, its protocol."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError
from ..thrust import ThrustBox

__all__ = [
    "PENALTY_FACTOR",
    "STATE_ATOL",
    "THRUST_RTOL",
    "Built",
    "Constraint",
    "HorizonVariables",
    "as_constraint",
    "unique_names",
]


#: The default exact-penalty weight of a soft constraint, per unit of violation, as a multiple of
#: the largest eigenvalue of ``Q + P``: above the multiplier ``2 (Q + P) e`` of a constraint on
#: a state whose error ``e`` is below this many units (m, m/s, rad), so that the soft optimum is
#: the hard one (the L1 penalty is exact) whenever that is feasible.
PENALTY_FACTOR = 10.0
#: A thrust constraint holds to this fraction of the largest thrust: the QP solvers' answers
#: meet their rows to about 1e-7 of the thrusts' scale (OSQP at 1e-7, polished; Clarabel, PIQP).
THRUST_RTOL = 1e-6
#: A state constraint holds to this many of its units (m, m/s, rad/s): the states of the plan
#: follow from the thrusts through the linearized dynamics, to the solvers' 1e-7 accuracy.
STATE_ATOL = 1e-6


@dataclass(frozen=True)
class HorizonVariables:
    """What a constraint is built from: the variables of problem (12) and expressions of the plan.

    Attributes
    ----------
    horizon : int
        ``N``.
    dt : float
        The sampling period [s].
    box : ThrustBox
        The thrust box of (12d).
    weights : Weights
        ``Q``, ``R``, ``P`` of (12a).
    dx : cvxpy.Variable or cvxpy.Expression, shape (N, 6)
        The state deviations from the warm start at stages ``1..N``: variables in the sparse
        form, affine expressions of ``w`` in the condensed one.
    w : cvxpy.Variable, shape (N, n)
        The normalized thrusts ``w_0 .. w_{N-1}`` (``u = c + r w``).
    x : cvxpy.Expression, shape (N + 1, 6)
        The predicted states ``x_0 .. x_N`` = ``[x, y, psi, u, v, r]`` (``x_0`` the measured state).
    u : cvxpy.Expression, shape (N, n)
        The planned thrusts ``u_0 .. u_{N-1}`` [N].
    t : cvxpy.Parameter, shape (N + 1,)
        The times of the stages [s].
    u_prev : cvxpy.Parameter, shape (n,)
        The thrust applied at the previous step [N] (the box's centre at a run's first step).
    """

    horizon: int
    dt: float
    box: ThrustBox
    weights: Any
    dx: Any
    w: Any
    x: Any
    u: Any
    t: Any
    u_prev: Any

    @property
    def eta(self) -> Any:
        """cvxpy.Expression, shape (N + 1, 3): The predicted poses ``(x, y, psi)`` of eq. (1)."""
        return self.x[:, :3]

    @property
    def nu(self) -> Any:
        """cvxpy.Expression, shape (N + 1, 3): The predicted body velocities ``(u, v, r)``."""
        return self.x[:, 3:]


@dataclass
class Built:
    """A constraint added to a problem: its rows, the checks of its hard form and its penalty.

    Attributes
    ----------
    constraints : list of cvxpy.Constraint
        What the problem gets (soft: the rows with their slacks).
    checks : list of cvxpy.Constraint
        The hard form, evaluated on the plan and on the applied thrust (not in the problem).
    penalty : cvxpy.Expression or None
        The exact L1 penalty of a soft constraint (units of (12a)); ``None`` for a hard one.
    update : callable or None
        ``update(first)`` sets the constraint's own parameters before each solve (``first``: a
        run's first step, no thrust applied before it); ``None`` for a constraint without any.
    tolerance : float
        The largest violation of a check that still counts as held (units of the constraint).
    """

    constraints: list[Any]
    checks: list[Any]
    penalty: Any = None
    update: Callable[[bool], None] | None = None
    tolerance: float = 0.0


class Constraint:
    """A user constraint of problem (12): a name, how it is built, how its parameters follow the step.

    Subclasses implement :meth:`build`; one with parameters of its own returns how to set
    them (:attr:`Built.update`, called at every step before the solve). A constraint may be
    built into several problems (the LMPC's and :meth:`lmpc_cvx.LMPC.cvxpy_problem`'s): its
    parameters belong to each build.

    Parameters
    ----------
    name : str
        The constraint's name in the problem and in the step records (a Python identifier).
    """

    def __init__(self, name: str) -> None:
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidArgumentError(f"a constraint's name must be a Python identifier, got {name!r}")
        self.name = name

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"

    def build(self, v: HorizonVariables) -> Built:
        """The constraint in the variables ``v``.

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        Built
            Its rows, checks and penalty.
        """
        raise NotImplementedError


class _Callable(Constraint):
    """A callable ``f(v) -> list of cvxpy constraints``, hard."""

    def __init__(self, function: Callable[[HorizonVariables], Any], name: str) -> None:
        super().__init__(name)
        self.function = function

    def build(self, v: HorizonVariables) -> Built:
        """The callable's constraints (see :meth:`Constraint.build`).

        Parameters
        ----------
        v : HorizonVariables
            The variables of problem (12).

        Returns
        -------
        Built
            The constraints, hard.
        """
        import cvxpy as cp

        rows = self.function(v)
        rows = [rows] if isinstance(rows, cp.constraints.constraint.Constraint) else list(rows)
        for row in rows:
            if not isinstance(row, cp.constraints.constraint.Constraint):
                raise InvalidArgumentError(
                    f"constraint {self.name!r} returned {type(row).__name__}, not a cvxpy constraint"
                )
        return Built(rows, rows, tolerance=THRUST_RTOL * float(np.max(v.box.reach)))


def as_constraint(item: Constraint | Callable[[HorizonVariables], Any], index: int) -> Constraint:
    """A :class:`Constraint` from a ready one or a callable (named ``constraint_<index>`` or by its function).

    Parameters
    ----------
    item : Constraint or callable
        A constraint, or ``f(v) -> list of cvxpy constraints``.
    index : int
        Its position in the list (for the name of an anonymous callable).

    Returns
    -------
    Constraint
        The constraint.

    Raises
    ------
    InvalidArgumentError
        If ``item`` is neither.
    """
    if isinstance(item, Constraint):
        return item
    if callable(item):
        name = getattr(item, "__name__", "")
        return _Callable(item, name if name.isidentifier() and name != "<lambda>" else f"constraint_{index}")
    raise InvalidArgumentError(f"constraints[{index}] must be a Constraint or a callable, got {item!r}")


def unique_names(items: Sequence[Constraint]) -> list[Constraint]:
    """The constraints, checked to have distinct names.

    Parameters
    ----------
    items : sequence of Constraint
        The constraints.

    Returns
    -------
    list of Constraint
        The same, in order.

    Raises
    ------
    InvalidArgumentError
        If two share a name.
    """
    seen: set[str] = set()
    for item in items:
        if item.name in seen:
            raise InvalidArgumentError(f"two constraints are named {item.name!r}: give each its own name=")
        seen.add(item.name)
    return list(items)
