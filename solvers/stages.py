"""The optional stage (optimal-control) structure of a :class:`~solvers.qp.QP`.

A QP that comes from an optimal-control problem over stages ``k = 0 .. N`` can say so with a
:class:`Stages`: the sizes of each stage's states ``x_k``, inputs ``u_k`` and general rows,
and where these variables and rows are in the QP. Solvers that exploit the structure (HPIPM's
Riccati recursion, :mod:`solvers.hpipm_`) read it; every other backend ignores it.

In the *stage order* the variables are ``x_0, u_0, x_1, u_1, .., x_N, u_N`` and the rows of
``A`` are, for each stage ``k < N``, the ``nx[k+1]`` dynamics rows of stage ``k`` followed by
its ``ng[k]`` general rows, then the ``ng[N]`` general rows of stage ``N``. A dynamics row
``i`` of stage ``k`` is an equality ``x_{k+1,i} - (A_k x_k + B_k u_k)_i = b_{k,i}`` (``l = u``):
the coefficient of ``x_{k+1}`` is the identity, and no other variable appears. A general
row of stage ``k`` involves ``x_k`` and ``u_k`` only, and the cost couples the variables of
one stage only (``P`` block diagonal by stage). A backend that needs these properties checks
them on each QP's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InvalidArgumentError

__all__ = ["Stages"]


def _sizes(name: str, value: Any) -> tuple[int, ...]:
    try:
        sizes = tuple(int(v) for v in value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"Stages: {name} must be a sequence of integers, got {value!r}") from None
    if any(v < 0 for v in sizes) or any(int(v) != v for v in value):
        raise InvalidArgumentError(f"Stages: {name} must hold integers >= 0, got {value!r}")
    return sizes


def _order(name: str, value: Any, size: int) -> tuple[int, ...] | None:
    if value is None:
        return None
    order = np.asarray(value)
    if order.shape != (size,) or order.dtype.kind not in "iu":
        raise InvalidArgumentError(f"Stages: {name} must be {size} integers, got shape {order.shape} ({order.dtype})")
    if size and not np.array_equal(np.sort(order), np.arange(size)):
        raise InvalidArgumentError(f"Stages: {name} must be a permutation of 0 .. {size - 1}")
    return tuple(int(i) for i in order)


@dataclass(frozen=True, init=False)
class Stages:
    """The stage sizes of a QP and where its variables and rows are, in stage order.

    Parameters
    ----------
    nx, nu, ng : sequence of int
        The numbers of states, inputs and general rows of stages ``0 .. N`` (one entry
        each); ``nu[N]`` may be nonzero (inputs of the last stage).
    variables : sequence of int, optional
        ``variables[i]`` is the QP's index of the ``i``-th variable in stage order
        (``x_0, u_0, x_1, u_1, ..``); ``None``: the QP's variables are in stage order.
    rows : sequence of int, optional
        ``rows[i]`` is the QP's row of the ``i``-th row in stage order (the dynamics rows
        of each stage, then its general rows); ``None``: the QP's rows are in stage order.

    Attributes
    ----------
    N : int
        The number of stages less one (``len(nx) - 1``).
    n, m : int
        The numbers of variables and rows the sizes describe.

    Raises
    ------
    InvalidArgumentError
        If the sizes are not three sequences of ``N + 1 >= 1`` non-negative integers, or
        ``variables``/``rows`` are not permutations of ``n``/``m`` indices.
    """

    nx: tuple[int, ...]
    nu: tuple[int, ...]
    ng: tuple[int, ...]
    variables: tuple[int, ...] | None
    rows: tuple[int, ...] | None

    def __init__(
        self,
        nx: Any,
        nu: Any,
        ng: Any,
        variables: Any = None,
        rows: Any = None,
    ) -> None:
        nx_, nu_, ng_ = _sizes("nx", nx), _sizes("nu", nu), _sizes("ng", ng)
        if not nx_ or len(nu_) != len(nx_) or len(ng_) != len(nx_):
            raise InvalidArgumentError(
                f"Stages: nx, nu and ng must have one entry per stage (N + 1 >= 1 each), "
                f"got lengths {len(nx_)}, {len(nu_)}, {len(ng_)}"
            )
        object.__setattr__(self, "nx", nx_)
        object.__setattr__(self, "nu", nu_)
        object.__setattr__(self, "ng", ng_)
        object.__setattr__(self, "variables", _order("variables", variables, self.n))
        object.__setattr__(self, "rows", _order("rows", rows, self.m))

    @property
    def N(self) -> int:
        """int: The index of the last stage."""
        return len(self.nx) - 1

    @property
    def n(self) -> int:
        """int: The number of variables, ``sum(nx) + sum(nu)``."""
        return sum(self.nx) + sum(self.nu)

    @property
    def m(self) -> int:
        """int: The number of rows, ``sum(nx[1:]) + sum(ng)``."""
        return sum(self.nx[1:]) + sum(self.ng)

    @classmethod
    def single(cls, n: int, m: int) -> Stages:
        """The trivial structure of any QP: one stage whose inputs are all ``n`` variables.

        A second, empty stage follows it (HPIPM 0.1's interior point mishandles bounds at
        ``N = 0``: it stalls at its minimal step on a two-variable box).

        Parameters
        ----------
        n, m : int
            The QP's numbers of variables and rows (all general rows of stage 0).

        Returns
        -------
        Stages
            ``N = 1``, ``nx = (0, 0)``, ``nu = (n, 0)``, ``ng = (m, 0)``.
        """
        return cls((0, 0), (n, 0), (m, 0))

    def check(self, n: int, m: int) -> None:
        """Raise unless these stages describe a QP of ``n`` variables and ``m`` rows.

        Parameters
        ----------
        n, m : int
            The QP's sizes.

        Raises
        ------
        InvalidArgumentError
            If the sizes disagree, naming both.
        """
        if (self.n, self.m) != (n, m):
            raise InvalidArgumentError(
                f"stages describe {self.n} variables and {self.m} rows (nx={list(self.nx)}, "
                f"nu={list(self.nu)}, ng={list(self.ng)}), the QP has {n} and {m}"
            )

    def layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every QP variable's and row's place in the stages.

        Returns
        -------
        var_stage, var_kind, var_local : ndarray of int64, shape (n,)
            For QP variable ``j``: its stage, 0 for a state or 1 for an input, and its index
            in ``x_k`` or ``u_k``.
        row_stage, row_kind, row_local : ndarray of int64, shape (m,)
            For QP row ``i``: its stage, 0 for a dynamics row or 1 for a general row, and its
            index among those rows of its stage.
        """
        stage, kind, local = [], [], []
        for k in range(self.N + 1):
            for c, size in ((0, self.nx[k]), (1, self.nu[k])):
                stage += [k] * size
                kind += [c] * size
                local += list(range(size))
        var = _placed(self.variables, stage, kind, local)
        stage, kind, local = [], [], []
        for k in range(self.N + 1):
            for c, size in ((0, self.nx[k + 1] if k < self.N else 0), (1, self.ng[k])):
                stage += [k] * size
                kind += [c] * size
                local += list(range(size))
        row = _placed(self.rows, stage, kind, local)
        return var[0], var[1], var[2], row[0], row[1], row[2]


def _placed(order: tuple[int, ...] | None, *columns: list[int]) -> tuple[np.ndarray, ...]:
    """Columns given in stage order, rearranged to the QP's order (``order[i]`` the QP's index of ``i``)."""
    arrays = [np.asarray(c, dtype=np.int64) for c in columns]
    if order is None:
        return tuple(arrays)
    out = [np.empty_like(a) for a in arrays]
    where = np.asarray(order, dtype=np.int64)
    for a, o in zip(arrays, out):
        o[where] = a
    return tuple(out)
