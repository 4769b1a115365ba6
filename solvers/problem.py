"""The :class:`QP` itself: its fields, their validation, its conversions and residuals.

The problem, the dual convention and the optimality measures are described in
:mod:`solvers.qp`, which also exports :class:`QP`; this module holds the class,
:class:`QPStructure` (what a QP is apart from its numbers) and the checks of
its fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeAlias

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ._convert import (
    dense_to_csc,
    dense_upper_to_csc,
    dense_upper_values,
    finite_mask_bytes,
    matrix_arg,
    point_arg,
    vector_arg,
)
from .errors import InvalidArgumentError, InvalidQPError
from .stages import Stages

__all__ = ["QP", "Matrix", "QPStructure"]

#: A matrix argument: a NumPy array or any SciPy sparse matrix or array.
Matrix: TypeAlias = np.ndarray | sp.spmatrix | sp.sparray

#: Tolerance of the symmetry check on ``P``, relative to ``max(1, max|P|)``.
SYMMETRY_RTOL = 1e-9


@dataclass(frozen=True)
class QPStructure:
    """Everything about a :class:`QP` except its numbers.

    Two QPs with equal structures can be solved by updating a solver's data in
    place instead of setting it up anew. Patterns are ``"dense"`` for dense
    inputs (every entry is structurally nonzero) or the bytes of the CSC index
    arrays for sparse inputs; the masks are the bytes of boolean arrays.
    """

    n: int
    m: int
    P_pattern: str | tuple[bytes, bytes]
    A_pattern: str | tuple[bytes, bytes]
    masks: bytes
    stages: Stages | None = None


@dataclass(frozen=True, eq=False, init=False)
class QP:
    """Convex QP ``min 0.5 z'Pz + q'z  s.t.  l <= Az <= u,  lb <= z <= ub``.

    Parameters
    ----------
    P : ndarray or scipy.sparse matrix, shape (n, n)
        Symmetric positive semidefinite cost matrix, stored in full (both
        triangles). Backends take the triangle they need.
    q : array_like, shape (n,)
        Linear cost.
    A : ndarray or scipy.sparse matrix, shape (m, n), optional
        Constraint matrix; ``None`` means no rows (``m = 0``).
    l, u : array_like, shape (m,), optional
        Row bounds; entries may be ``-inf`` (for ``l``) or ``+inf`` (for
        ``u``); ``l[i] == u[i]`` is an equality. ``None`` means ``-inf``
        (for ``l``) or ``+inf`` (for ``u``) on every row.
    lb, ub : array_like, shape (n,), optional
        Variable bounds; ``None`` means unbounded. Entries may be infinite.
    stages : Stages, optional
        The QP's stage (optimal-control) structure, for the backends that exploit it
        (:mod:`solvers.stages`; the others ignore it). ``None``: none declared.

    Raises
    ------
    InvalidQPError
        If a field has the wrong shape, contains NaN (or an infinite entry in
        ``P``, ``q`` or ``A``), if ``l > u`` or ``lb > ub`` somewhere, or if
        ``P`` is not square and symmetric within :data:`SYMMETRY_RTOL`.
    InvalidArgumentError
        If ``stages`` is not a :class:`Stages` of the QP's sizes.

    Notes
    -----
    The instance is immutable: the fields are private, read-only copies, and
    conversions (:meth:`P_csc_upper`, :meth:`A_csc`, ...) are computed once
    and cached. After validation ``A`` is always a matrix and ``l``/``u`` are
    always arrays; ``lb``/``ub`` stay ``None`` when not given. To change some
    numbers, build a new instance, e.g. ``dataclasses.replace(qp, q=q2)``.
    Convexity (``P`` positive semidefinite) is not checked.

    The field annotations are the types *after* validation; ``__init__``
    (written out, so that it can accept ``None`` and array-likes) stores the
    arguments and calls ``__post_init__``, which validates and normalizes.
    """

    P: Matrix
    q: np.ndarray
    A: Matrix
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray | None
    ub: np.ndarray | None
    stages: Stages | None

    def __init__(
        self,
        P: Matrix | ArrayLike,
        q: ArrayLike,
        A: Matrix | ArrayLike | None = None,
        l: ArrayLike | None = None,
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
        stages: Stages | None = None,
    ) -> None:
        for name, value in (("P", P), ("q", q), ("A", A), ("l", l), ("u", u), ("lb", lb), ("ub", ub)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "stages", stages)
        self.__post_init__()

    def __post_init__(self) -> None:
        q = vector_arg("q", self.q, None, allow_inf=False)
        n = q.shape[0]
        if n == 0:
            raise InvalidQPError("q must have at least one entry (n >= 1), got shape (0,)")
        P = matrix_arg("P", self.P, (n, n), "to match q")
        _check_symmetric(P)
        A: Matrix
        if self.A is None:  # the raw argument (see __init__)
            A = sp.csc_matrix((0, n)) if sp.issparse(P) else np.zeros((0, n))
        else:
            A = matrix_arg("A", self.A, (None, n), "(one column per entry of q)")
        m = A.shape[0]
        l = _side("l", self.l, m, -np.inf)
        u = _side("u", self.u, m, np.inf)
        _check_order("l", l, "u", u)
        lb = None if self.lb is None else _side("lb", self.lb, n, -np.inf)
        ub = None if self.ub is None else _side("ub", self.ub, n, np.inf)
        if lb is not None and ub is not None:
            _check_order("lb", lb, "ub", ub)
        for name, value in (("P", P), ("q", q), ("A", A), ("l", l), ("u", u)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "lb", lb)
        object.__setattr__(self, "ub", ub)
        if self.stages is not None:
            if not isinstance(self.stages, Stages):
                raise InvalidArgumentError(f"stages must be a solvers.Stages or None, got {self.stages!r}")
            self.stages.check(n, m)

    @classmethod
    def trusted(
        cls,
        P: Matrix,
        q: np.ndarray,
        A: Matrix,
        l: np.ndarray,
        u: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        *,
        structure: QPStructure | None = None,
        stages: Stages | None = None,
    ) -> QP:
        """Wrap arrays that a producer guarantees valid, without validating or copying them.

        For hot loops whose QPs are built by code that already ensures what
        ``__post_init__`` checks (float arrays of matching shapes, no NaN, finite
        ``P``, ``q``, ``A``, ``l <= u``, ``lb <= ub``, symmetric ``P``, ``A`` a matrix).
        The caller must not modify the arrays afterwards. ``structure`` may pass a
        :class:`QPStructure` known from an earlier QP of the same producer, which
        saves recomputing it (it must carry the same ``stages``). ``stages`` is the QP's
        :class:`Stages`, unchecked. Use the normal constructor for anything else.
        """
        self = object.__new__(cls)
        fields = {"P": P, "q": q, "A": A, "l": l, "u": u, "lb": lb, "ub": ub, "stages": stages}
        if structure is not None:
            fields["structure"] = structure
        object.__setattr__(self, "__dict__", fields)  # the fields at once (frozen: no setattr per field)
        return self

    # ------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """int: Number of variables."""
        return int(self.q.shape[0])

    @property
    def m(self) -> int:
        """int: Number of rows of ``A``."""
        return int(self.A.shape[0])

    @property
    def has_bounds(self) -> bool:
        """bool: Whether ``lb`` or ``ub`` was given."""
        return self.lb is not None or self.ub is not None

    # ------------------------------------------------------ conversions
    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        # Read-only views: the arrays of a trusted QP are its producer's, who may refill them.
        lb = np.full(n, -np.inf) if self.lb is None else self.lb.view()
        ub = np.full(n, np.inf) if self.ub is None else self.ub.view()
        lb.setflags(write=False)
        ub.setflags(write=False)
        return lb, ub

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds as arrays, with ``-inf``/``+inf`` where absent.

        Returns
        -------
        lb, ub : ndarray, shape (n,)
            Read-only arrays.
        """
        return self._bounds

    @cached_property
    def eq_rows(self) -> np.ndarray:
        """ndarray of bool, shape (m,): rows with ``l == u`` (equalities)."""
        return _read_only(np.isfinite(self.l) & (self.l == self.u))

    @cached_property
    def fixed_vars(self) -> np.ndarray:
        """ndarray of bool, shape (n,): variables with ``lb == ub``."""
        lb, ub = self._bounds
        return _read_only(np.isfinite(lb) & (lb == ub))

    @cached_property
    def _P_upper(self) -> sp.csc_matrix:
        if sp.issparse(self.P):
            upper = sp.triu(self.P, format="csc")
            upper.sort_indices()
            return upper
        return dense_upper_to_csc(self.P)

    def P_csc_upper(self) -> sp.csc_matrix:
        """Upper triangle of ``P`` (with the diagonal) in CSC format.

        For a dense ``P`` every upper entry is stored explicitly, zeros
        included, so that the pattern only depends on ``n``. The result is
        cached: do not modify it.
        """
        return self._P_upper

    @cached_property
    def _P_upper_data(self) -> np.ndarray:
        if sp.issparse(self.P):
            return self._P_upper.data
        return _read_only(dense_upper_values(self.P))

    def P_upper_data(self) -> np.ndarray:
        """Values of :meth:`P_csc_upper`, in its storage order (cached).

        Cheap for dense inputs (no sparse matrix is built): this is what a
        backend needs to update a solver whose pattern is already loaded.
        """
        return self._P_upper_data

    @cached_property
    def _A_data(self) -> np.ndarray:
        if sp.issparse(self.A):
            return np.asarray(self.A.data)
        return _read_only(self.A.flatten(order="F"))

    def A_data(self) -> np.ndarray:
        """Values of :meth:`A_csc`, in its storage order (cached, cheap for dense inputs)."""
        return self._A_data

    @cached_property
    def _A_csc(self) -> sp.csc_matrix:
        if sp.issparse(self.A):
            return self.A
        return dense_to_csc(self.A)

    def A_csc(self) -> sp.csc_matrix:
        """``A`` in CSC format with sorted indices.

        For a dense ``A`` every entry is stored explicitly, zeros included.
        The result is cached: do not modify it.
        """
        return self._A_csc

    @cached_property
    def _P_dense(self) -> np.ndarray:
        return self.P if isinstance(self.P, np.ndarray) else _read_only(self.P.toarray())

    def P_dense(self) -> np.ndarray:
        """``P`` as a read-only dense array (cached)."""
        return self._P_dense

    @cached_property
    def _A_dense(self) -> np.ndarray:
        return self.A if isinstance(self.A, np.ndarray) else _read_only(self.A.toarray())

    def A_dense(self) -> np.ndarray:
        """``A`` as a read-only dense array (cached)."""
        return self._A_dense

    @cached_property
    def structure(self) -> QPStructure:
        """QPStructure: sizes, sparsity patterns and finite/equality masks."""
        lb, ub = self._bounds
        masks = finite_mask_bytes(self.l, self.u, lb, ub, self.eq_rows, self.fixed_vars)
        P_pattern = _sparse_pattern(self._P_upper) if sp.issparse(self.P) else "dense"
        A_pattern = _sparse_pattern(self._A_csc) if sp.issparse(self.A) else "dense"
        return QPStructure(
            n=self.n, m=self.m, P_pattern=P_pattern, A_pattern=A_pattern, masks=masks, stages=self.stages
        )

    # -------------------------------------------------------- residuals
    def objective(self, z: Any) -> float:
        """Cost ``0.5 z'Pz + q'z`` at ``z`` (shape (n,))."""
        z = self._point(z, "z")
        return float(0.5 * z @ (self.P @ z) + self.q @ z)

    def primal_residual(self, z: Any) -> float:
        """Largest violation of the rows and bounds at ``z`` (>= 0; NaN where ``z`` or ``A z`` has a NaN, as
        :meth:`dual_residual`)."""
        z = self._point(z, "z")
        lb, ub = self._bounds
        Az = self.A @ z
        worst = 0.0
        for excess in (self.l - Az, Az - self.u, lb - z, z - ub):
            if excess.size:
                largest = float(np.max(excess))  # NaN if any entry is
                if largest != largest:
                    return largest  # not dropped, as max(0.0, nan) would
                worst = max(worst, largest)
        return worst

    def dual_residual(self, x: Any, y: Any = None, y_bounds: Any = None) -> float:
        """Infinity norm of ``P x + q + A'y + y_bounds`` (stationarity).

        ``None`` for ``y`` or ``y_bounds`` counts as zero. See :mod:`solvers.qp`
        for the sign convention.
        """
        x = self._point(x, "x")
        r = self.P @ x + self.q
        if y is not None:
            r = r + self.A.T @ point_arg("y", y, self.m, copy=False)
        if y_bounds is not None:
            r = r + self._point(y_bounds, "y_bounds")
        return float(np.max(np.abs(r))) if r.size else 0.0

    def duality_gap(self, x: Any, y: Any = None, y_bounds: Any = None) -> float:
        """Duality gap at the primal point ``x`` and the multipliers ``y``, ``y_bounds``.

        ``|x'Px + q'x + sum(u max(y, 0) + l min(y, 0)) + (same for the bounds)|``
        over the finite sides (see :mod:`solvers.qp`).

        Parameters
        ----------
        x : array_like, shape (n,)
            Primal point.
        y : array_like, shape (m,), optional
            Row multipliers; ``None`` counts as zero.
        y_bounds : array_like, shape (n,), optional
            Bound multipliers; ``None`` counts as zero.

        Returns
        -------
        float
            The gap (>= 0).

        Raises
        ------
        InvalidArgumentError
            If a vector is not real or has the wrong shape.
        """
        x = self._point(x, "x")
        gap = float(x @ (self.P @ x) + self.q @ x)
        if y is not None:
            gap += _support(self.l, self.u, point_arg("y", y, self.m, copy=False))
        if y_bounds is not None:
            lb, ub = self._bounds
            gap += _support(lb, ub, self._point(y_bounds, "y_bounds"))
        return abs(gap)

    def _point(self, z: Any, name: str) -> np.ndarray:
        return point_arg(name, z, self.n, copy=False)


# ---------------------------------------------------------------- helpers
def _support(lo: np.ndarray, hi: np.ndarray, y: np.ndarray) -> float:
    """``sum(hi max(y, 0) + lo min(y, 0))`` over the finite entries of ``hi`` and ``lo``."""
    up, down = np.isfinite(hi), np.isfinite(lo)
    return float(hi[up] @ np.maximum(y[up], 0.0) + lo[down] @ np.minimum(y[down], 0.0))


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _side(name: str, value: Any, size: int, default: float) -> np.ndarray:
    """Validate a bound vector; ``None`` becomes a constant array."""
    if value is None:
        return _read_only(np.full(size, default))
    vec = vector_arg(name, value, size, allow_inf=True)
    if (vec == -default).any():
        i = int(np.flatnonzero(vec == -default)[0])
        kind = "a lower" if default < 0 else "an upper"
        raise InvalidQPError(f"{name}[{i}] = {vec[i]}: {kind} bound cannot be {-default:+}")
    return vec


def _check_order(lo_name: str, lo: np.ndarray, hi_name: str, hi: np.ndarray) -> None:
    if (lo > hi).any():
        bad = np.flatnonzero(lo > hi)
        i = int(bad[0])
        raise InvalidQPError(
            f"{lo_name}[{i}] = {lo[i]} > {hi_name}[{i}] = {hi[i]} "
            f"({bad.size} entr{'y' if bad.size == 1 else 'ies'} with {lo_name} > {hi_name})"
        )


def _check_symmetric(P: Matrix) -> None:
    if isinstance(P, np.ndarray):
        asym = float(np.max(np.abs(P - P.T))) if P.size else 0.0
        scale = float(np.max(np.abs(P))) if P.size else 0.0
    else:
        asym = abs(P - P.T).max() if P.nnz else 0.0
        scale = abs(P).max() if P.nnz else 0.0
    if asym > SYMMETRY_RTOL * max(1.0, float(scale)):
        raise InvalidQPError(f"P must be symmetric (full matrix, both triangles): max |P - P.T| = {float(asym):.3g}")


def _sparse_pattern(csc: sp.csc_matrix) -> tuple[bytes, bytes]:
    return (csc.indptr.tobytes(), csc.indices.tobytes())
