"""Arrays that a backend allocates at setup and refreshes in place from each QP.

A backend sets its native solver up once per :class:`~solvers.qp.QPStructure`
and afterwards only loads new numbers. The classes here hold the native
layout of those numbers in arrays they own, with index maps computed at
setup, so that loading a QP of the same structure is a few ``np.copyto`` /
``np.take`` calls into the same memory: no validation, no new arrays, no
sparse algebra. They never keep a reference to a QP's arrays (a producer may
reuse and mutate them between solves).

A QP of a given structure has either a dense or a CSC ``P`` (and ``A``); for
a CSC matrix the structure fixes the pattern of ``A`` and of the upper
triangle of ``P``. The full pattern of a sparse ``P`` is not part of the
structure, so the classes that read it compare it with the one they were
built for (a byte comparison) and rebuild their index map when it differs.

* :class:`DenseRows` - a dense copy (C or F order) of chosen rows of a
  matrix, with unit rows for variables;
* :class:`EntryGather` - chosen entries of a matrix in a fixed order (the
  values of an upper or lower triangle in CSC order);
* :class:`SideGather` - the vectors ``l``, ``u``, ``lb``, ``ub`` rearranged
  (selected, negated, replaced by infinities) into the solver's vectors;
* :func:`csc_values_into` - the values of ``A`` in CSC order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
import scipy.sparse as sp

from .problem import Matrix

__all__ = ["DenseRows", "EntryGather", "SideGather", "csc_values_into"]

_INDEX = np.int64


def _columns(M: sp.csc_matrix) -> np.ndarray:
    """Column index of every stored entry of a CSC matrix."""
    return np.repeat(np.arange(M.shape[1], dtype=_INDEX), np.diff(M.indptr))


def _pattern(M: Any) -> tuple[bytes, bytes]:
    return (M.indptr.tobytes(), M.indices.tobytes())


def _is_csc(M: Any) -> bool:
    return sp.issparse(M) and M.format == "csc"


def csc_values_into(A: Matrix, out: np.ndarray) -> np.ndarray:
    """Values of ``A`` in the storage order of :meth:`~solvers.qp.QP.A_csc`, written into ``out``.

    A dense ``A`` of shape ``(m, n)`` gives all ``m n`` entries column by
    column; a CSC ``A`` gives its data (its pattern is fixed by the
    structure).
    """
    if isinstance(A, np.ndarray):
        m, n = A.shape
        out.reshape(n, m).T[...] = A
    elif _is_csc(A):
        out[...] = A.data
    else:
        out[...] = sp.csc_matrix(A).data
    return out


class DenseRows:
    """A dense copy, in an array owned by this object, of chosen rows of a matrix.

    Parameters
    ----------
    M : ndarray or scipy.sparse.csc_matrix, shape (r, n)
        The matrix at setup. Whether it is dense and, for a sparse one, its
        pattern define the copy.
    blocks : sequence of (str, ndarray), optional
        Top to bottom: ``("A", rows)`` copies ``M[rows]``, ``("I", cols)``
        puts unit rows on the variables ``cols``; a row of ``M`` is in one
        block at most. Default: every row of ``M``.
    order : {"C", "F"}
        Memory order of :attr:`out`.
    checked : bool
        For a sparse ``M``: compare the pattern of every later matrix with
        the current one (needed for ``P``, whose full pattern the structure
        does not fix; the pattern of ``A`` is fixed).

    Attributes
    ----------
    out : ndarray
        The copy; its memory stays the same for the object's lifetime.
    """

    def __init__(
        self,
        M: Matrix,
        blocks: Sequence[tuple[str, np.ndarray]] | None = None,
        *,
        order: Literal["C", "F"] = "C",
        checked: bool = False,
    ) -> None:
        r, n = M.shape
        if blocks is None:
            blocks = [("A", np.arange(r))]
        self._blocks = [(kind, np.asarray(idx, dtype=_INDEX)) for kind, idx in blocks]
        rows = sum(idx.size for _, idx in self._blocks)
        self.out: np.ndarray = np.zeros((rows, n), order=order)
        self._order = order
        self._flat = self.out.reshape(-1, order=order)  # a view: out is contiguous in this order
        self._sparse = sp.issparse(M)
        self._checked = checked
        # Dense source: (start, stop, rows of M or None for all of them, in order).
        self._copies: list[tuple[int, int, np.ndarray | None]] = []
        start = 0
        for kind, idx in self._blocks:
            stop = start + idx.size
            if kind == "I":
                self.out[np.arange(start, stop), idx] = 1.0
            elif np.array_equal(idx, np.arange(r)):
                self._copies.append((start, stop, None))
            else:
                self._copies.append((start, stop, idx))
            start = stop
        self._whole = len(self._blocks) == 1 and self._copies == [(0, r, None)]
        if self._sparse:
            self._index(M)
        self.load(M)

    def _index(self, M: Any) -> None:
        """Scatter map for the pattern of the sparse ``M`` (zeroes the rows taken from ``M``)."""
        csc = M if _is_csc(M) else sp.csc_matrix(M)
        target = np.full(csc.shape[0], -1, dtype=_INDEX)
        for start, stop, idx in self._copies:
            target[np.arange(csc.shape[0]) if idx is None else idx] = np.arange(start, stop)
            self.out[start:stop] = 0.0
        rows = target[csc.indices]
        take = np.flatnonzero(rows >= 0)
        self._take = None if take.size == csc.nnz else take
        self._pos = np.ravel_multi_index((rows[take], _columns(csc)[take]), self.out.shape, order=self._order)
        self._pattern = _pattern(csc)

    def load(self, M: Matrix) -> np.ndarray:
        """Copy the numbers of ``M`` (same kind and shape as at setup) into :attr:`out`; return it."""
        if not self._sparse:
            out = self.out
            if self._whole:
                out[...] = M
                return out
            for start, stop, idx in self._copies:
                if idx is None:
                    out[start:stop] = M
                else:
                    out[start:stop] = M[idx]
            return out
        if not _is_csc(M) or (self._checked and _pattern(M) != self._pattern):
            M = M if _is_csc(M) else sp.csc_matrix(M)
            if _pattern(M) != self._pattern:
                self._index(M)
        data = M.data
        self._flat[self._pos] = data if self._take is None else data[self._take]
        return self.out


class EntryGather:
    """Chosen entries of a matrix, in a fixed order, gathered into a vector.

    Parameters
    ----------
    M : ndarray or scipy.sparse.csc_matrix
        The matrix at setup (its kind and pattern).
    rows, cols : ndarray of int
        The entries ``M[rows[k], cols[k]]``, in the order of the output. An
        entry outside the pattern of a sparse ``M`` reads as zero.
    out : ndarray, optional
        Where to write (e.g. the ``data`` of a native CSC matrix); by default
        a new array owned by this object.

    Attributes
    ----------
    out : ndarray
        The gathered values.
    """

    def __init__(self, M: Matrix, rows: np.ndarray, cols: np.ndarray, out: np.ndarray | None = None) -> None:
        self._rows = np.asarray(rows, dtype=_INDEX)
        self._cols = np.asarray(cols, dtype=_INDEX)
        self.out: np.ndarray = np.empty(self._rows.size) if out is None else out
        self._shape = M.shape
        self._sparse = sp.issparse(M)
        if not self._sparse:
            self._pos = self._rows * M.shape[1] + self._cols  # positions in M flattened in C order
        else:
            self._index(M)
        self.load(M)

    def _index(self, M: Any) -> None:
        csc = M if _is_csc(M) else sp.csc_matrix(M)
        nrows = csc.shape[0]
        keys = _columns(csc) * nrows + csc.indices
        order = np.argsort(keys, kind="stable")
        wanted = self._cols * nrows + self._rows
        where = np.minimum(np.searchsorted(keys[order], wanted), max(keys.size - 1, 0))
        found = keys[order][where] == wanted if keys.size else np.zeros(wanted.size, dtype=bool)
        self._pos = np.where(found, order[where] if keys.size else 0, 0)
        self._missing = None if found.all() else np.flatnonzero(~found)
        self._pattern = _pattern(csc)

    def load(self, M: Matrix) -> np.ndarray:
        """Gather the entries of ``M`` (same kind and shape as at setup) into :attr:`out`; return it."""
        if not self._sparse:
            np.asarray(M).take(self._pos, out=self.out, mode="clip")
            return self.out
        csc: Any = M
        if not _is_csc(csc) or _pattern(csc) != self._pattern:
            csc = csc if _is_csc(csc) else sp.csc_matrix(csc)
            if _pattern(csc) != self._pattern:
                self._index(csc)
        if csc.nnz:
            csc.data.take(self._pos, out=self.out, mode="clip")
        else:
            self.out.fill(0.0)
        if self._missing is not None:
            self.out[self._missing] = 0.0
        return self.out

    @classmethod
    def upper(cls, M: Matrix, upper: sp.csc_matrix, out: np.ndarray | None = None) -> EntryGather:
        """The values of ``upper`` (the CSC upper triangle of ``M``) in its storage order."""
        return cls(M, upper.indices, _columns(upper), out)

    @classmethod
    def lower(cls, M: Matrix, lower: sp.csc_matrix, out: np.ndarray | None = None) -> EntryGather:
        """The values of ``lower`` (a CSC lower triangle) read from the upper triangle of ``M``."""
        return cls(M, _columns(lower), lower.indices, out)


class SideGather:
    """The vectors ``l``, ``u``, ``lb``, ``ub`` of QPs with ``n`` variables and ``m`` rows, rearranged.

    Each output vector (:meth:`vector`) is a concatenation of pieces: chosen
    entries of a side, possibly negated, or infinities. :meth:`load` refreshes
    every output from the sides of a QP with one copy per piece that is a
    whole side (one ``take`` per other piece); infinite pieces are written
    once, when registered.

    Parameters
    ----------
    n, m : int
        Number of variables and of rows.
    """

    _SIDES: ClassVar[dict[str, int]] = {"l": 0, "u": 1, "lb": 2, "ub": 3}
    #: The value of an absent side (``None`` bounds).
    _FILL: ClassVar[tuple[float, ...]] = (-np.inf, np.inf, -np.inf, np.inf)

    def __init__(self, n: int, m: int) -> None:
        self._sizes = (m, m, n, n)
        #: (view of an output, side): copies of a whole side
        self._copies: list[tuple[np.ndarray, int]] = []
        #: (view of an output, side, indices, negate): the other pieces
        self._ops: list[tuple[np.ndarray, int, np.ndarray | None, bool]] = []

    def vector(self, *pieces: tuple[str, np.ndarray, float]) -> np.ndarray:
        """Register an output and return its array (refreshed by :meth:`load`).

        Parameters
        ----------
        *pieces : (str, ndarray, float)
            ``(side, indices, sign)``: ``sign * side[indices]`` for a side
            ``"l"``, ``"u"``, ``"lb"``, ``"ub"``; for ``"-inf"`` or
            ``"inf"`` the indices only give the count.

        Returns
        -------
        ndarray
            The output, owned by this object and refreshed in place.
        """
        parts = [(side, np.asarray(idx, dtype=_INDEX), float(sign)) for side, idx, sign in pieces]
        parts = [part for part in parts if part[1].size]
        out = np.empty(sum(idx.size for _, idx, _ in parts))
        start = 0
        for side, idx, sign in parts:
            view = out[start : start + idx.size]
            start += idx.size
            if idx.size == 0:
                continue
            if side in ("-inf", "inf"):
                view.fill(sign * (np.inf if side == "inf" else -np.inf))
                continue
            k = self._SIDES[side]
            if sign > 0 and idx.size == self._sizes[k] and np.array_equal(idx, np.arange(idx.size)):
                self._copies.append((view, k))
            else:
                whole = idx.size == self._sizes[k] and np.array_equal(idx, np.arange(idx.size))
                self._ops.append((view, k, None if whole else idx, sign < 0))
        return out

    def load(self, l: np.ndarray, u: np.ndarray, lb: np.ndarray | None, ub: np.ndarray | None) -> None:
        """Refresh every output from the sides of a QP (``None`` bounds are infinite)."""
        sides = (l, u, lb, ub)
        if lb is not None and ub is not None:
            for view, k in self._copies:
                view[...] = sides[k]
        else:
            for view, k in self._copies:
                side = sides[k]
                if side is None:
                    view.fill(self._FILL[k])
                else:
                    view[...] = side
        for view, k, idx, negate in self._ops:
            side = sides[k]
            if side is None:
                view.fill(-self._FILL[k] if negate else self._FILL[k])
                continue
            if idx is None:
                view[...] = side
            else:
                side.take(idx, out=view, mode="clip")
            if negate:
                np.negative(view, out=view)
