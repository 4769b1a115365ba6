"""Where every number of a staged :class:`~solvers.qp.QP` goes in HPIPM's stage arrays.

:class:`StageMap` is computed once per structure from a QP and its
:class:`~solvers.stages.Stages` (or the trivial one-stage structure of a QP without any):
index arrays from the QP's values (``P``'s and ``A``'s stored entries, ``q``, ``l``, ``u``,
``lb``, ``ub``) to positions in the flat arrays of :class:`~solvers.hpipm_native.HPIPMProblem`,
and back from HPIPM's solution to the QP's ``x``, ``y`` and ``y_bounds``. Loading a QP is
then one fancy-indexed copy per field, whatever the order of the QP's variables (the
permutation is in the index arrays).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from .errors import InvalidQPError
from .hpipm_native import field_sizes
from .qp import QP
from .stages import Stages

__all__ = ["StageMap", "full_entries"]

_X, _U = 0, 1  # variable kinds of Stages.layout
_DYN, _GEN = 0, 1  # row kinds


def full_entries(M: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    """The stored entries of a matrix: rows, columns and, for a sparse one, its CSC form.

    Parameters
    ----------
    M : ndarray or scipy.sparse matrix
        A dense matrix (every entry, in C order) or a sparse one (its CSC entries).

    Returns
    -------
    rows, cols : ndarray of int64
        The entries' positions, in the order of :func:`values`.
    csc : scipy.sparse.csc_matrix or None
        The CSC form of a sparse ``M`` (``None`` for a dense one).
    """
    if sp.issparse(M):
        csc = M if M.format == "csc" else sp.csc_matrix(M)
        cols = np.repeat(np.arange(csc.shape[1], dtype=np.int64), np.diff(csc.indptr))
        return csc.indices.astype(np.int64), cols, csc
    r, c = np.indices(M.shape, dtype=np.int64)
    return r.ravel(), c.ravel(), None


class StageMap:
    """The index arrays between a QP of one structure and HPIPM's stage arrays.

    Parameters
    ----------
    qp : QP
        A QP of the structure; its ``stages`` (or :meth:`Stages.single`) say where its
        variables and rows are.

    Attributes
    ----------
    stages : Stages
        The structure used.
    idxbx, idxbu, idxe : list of ndarray
        Per stage, HPIPM's bounded state and input components and its equalities.
    masks : list of (ndarray, ndarray)
        Per stage, the lower and upper masks of ``[bu, bx, g]``.

    Raises
    ------
    InvalidQPError
        If the QP does not have the declared structure: a dynamics row that is not an
        equality or lacks its ``x_{k+1}`` entry; the message names the row.
    """

    def __init__(self, qp: QP) -> None:
        st = qp.stages if qp.stages is not None else Stages.single(qp.n, qp.m)
        self.stages = st
        N = st.N
        vs, vk, vl, rs, rk, rl = st.layout()
        self._layout = (vs, vk, vl, rs, rk, rl)
        lb, ub = qp.bounds()
        bounded = np.isfinite(lb) | np.isfinite(ub)
        # The bounded components of each stage, in the order of their local index.
        self.idxbx, self.idxbu = [], []
        pos = np.full(qp.n, -1, dtype=np.int64)  # a bounded variable's place in its stage's [bu, bx]
        bvars: list[np.ndarray] = []
        for k in range(N + 1):
            per_kind = []
            for kind in (_U, _X):
                js = np.flatnonzero(bounded & (vs == k) & (vk == kind))
                js = js[np.argsort(vl[js], kind="stable")]
                per_kind.append(js)
            ju, jx = per_kind
            self.idxbu.append(vl[ju].astype(np.int32))
            self.idxbx.append(vl[jx].astype(np.int32))
            pos[ju] = np.arange(ju.size)
            pos[jx] = ju.size + np.arange(jx.size)
            bvars.append(np.concatenate((ju, jx)))
        self.nbu = [len(i) for i in self.idxbu]
        self.nbx = [len(i) for i in self.idxbx]
        self.sizes = field_sizes(st.nx, st.nu, st.ng, self.nbx, self.nbu)
        offsets = self._offsets
        gen = [np.flatnonzero((rs == k) & (rk == _GEN)) for k in range(N + 1)]
        gen = [g[np.argsort(rl[g], kind="stable")] for g in gen]
        dyn_rows = np.flatnonzero(rk == _DYN)
        if dyn_rows.size and not qp.eq_rows[dyn_rows].all():
            i = int(dyn_rows[~qp.eq_rows[dyn_rows]][0])
            raise InvalidQPError(f"hpipm: row {i} is a dynamics row of stage {int(rs[i])} but not an equality (l != u)")
        self.masks, self.idxe = [], []
        for k in range(N + 1):
            lo = np.concatenate((lb[bvars[k]], qp.l[gen[k]]))
            hi = np.concatenate((ub[bvars[k]], qp.u[gen[k]]))
            self.masks.append((np.isfinite(lo).astype(float), np.isfinite(hi).astype(float)))
            self.idxe.append(np.flatnonzero(np.isfinite(lo) & (lo == hi)).astype(np.int32))
        self._bounds_gathers(offsets, bvars, vk, lb, ub)
        self._rows_gathers(qp, offsets, gen, rs, rl)
        self._matrix_gathers(qp, offsets)
        self._solution_map(offsets, pos, gen, dyn_rows, rs, rl)

    def _offsets(self, field: str, _: Any = None) -> np.ndarray:
        """Where each stage of ``field`` starts in its flat array."""
        return np.concatenate(([0], np.cumsum(self.sizes[field], dtype=np.int64)))

    # ------------------------------------------------------------------ the loads
    def _bounds_gathers(self, offsets: Any, bvars: list[np.ndarray], vk: np.ndarray, lb: Any, ub: Any) -> None:
        """``lbu``/``ubu``/``lbx``/``ubx`` from ``lb``/``ub`` (an infinite side: 0, masked off)."""
        sizes = (self.nbu, self.nbx)
        self.bounds: list[tuple[str, np.ndarray, np.ndarray, str, np.ndarray]] = []
        for field, side, kind in (("lbu", lb, _U), ("ubu", ub, _U), ("lbx", lb, _X), ("ubx", ub, _X)):
            off = offsets(field, sizes)
            dst, src = [], []
            for k, js in enumerate(bvars):
                js = js[vk[js] == kind]
                dst.append(off[k] + np.arange(js.size))
                src.append(js)
            d, s = np.concatenate(dst).astype(np.int64), np.concatenate(src).astype(np.int64)
            self.bounds.append((field, d, s, "lb" if field[0] == "l" else "ub", d[~np.isfinite(side[s])]))

    def _rows_gathers(self, qp: QP, offsets: Any, gen: list[np.ndarray], rs: np.ndarray, rl: np.ndarray) -> None:
        """``b`` from ``l`` of the dynamics rows, ``lg``/``ug`` from ``l``/``u`` of the general rows."""
        sizes = (self.nbu, self.nbx)
        N = self.stages.N
        dyn = np.flatnonzero(self._layout[4] == _DYN)
        off = offsets("b", sizes)
        self.b = (off[rs[dyn]] + rl[dyn], dyn)
        self.rows: list[tuple[str, np.ndarray, np.ndarray, str, np.ndarray]] = []
        for field, side, name in (("lg", qp.l, "l"), ("ug", qp.u, "u")):
            off = offsets(field, sizes)
            d = np.concatenate([off[k] + np.arange(gen[k].size) for k in range(N + 1)]).astype(np.int64)
            s = np.concatenate(gen).astype(np.int64)
            self.rows.append((field, d, s, name, d[~np.isfinite(side[s])]))
        self.q_gathers = []
        vs, vk, vl = self._layout[:3]
        for field, kind in (("q", _X), ("r", _U)):
            off = offsets(field, sizes)
            js = np.flatnonzero(vk == kind)
            self.q_gathers.append((field, off[vs[js]] + vl[js], js))

    def _matrix_gathers(self, qp: QP, offsets: Any) -> None:
        """``Q``, ``R``, ``S`` from ``P``; ``A``, ``B`` (negated), ``C``, ``D`` from ``A``; the checks."""
        st, sizes = self.stages, (self.nbu, self.nbx)
        nx, nu, ng = np.asarray(st.nx), np.asarray(st.nu), np.asarray(st.ng)
        vs, vk, vl, rs, rk, rl = self._layout
        i, j, csc = full_entries(qp.P)
        self.P_pattern = None if csc is None else (csc.indptr.tobytes(), csc.indices.tobytes())
        p = np.arange(i.size)
        same = vs[i] == vs[j]
        k = vs[i]
        self.P_gathers = []
        for field, ki, kj, lead in (("Q", _X, _X, nx), ("R", _U, _U, nu), ("S", _U, _X, nu)):
            sel = same & (vk[i] == ki) & (vk[j] == kj)
            off = offsets(field, sizes)
            self.P_gathers.append((field, off[k[sel]] + vl[i[sel]] + vl[j[sel]] * lead[k[sel]], p[sel]))
        self.P_outside = p[~same]
        i, j, _ = full_entries(qp.A)  # A_data()'s order: CSC (dense: column by column)
        if not sp.issparse(qp.A):  # A_data of a dense A is in column order
            order = np.lexsort((i, j))
            i, j = i[order], j[order]
        p = np.arange(i.size)
        kr, kv = rs[i], vs[j]
        dyn, gen = rk[i] == _DYN, rk[i] == _GEN
        ident = dyn & (kv == kr + 1) & (vk[j] == _X) & (vl[j] == rl[i])
        self.identity = p[ident]
        covered = np.zeros(qp.m, dtype=bool)
        covered[i[ident]] = True
        missing = np.flatnonzero((rk == _DYN) & ~covered)
        if missing.size:
            r = int(missing[0])
            raise InvalidQPError(f"hpipm: dynamics row {r} of stage {int(rs[r])} has no entry for x_{int(rs[r]) + 1}")
        self.A_gathers = []
        used = ident.copy()
        for field, kinds, kind, lead in (
            ("A", dyn, _X, nx[1:]),
            ("B", dyn, _U, nx[1:]),
            ("C", gen, _X, ng),
            ("D", gen, _U, ng),
        ):
            sel = kinds & (kv == kr) & (vk[j] == kind)
            used |= sel
            off = offsets(field, sizes)
            ks = kr[sel]
            lead_k = lead[np.minimum(ks, lead.size - 1)] if lead.size else lead
            self.A_gathers.append((field, off[ks] + rl[i[sel]] + vl[j[sel]] * lead_k, p[sel], field in "AB"))
        self.A_outside = p[~used]

    def _solution_map(
        self, offsets: Any, pos: np.ndarray, gen: list[np.ndarray], dyn: np.ndarray, rs: np.ndarray, rl: np.ndarray
    ) -> None:
        """``x`` from HPIPM's ``x``/``u``, ``y`` from ``pi`` and ``lam_*g``, ``y_bounds`` from ``lam_*b``."""
        sizes = (self.nbu, self.nbx)
        vs, vk, vl = self._layout[:3]
        self.x_parts = []
        for field, kind in (("x", _X), ("u", _U)):
            off = offsets("sol_" + field, sizes)
            js = np.flatnonzero(vk == kind)
            self.x_parts.append((field, js, off[vs[js]] + vl[js]))
        off = offsets("sol_pi", sizes)
        self.y_dyn = (dyn, off[rs[dyn]] + rl[dyn])
        off = offsets("sol_lam_lg", sizes)
        g = np.concatenate(gen).astype(np.int64)
        self.y_gen = (g, np.concatenate([off[k] + np.arange(gen[k].size) for k in range(len(gen))]).astype(np.int64))
        off = offsets("sol_lam_lb", sizes)
        jb = np.flatnonzero(pos >= 0)
        self.y_bnd = (jb, off[vs[jb]] + pos[jb])
