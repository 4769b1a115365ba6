"""The CVXPY problems of the ``cvxpy-<solver>`` backends and of their per-step floor.

Both are DPP-compliant parametrized problems (see :mod:`solvers.cvxpy_` for the
formulation): the cost ``0.5 * sum_squares(F @ x) + q @ x`` with ``P = F'F``
(:func:`cost_factor`) and constraints only on the finite sides of the rows and
the variable bounds (:func:`finite_sides`). :class:`ParametrizedQP` is the
backend's problem, one parameter matrix per kind of row side;
:func:`floor_problem` is the smallest problem of a QP's size, one parameter
matrix for all the rows, that :func:`solvers.cvxpy_.floor_calls` solves.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from .errors import NativeSolverError
from .qp import QP

__all__ = ["FloorParameter", "ParametrizedQP", "cost_factor", "finite_sides", "floor_problem", "floor_structure"]


def cost_factor(P: np.ndarray) -> np.ndarray:
    """A square ``F`` with ``F.T @ F == P`` for a symmetric PSD ``P``.

    Cholesky when ``P`` is positive definite, otherwise an eigendecomposition
    with negative eigenvalues (rounding errors of a PSD matrix) set to zero.
    """
    try:
        return np.linalg.cholesky(P).T
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(P)
        return np.sqrt(np.clip(w, 0.0, None))[:, None] * V.T


def finite_sides(qp: QP) -> dict[str, np.ndarray]:
    """The rows and variables constrained on each kind of side, by the backend's constraint keys.

    Parameters
    ----------
    qp : QP
        The problem.

    Returns
    -------
    dict of str to ndarray of int
        ``"A_eq"``: the equality rows; ``"A_u"``, ``"A_l"``: the other rows
        with a finite upper or lower side; ``"x_eq"``: the fixed variables;
        ``"x_u"``, ``"x_l"``: the other variables with a finite upper or lower
        bound. In this order.
    """
    lb, ub = qp.bounds()
    eq, fixed = qp.eq_rows, qp.fixed_vars
    return {
        "A_eq": np.flatnonzero(eq),
        "A_u": np.flatnonzero(np.isfinite(qp.u) & ~eq),
        "A_l": np.flatnonzero(np.isfinite(qp.l) & ~eq),
        "x_eq": np.flatnonzero(fixed),
        "x_u": np.flatnonzero(np.isfinite(ub) & ~fixed),
        "x_l": np.flatnonzero(np.isfinite(lb) & ~fixed),
    }


class ParametrizedQP:
    """The DPP problem of a ``cvxpy-<solver>`` backend for the structure of a QP.

    Parameters
    ----------
    cp : module
        The ``cvxpy`` module.
    qp : QP
        A QP of the structure (its numbers are not loaded: see :meth:`load`).

    Attributes
    ----------
    x : cvxpy.Variable
        The variables.
    problem : cvxpy.Problem
        The problem, with a parameter for every number.

    Raises
    ------
    NativeSolverError
        If the problem is not DPP (an internal error).
    """

    def __init__(self, cp: ModuleType, qp: QP) -> None:
        n = qp.n
        self._sel = finite_sides(qp)
        x = cp.Variable(n, name="x")
        self._F = cp.Parameter((n, n), name="F")
        self._q = cp.Parameter(n, name="q")
        self._mats: dict[str, Any] = {}
        self._rhs: dict[str, Any] = {}
        self._cons: dict[str, Any] = {}
        for key, idx in self._sel.items():
            if idx.size == 0:
                continue
            rhs = self._rhs[key] = cp.Parameter(idx.size, name=f"{key}_rhs")
            if key.startswith("A"):
                mat = self._mats[key] = cp.Parameter((idx.size, n), name=key)
                expr = mat @ x
            else:
                expr = x[idx]
            if key.endswith("eq"):
                self._cons[key] = expr == rhs
            elif key.endswith("u"):
                self._cons[key] = expr <= rhs
            else:
                self._cons[key] = expr >= rhs
        objective = cp.Minimize(0.5 * cp.sum_squares(self._F @ x) + self._q @ x)
        problem = cp.Problem(objective, list(self._cons.values()))
        if not problem.is_dpp():  # pragma: no cover - guards the formulation above
            raise NativeSolverError("internal error: the cvxpy formulation is not DPP")
        self.x, self.problem = x, problem

    def load(self, qp: QP) -> None:
        """Assign the numbers of ``qp`` (of the structure the problem was built for) to the parameters.

        Parameters
        ----------
        qp : QP
            The problem whose numbers to load.
        """
        lb, ub = qp.bounds()
        self._F.value = cost_factor(qp.P_dense())
        self._q.value = qp.q
        A = qp.A_dense()
        sources = {"A_eq": qp.l, "A_u": qp.u, "A_l": qp.l, "x_eq": lb, "x_u": ub, "x_l": lb}
        for key, rhs in self._rhs.items():
            idx = self._sel[key]
            rhs.value = sources[key][idx]
            if key in self._mats:
                self._mats[key].value = A[idx]

    def duals(self, qp: QP) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Row and bound multipliers of the last solve in the sign convention of :mod:`solvers.qp`.

        CVXPY's duals are >= 0 for ``<=`` and ``>=`` constraints and follow
        ``+A'y`` for equalities, so lower sides flip sign.

        Parameters
        ----------
        qp : QP
            The problem solved.

        Returns
        -------
        y, y_bounds : ndarray or None
            ``None`` for both when a constraint has no finite dual value.
        """
        y, y_bounds = np.zeros(qp.m), np.zeros(qp.n)
        for key, con in self._cons.items():
            if con.dual_value is None:
                return None, None
            dual = np.asarray(con.dual_value, dtype=float).reshape(-1)
            if not np.all(np.isfinite(dual)):
                return None, None
            target = y if key.startswith("A") else y_bounds
            target[self._sel[key]] += -dual if key.endswith("_l") else dual
        return y, y_bounds


def floor_structure(qp: QP) -> tuple[Any, ...]:
    """What :func:`floor_problem` is built for: ``(n, m, *finite_sides(qp).values())``.

    Parameters
    ----------
    qp : QP
        The problem.

    Returns
    -------
    tuple
        The sizes and the index arrays of :func:`finite_sides`, in its order.
    """
    return (qp.n, qp.m, *finite_sides(qp).values())


#: A parameter of :func:`floor_problem` and the function that reads its value from a QP.
FloorParameter = tuple[Any, Callable[[QP], np.ndarray]]


def floor_problem(cp: ModuleType, structure: tuple[Any, ...]) -> tuple[Any, Any, list[FloorParameter]]:
    """The smallest DPP problem of a structure: what :func:`solvers.cvxpy_.floor_calls` solves.

    ``n`` variables, the cost ``0.5 |F x|^2 + q'x`` with parameters ``F``
    (``P = F'F``) and ``q``, one parameter matrix for the ``m`` rows of ``A``
    constrained on their finite sides, and the finite variable bounds as
    parameters (one constraint per kind of side).

    Parameters
    ----------
    cp : module
        The ``cvxpy`` module.
    structure : tuple
        :func:`floor_structure` of the QPs.

    Returns
    -------
    x : cvxpy.Variable
        The variables.
    problem : cvxpy.Problem
        The problem.
    params : list of (cvxpy.Parameter, callable)
        Every parameter, with the function that computes its value from a QP.

    Raises
    ------
    NativeSolverError
        If the problem is not DPP (an internal error).
    """
    n, m, rows_eq, rows_u, rows_l, var_eq, var_u, var_l = structure
    x = cp.Variable(n, name="x")
    params: list[FloorParameter] = []

    def parameter(shape: tuple[int, ...], name: str, value: Callable[[QP], np.ndarray]) -> Any:
        par = cp.Parameter(shape, name=name)
        params.append((par, value))
        return par

    F = parameter((n, n), "F", lambda qp: cost_factor(qp.P_dense()))
    q = parameter((n,), "q", lambda qp: qp.q)
    constraints = []
    if m:
        Ax = parameter((m, n), "A", lambda qp: qp.A_dense()) @ x
        for name, rows, side, make in (
            ("b", rows_eq, "l", lambda e, r: e == r),
            ("u", rows_u, "u", lambda e, r: e <= r),
            ("l", rows_l, "l", lambda e, r: e >= r),
        ):
            if rows.size:
                value = functools.partial(_row_sides, side=side, rows=rows)
                constraints.append(make(Ax[rows], parameter((rows.size,), name, value)))
    for name, idx, bound, make in (
        ("x_eq", var_eq, 0, lambda e, r: e == r),
        ("x_u", var_u, 1, lambda e, r: e <= r),
        ("x_l", var_l, 0, lambda e, r: e >= r),
    ):
        if idx.size:
            value = functools.partial(_variable_bounds, which=bound, idx=idx)
            constraints.append(make(x[idx], parameter((idx.size,), name, value)))
    problem = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(F @ x) + q @ x), constraints)
    if not problem.is_dpp():  # pragma: no cover - guards the formulation above
        raise NativeSolverError("internal error: the cvxpy formulation is not DPP")
    return x, problem, params


def _row_sides(qp: QP, side: str, rows: np.ndarray) -> np.ndarray:
    return np.asarray(getattr(qp, side))[rows]


def _variable_bounds(qp: QP, which: int, idx: np.ndarray) -> np.ndarray:
    return qp.bounds()[which][idx]
