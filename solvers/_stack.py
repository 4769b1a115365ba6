"""Stacking signed rows of ``A`` and of the identity into one CSC matrix.

Most solvers want the rows of a QP rearranged: OSQP appends identity rows
for the bounded variables, Clarabel wants ``[A_eq; A_upper; -A_lower; ...]``,
PIQP splits equalities from inequalities. :class:`RowStack` builds such a
matrix once per structure, together with an index map, so that refreshing
its numbers for a QP of the same structure is a single gather
(``O(nnz)``), with no sparse algebra per solve: :meth:`RowStack.load` then
:meth:`RowStack.values_into` write them into an array the backend keeps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from ._buffers import csc_values_into
from .errors import InvalidArgumentError

__all__ = ["Block", "RowStack"]

#: One block of rows: ``("A", rows, sign)`` takes ``sign * A[rows]``,
#: ``("I", cols, sign)`` takes ``sign * I[cols]`` (unit rows on variables).
Block = tuple[str, np.ndarray, float]


class RowStack:
    """Vertical stack of signed row selections of ``A`` and of ``I``.

    Parameters
    ----------
    A : scipy.sparse.csc_matrix, shape (m, n)
        Matrix with sorted indices whose pattern (not values) defines the
        stack; the values are only taken from :meth:`values`.
    blocks : sequence of Block
        The blocks, top to bottom. Row indices refer to ``A`` for ``"A"``
        blocks and to variables for ``"I"`` blocks.

    Attributes
    ----------
    shape : tuple of int
        Shape of the stacked matrix.
    indptr, indices : ndarray
        CSC pattern of the stacked matrix (sorted indices).
    """

    def __init__(self, A: sp.csc_matrix, blocks: Sequence[Block]) -> None:
        m, n = A.shape
        nnz = A.nnz
        # Label every source entry with its 1-based position in [A.data, ones(n)].
        labels_A = sp.csc_matrix((np.arange(1, nnz + 1, dtype=float), A.indices, A.indptr), shape=(m, n))
        labels_I = sp.csc_matrix(
            (np.arange(nnz + 1, nnz + n + 1, dtype=float), np.arange(n), np.arange(n + 1)),
            shape=(n, n),
        )
        source = sp.vstack([labels_A, labels_I], format="csr")
        picks, signs = [], []
        for kind, rows, sign in blocks:
            rows = np.asarray(rows, dtype=np.int64)
            if kind == "A":
                picks.append(rows)
            elif kind == "I":
                picks.append(rows + m)
            else:
                raise InvalidArgumentError(f"block kind must be 'A' or 'I', got {kind!r}")
            signs.append(np.full(rows.size, float(sign)))
        pick = np.concatenate(picks) if picks else np.zeros(0, dtype=np.int64)
        sign_rows = np.concatenate(signs) if signs else np.zeros(0)
        k = pick.size
        selector = sp.csr_matrix((sign_rows, pick, np.arange(k + 1)), shape=(k, m + n))
        stacked = (selector @ source).tocsc()
        stacked.sort_indices()
        labels = stacked.data
        self._map = np.abs(labels).astype(np.int64) - 1
        self._sign = np.sign(labels)
        self._negative = bool((self._sign < 0).any())
        self._source = np.ones(nnz + n)
        self._nnz_A = nnz
        self.shape: tuple[int, int] = (k, n)
        self.indptr: np.ndarray = stacked.indptr
        self.indices: np.ndarray = stacked.indices

    def load(self, A: np.ndarray | sp.csc_matrix) -> None:
        """Take the values of ``A`` (dense, or CSC with the pattern given at construction)."""
        csc_values_into(A, self._source[: self._nnz_A])

    def values_into(self, out: np.ndarray) -> np.ndarray:
        """Data array of the stacked matrix for the values last loaded, written into ``out``."""
        self._source.take(self._map, out=out, mode="clip")
        if self._negative:
            np.multiply(out, self._sign, out=out)
        return out

    def values(self, A_data: np.ndarray) -> np.ndarray:
        """Data array of the stacked matrix for ``A`` data in the same pattern."""
        self._source[: self._nnz_A] = A_data
        return self._source[self._map] * self._sign

    def matrix(self, A_data: np.ndarray) -> sp.csc_matrix:
        """The stacked matrix (a new CSC object) for the given ``A`` data."""
        return sp.csc_matrix((self.values(A_data), self.indices.copy(), self.indptr.copy()), shape=self.shape)
