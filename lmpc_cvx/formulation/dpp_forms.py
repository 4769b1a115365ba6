"""The two forms of problem (12) as cvxpy terms: the sparse form's and the condensed form's.

Both have the normalized thrusts ``w`` (N, n) as a variable (``u_k = c + diag(r) w_k``,
:mod:`lmpc_cvx.thrust`), the box (12d) ``-1 <= w <= 1`` and (12e) on ``w_0``; they differ in how
the states enter:

* **sparse** (:class:`~lmpc_cvx.formulation.sparse.SparseQP`): the state deviations ``dx``
  (N, 6) from the warm start are variables, tied to ``w`` by the linearized dynamics
  ``dx_{k+1} = A_k dx_k + B_k diag(r) w_k + c_k`` (parameters ``A``, ``B``, ``c``), and the cost
  (12a) is written in the errors ``e_k + dx_k`` (parameter ``scaled_error``);
* **condensed** (:class:`~lmpc_cvx.formulation.condensed.CondensedQP`): the states are the
  expression ``dx = G vec(w) + d`` (parameters ``G`` (6N, nN), the prediction matrix, and
  ``d = -G w_bar``), and the cost is the condensed QP's ``0.5 |L vec(w)|^2 + f' vec(w)`` with
  ``L' L = H`` (parameters ``L``, the upper triangle of the Cholesky factor of the kernels'
  Hessian row by row, and ``f``): the same objective with ``nN`` variables instead of
  ``(6 + n) N``.

A form's :meth:`values` are the parameters' numbers at one step (from
:class:`~lmpc_cvx.formulation.dpp.StepData`), and its points are those of the QP of that form, as
the step's finish kernel certifies them.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpotrf

from .._validation import FloatArray
from ..errors import InvalidArgumentError
from ..thrust import ThrustBox
from ..vehicles.frames import NX
from .problem import Weights

__all__ = ["CondensedForm", "Form", "SparseForm", "Terms", "form_of", "square_root"]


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


@dataclass
class Terms:
    """A form's variables, parameters, expressions, own constraints and costs.

    Attributes
    ----------
    variables : dict of str to cvxpy.Variable
        ``dx`` and ``w`` (sparse) or ``w`` (condensed).
    parameters : dict of str to cvxpy.Parameter
        By name (see the forms).
    dx, w, x, u : cvxpy.Expression
        The state deviations (N, 6), the normalized thrusts (N, n), the predicted states
        ``x_0 .. x_N`` (N + 1, 6) and the planned thrusts [N] (N, n).
    constraints : dict of str to list of cvxpy.Constraint
        ``dynamics`` (sparse only), ``box`` and ``contraction``.
    costs : dict of str to cvxpy.Expression
        (12a) times the cost scale: ``tracking`` and ``effort`` (sparse), ``objective`` (condensed).
    """

    variables: dict[str, Any]
    parameters: dict[str, Any]
    dx: Any
    w: Any
    x: Any
    u: Any
    constraints: dict[str, list[Any]]
    costs: dict[str, Any]


def _common(N: int, n: int, box: ThrustBox, shapes: dict[str, tuple[int, ...]]) -> tuple[Any, dict[str, Any], Any]:
    """The thrust variable ``w``, the parameters of ``shapes`` and those of both forms, and ``u``."""
    shapes = {**shapes, "x_bar": (N + 1, NX), "row": (n,), "rhs": (), "t": (N + 1,), "u_prev": (n,)}
    p: dict[str, Any] = {name: cp.Parameter(shape, name=name, value=np.zeros(shape)) for name, shape in shapes.items()}
    p["scale"] = cp.Parameter(name="scale", nonneg=True, value=1.0)
    w = cp.Variable((N, n), name="w")
    u = cp.multiply(w, np.broadcast_to(box.radius, (N, n))) + np.broadcast_to(box.center, (N, n))
    return w, p, u


def _common_values(data: Any, box: ThrustBox) -> dict[str, Any]:
    """The values of the parameters of both forms."""
    return {
        "x_bar": data.x_bar,
        "row": data.row,
        "rhs": data.rhs,
        "t": data.t,
        "u_prev": box.center.copy() if data.u_prev is None else data.u_prev,
        "scale": float(data.scale),
    }


class _Form:
    """What both forms hold: the horizon and the thrust box."""

    name = ""

    def __init__(self, horizon: int, box: ThrustBox) -> None:
        self.horizon, self.box = horizon, box


class SparseForm(_Form):
    """Problem (12) in the sparse QP's variables ``dx`` and ``w``.

    Parameters
    ----------
    horizon : int
        ``N``.
    box : ThrustBox
        The thrust box.

    Notes
    -----
    DPP allows no product of two parameters, so the cost scale ``s`` enters as
    ``sqrt(s) e_k`` (``scaled_error``) and ``sqrt(s) dx`` (``root_scale``).
    """

    name = "sparse"

    def terms(self, weights: Weights) -> Terms:
        """The form's terms (see :class:`Terms`).

        Parameters
        ----------
        weights : Weights
            ``Q``, ``R``, ``P`` of (12a).

        Returns
        -------
        Terms
            Its variables, parameters, expressions, constraints and costs.
        """
        N, n, box = self.horizon, self.box.n, self.box
        shapes: dict[str, tuple[int, ...]] = {
            "A": (N * NX, NX),
            "B": (N * NX, n),
            "c": (N, NX),
            "scaled_error": (N, NX),
        }
        w, p, u = _common(N, n, box, shapes)
        p["root_scale"] = cp.Parameter(name="root_scale", nonneg=True, value=1.0)
        dx = cp.Variable((N, NX), name="dx")
        x = p["x_bar"] + cp.vstack([np.zeros((1, NX)), dx])
        A, B, c = p["A"], p["B"], p["c"]
        dynamics = [dx[0] == B[0:NX] @ w[0] + c[0]]
        for k in range(1, N):
            block = slice(k * NX, (k + 1) * NX)
            dynamics.append(dx[k] == A[block] @ dx[k - 1] + B[block] @ w[k] + c[k])
        LQ, LQP, LR = square_root(weights.Q), square_root(weights.Q + weights.P), square_root(weights.R)
        errors = p["scaled_error"] + p["root_scale"] * dx  # sqrt(s) (e_k + dx_k)
        tracking = cp.sum_squares(errors[N - 1 :] @ LQP.T)
        if N > 1:
            tracking = cp.sum_squares(errors[: N - 1] @ LQ.T) + tracking
        effort = cp.sum_squares((p["root_scale"] * u) @ LR.T)
        return Terms(
            {"dx": dx, "w": w},
            p,
            dx,
            w,
            x,
            u,
            {"dynamics": dynamics, "box": [w <= 1.0, w >= -1.0], "contraction": [p["row"] @ w[0] <= p["rhs"]]},
            {"tracking": tracking, "effort": effort},
        )

    def values(self, data: Any, names: Collection[str] | None = None) -> dict[str, Any]:
        """The parameters' values at a step.

        Parameters
        ----------
        data : StepData
            The step's numbers (with the sparse form's ``A``, ``B``, ``c``, ``error``).
        names : collection of str, optional
            The parameters wanted (default: all; the others may be left out).

        Returns
        -------
        dict of str to ndarray or float
            By parameter name, in the parameters' shapes.

        Raises
        ------
        InvalidArgumentError
            If the step's numbers are a condensed problem's.
        """
        if data.A is None or data.B is None or data.c is None or data.error is None:
            raise InvalidArgumentError(
                "the sparse problem (12) needs the linearization's numbers (step_data form='sparse')"
            )
        N, n = self.horizon, self.box.n
        root = float(np.sqrt(data.scale))
        return {
            "A": data.A.reshape(N * NX, NX),
            "B": data.B.reshape(N * NX, n),
            "c": data.c,
            "scaled_error": root * data.error,
            "root_scale": root,
            **_common_values(data, self.box),
        }

    def point(self, values: dict[str, Any]) -> FloatArray | None:
        """The solution as ``(dx_1, .., dx_N, w_0, .., w_{N-1})``; ``None`` without one.

        Parameters
        ----------
        values : dict of str to ndarray or None
            The values of the variables ``dx`` and ``w``, by name.

        Returns
        -------
        ndarray, shape ((6 + n) N,) or None
            The point of the sparse QP.
        """
        dx, w = values["dx"], values["w"]
        if dx is None or w is None:
            return None
        return np.concatenate((np.ravel(dx), np.ravel(w))).astype(float)

    def set_point(self, variables: dict[str, Any], z: FloatArray) -> None:
        """Give the variables the values of the sparse QP's point ``z``.

        Parameters
        ----------
        variables : dict
            The problem's variables.
        z : ndarray, shape ((6 + n) N,)
            The point.
        """
        N, n = self.horizon, self.box.n
        variables["dx"].value = z[: N * NX].reshape(N, NX)
        variables["w"].value = z[N * NX :].reshape(N, n)

    def base(self, w_bar: FloatArray) -> FloatArray:
        """The warm start as a point: ``dx = 0``, ``w = w_bar``.

        Parameters
        ----------
        w_bar : ndarray, shape (N, n)
            The warm start's normalized thrusts.

        Returns
        -------
        ndarray, shape ((6 + n) N,)
            The point.
        """
        return np.concatenate((np.zeros(self.horizon * NX), np.ravel(w_bar)))

    def applied(self, data: Any, z: FloatArray, w0: FloatArray) -> FloatArray:
        """The plan ``z`` with its first thrust replaced by ``w0`` and the states predicted again.

        The states follow the linearized dynamics of the step, ``dx_{k+1} = A_k dx_k + B_k
        diag(r) w_k + c_k``, from ``dx_0 = 0``: the plan's later thrusts applied after ``w0``.

        Parameters
        ----------
        data : StepData
            The step's numbers.
        z : ndarray, shape ((6 + n) N,)
            The plan.
        w0 : ndarray, shape (n,)
            The normalized applied thrust.

        Returns
        -------
        ndarray, shape ((6 + n) N,)
            The point.
        """
        N = self.horizon
        assert data.A is not None and data.B is not None and data.c is not None
        out = z.copy()
        w = out[N * NX :].reshape(N, -1)
        w[0] = w0
        dx = out[: N * NX].reshape(N, NX)
        previous = np.zeros(NX)
        for k in range(N):
            previous = dx[k] = data.A[k] @ previous + data.B[k] @ w[k] + data.c[k]
        return out


class CondensedForm(_Form):
    """Problem (12) in the condensed QP's variables ``w`` only; the states are expressions of them.

    Parameters
    ----------
    horizon : int
        ``N``.
    box : ThrustBox
        The thrust box.

    Notes
    -----
    The cost is the condensed QP's, ``0.5 w' H w + f' w`` (cost-scaled by the kernels), as
    ``0.5 |L w|^2 + f' w`` with ``L`` upper triangular, ``L' L = H`` (DPP has no quadratic form
    in a parameter matrix); the parameter ``L`` holds its upper triangle, row by row, so that
    the solver's constraint matrix has a triangular block instead of a dense one. ``H`` is
    positive definite for a positive definite ``R``; for a singular one ``L`` is the triangular
    factor of a QR of :func:`square_root`'s root.
    """

    name = "condensed"

    def __init__(self, horizon: int, box: ThrustBox) -> None:
        super().__init__(horizon, box)
        self._upper = np.triu_indices(horizon * box.n)

    def terms(self, weights: Weights) -> Terms:
        """The form's terms (see :class:`Terms`).

        Parameters
        ----------
        weights : Weights
            Not used (the weights are in the kernels' ``H`` and ``f``).

        Returns
        -------
        Terms
            Its variables, parameters, expressions, constraints and costs.
        """
        N, n, box = self.horizon, self.box.n, self.box
        m = N * n
        rows, cols = self._upper
        w, p, u = _common(N, n, box, {"L": (rows.size,), "f": (m,), "G": (N * NX, m), "d": (N, NX)})
        flat = cp.vec(w, order="C")  # (w_0, .., w_{N-1}), the condensed QP's variable
        dx = cp.reshape(p["G"] @ flat, (N, NX), order="C") + p["d"]
        x = p["x_bar"] + cp.vstack([np.zeros((1, NX)), dx])
        # L from its upper triangle, so that the solver sees a triangular block
        unpack = sp.csc_matrix((np.ones(rows.size), (rows * m + cols, np.arange(rows.size))), shape=(m * m, rows.size))
        L = cp.reshape(unpack @ p["L"], (m, m), order="C")
        objective = 0.5 * cp.sum_squares(L @ flat) + p["f"] @ flat
        return Terms(
            {"w": w},
            p,
            dx,
            w,
            x,
            u,
            {"box": [w <= 1.0, w >= -1.0], "contraction": [p["row"] @ w[0] <= p["rhs"]]},
            {"objective": objective},
        )

    def values(self, data: Any, names: Collection[str] | None = None) -> dict[str, Any]:
        """The parameters' values at a step (``L`` factored from the kernels' ``H``).

        Parameters
        ----------
        data : StepData
            The step's numbers (with the condensed QP's ``H``, ``f``, ``G``, ``w_bar``).
        names : collection of str, optional
            The parameters wanted (default: all; the others may be left out: the states'
            ``G`` and ``d`` are needed only by constraints and costs on the states).

        Returns
        -------
        dict of str to ndarray or float
            By parameter name, in the parameters' shapes.

        Raises
        ------
        InvalidArgumentError
            If the step's numbers have no condensed QP (a sparse pipeline's).
        """
        if data.H is None or data.G is None or data.w_bar is None:
            raise InvalidArgumentError(
                "the condensed problem (12) needs a condensed pipeline's numbers (form='condensed')"
            )
        L, info = dpotrf(data.H, lower=0)  # upper: L' L = H
        if info != 0:  # a singular R: H only semidefinite; the R of a QR of a square root is a factor
            L = np.linalg.qr(square_root(data.H), mode="r")
        values = {"L": L[self._upper], "f": data.f, **_common_values(data, self.box)}
        if names is None or "G" in names or "d" in names:
            values["G"], values["d"] = data.G, -(data.G @ data.w_bar).reshape(self.horizon, NX)
        return values

    def point(self, values: dict[str, Any]) -> FloatArray | None:
        """The solution as ``(w_0, .., w_{N-1})``; ``None`` without one.

        Parameters
        ----------
        values : dict of str to ndarray or None
            The value of the variable ``w`` (N, n), by name.

        Returns
        -------
        ndarray, shape (nN,) or None
            The point of the condensed QP.
        """
        w = values["w"]
        return None if w is None else np.ravel(w).astype(float)

    def set_point(self, variables: dict[str, Any], z: FloatArray) -> None:
        """Give ``w`` the values of the condensed QP's point ``z`` (the states follow through ``G``).

        Parameters
        ----------
        variables : dict
            The problem's variables.
        z : ndarray, shape (nN,)
            The point.
        """
        variables["w"].value = z.reshape(self.horizon, self.box.n)

    def base(self, w_bar: FloatArray) -> FloatArray:
        """The warm start as a point, ``w_bar``.

        Parameters
        ----------
        w_bar : ndarray, shape (N, n)
            The warm start's normalized thrusts.

        Returns
        -------
        ndarray, shape (nN,)
            The point.
        """
        return np.ravel(w_bar).astype(float)

    def applied(self, data: Any, z: FloatArray, w0: FloatArray) -> FloatArray:
        """The plan ``z`` with its first thrust replaced by ``w0`` (the states follow through ``G``).

        Parameters
        ----------
        data : StepData
            The step's numbers (not used).
        z : ndarray, shape (nN,)
            The plan.
        w0 : ndarray, shape (n,)
            The normalized applied thrust.

        Returns
        -------
        ndarray, shape (nN,)
            The point.
        """
        out = z.copy()
        out[: self.box.n] = w0
        return out


#: either form
Form = SparseForm | CondensedForm


def form_of(name: str, horizon: int, box: ThrustBox) -> Form:
    """The form called ``name``.

    Parameters
    ----------
    name : str
        ``"sparse"`` or ``"condensed"``.
    horizon : int
        ``N``.
    box : ThrustBox
        The thrust box.

    Returns
    -------
    SparseForm or CondensedForm
        The form.

    Raises
    ------
    InvalidArgumentError
        For another name.
    """
    forms: dict[str, type[Form]] = {"sparse": SparseForm, "condensed": CondensedForm}
    if name not in forms:
        raise InvalidArgumentError(f"form must be one of {sorted(forms)}, got {name!r}")
    return forms[name](horizon, box)
