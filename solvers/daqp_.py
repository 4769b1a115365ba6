"""Backend for `DAQP <https://darnstrom.github.io/daqp/>`_ 0.11 (dual active set, dense).

DAQP solves ``min 0.5 x'Hx + f'x  s.t.  blower <= [I; A] x <= bupper``
where the first ``n`` entries of the bound vectors are simple bounds on the
variables (only when the QP has bounds). Equality rows and fixed variables
are flagged with ``sense = 5`` (equality). Matrices are passed dense.

Factorization (the ``factorization`` option): DAQP factors ``H = R'R`` and inverts ``R``
on every update, with loops over packed storage. With ``"ldp"`` the backend forms that
change of variables itself (:mod:`solvers.ldp`, compiled kernels that vectorize) and gives
DAQP the problem in ``y = R x``, whose Hessian is the identity: ``min 0.5 y'y + (U'f)'y``
s.t. ``blower <= [U; A U] y <= bupper`` (``U = R^{-1}``; the simple bounds become rows), so
that DAQP's update has nothing to factor; the answer is ``x = U y`` and the multipliers are
the QP's. ``"daqp"`` gives DAQP the QP as it is. ``"auto"`` (the default) takes ``"ldp"``
for a QP of at least :data:`LDP_MIN_VARIABLES` variables (below that DAQP's own
factorization is as fast) when Numba compiles the kernels. A ``P`` that is not positive definite, or whose condition
estimate exceeds :data:`solvers.ldp.COND_LIMIT` (where DAQP regularizes or refines), is
left to DAQP: the backend sets DAQP up with the QP as it is, for the rest of that structure.

Update path: ``daqp.Model.update(H=, f=, A=, bupper=, blower=)`` on the
existing workspace (with ``"ldp"``: ``f=, A=, bupper=, blower=``, the identity Hessian
unchanged); DAQP keeps the working set of the previous solve, which
is the warm start that matters for an active-set method. A caller's
``warm_start`` is used as ``primal_start`` when the workspace is (re)built
and ignored on the update path (the previous working set is better). DAQP
keeps views of the arrays it is given, so they belong to the backend:
allocated at setup (dense ``H`` and ``A``, the stacked bound vectors) and
refreshed in place from each QP.
:meth:`~solvers.timing.BareCalls.bare_call`: ``Model.update`` with the same
five arrays and ``Model.solve()``, whose ``(x, fval, exitflag, info)`` it
returns.

Settings: the keys of ``daqp.Model().settings``. DAQP checks neither types
nor ranges (it truncates a float iteration limit, for instance), so each
value must have the type of DAQP's default for that key (an integer for an
integer setting, a real number for a float one); the settings are then
loaded into a model set up for a one-variable QP. DAQP's ``time_limit`` of
0 means no limit.
Time limit: ``time_limit`` of a single solve is loaded by assigning
``Model.settings``.
Extras: the scalar entries of DAQP's info (``solve_time``, ``setup_time``,
``iterations``, ``nodes``) and ``fval``.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from ._buffers import DenseRows
from ._quiet import captured_c_output
from .answers import RawResult
from .backend import BackendBase
from .daqp_handles import NativeHandles
from .daqp_native import locate
from .errors import InvalidOptionError, NativeSolverError
from .extras import _PLAIN_SCALARS, _scalar, scalar_fields
from .ldp import AVAILABLE as _COMPILED
from .ldp import least_distance, primal
from .options import TINY, is_integer, is_real, native_text, rejected
from .qp import QP, Status

__all__ = ["FACTORIZATIONS", "LDP_MIN_VARIABLES", "DAQPBackend"]

#: DAQP's ``sense`` flag for an equality constraint.
_EQUALITY = 5

#: The values of the ``factorization`` option.
FACTORIZATIONS = ("auto", "daqp", "ldp")
#: The fewest variables for which ``factorization="auto"`` forms the least-distance problem.
#: Measured on a 2-core x86-64 machine (AMD EPYC, DAQP 0.11), update and solve of dense QPs with
#: one row and a box: the least-distance form costs the same as DAQP's own factorization at 24
#: variables, 8 % less at 32, 34 % less at 60 and 43 % less at 80 (``docs/performance.md``).
LDP_MIN_VARIABLES = 32


class DAQPBackend(NativeHandles, BackendBase):
    """DAQP.

    ``eps_abs`` maps to ``primal_tol`` (allowed constraint violation);
    ``eps_rel`` is not used (the dual tolerance stays at DAQP's default);
    ``max_iter`` maps to ``iter_limit`` and ``time_limit`` to ``time_limit``.
    ``P`` should be positive definite; for a singular ``P`` DAQP's automatic
    proximal regularization (``eps_prox < 0``, the default) is used.
    """

    name = "daqp"
    fresh_results = True  # DAQP returns copies of x and of its multipliers
    exact_active_set = True  # a dual active-set method: its working set's KKT system solved by factorization
    #: the solver takes dense matrices only: a sparse QP is scattered into dense arrays
    dense_only = True
    package = "daqp"
    extra = "daqp"
    default_eps_abs = 1e-9
    default_eps_rel = 0.0
    default_max_iter = 10000
    option_checks = MappingProxyType(
        {"primal_tol": "tolerance", "iter_limit": "iterations", "time_limit": "seconds_or_zero"}
    )
    # Keyed by DAQP's integer exit flags (daqp/include/constants.h).
    status_map = MappingProxyType(
        {
            1: Status.OPTIMAL,  # DAQP_EXIT_OPTIMAL
            2: Status.OPTIMAL_INACCURATE,  # DAQP_EXIT_SOFT_OPTIMAL (soft constraints relaxed)
            -1: Status.PRIMAL_INFEASIBLE,  # DAQP_EXIT_INFEASIBLE
            -2: Status.NUMERICAL_ERROR,  # DAQP_EXIT_CYCLE
            -3: Status.DUAL_INFEASIBLE,  # DAQP_EXIT_UNBOUNDED
            -4: Status.MAX_ITERATIONS,  # DAQP_EXIT_ITERLIMIT
            -5: Status.NUMERICAL_ERROR,  # DAQP_EXIT_NONCONVEX
            -6: Status.NUMERICAL_ERROR,  # DAQP_EXIT_OVERDETERMINED_INITIAL
            -7: Status.TIME_LIMIT,  # DAQP_EXIT_TIMELIMIT
            -8: Status.SOLVER_ERROR,  # DAQP_EXIT_UNSUPPORTED
        }
    )
    _native_class = True  # native handles for this class, not for its subclasses (NativeHandles)
    # A plain dict (read on every solve; dict.get is the cheapest lookup).
    _messages: ClassVar[dict[int, str]] = {
        1: "optimal",
        2: "soft optimal",
        -1: "infeasible",
        -2: "cycling",
        -3: "unbounded",
        -4: "iteration limit",
        -5: "nonconvex",
        -6: "overdetermined initial working set",
        -7: "time limit",
        -8: "unsupported",
    }

    def __init__(
        self,
        *,
        eps_abs: float | None = None,
        eps_rel: float | None = None,
        max_iter: int | None = None,
        time_limit: float | None = None,
        verbose: bool = False,
        settings: Mapping[str, Any] | None = None,
        factorization: str = "auto",
    ) -> None:
        """See :class:`~solvers.BackendBase`; ``factorization`` is one of :data:`FACTORIZATIONS`.

        ``"daqp"``: DAQP factors ``P`` itself; ``"ldp"``: the backend gives DAQP the
        least-distance problem (see the module); ``"auto"``: ``"ldp"`` from
        :data:`LDP_MIN_VARIABLES` variables on.
        """
        super().__init__(
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            max_iter=max_iter,
            time_limit=time_limit,
            verbose=verbose,
            settings=settings,
        )
        if not (isinstance(factorization, str) and factorization in FACTORIZATIONS):
            raise InvalidOptionError(
                f"factorization must be one of {', '.join(map(repr, FACTORIZATIONS))}, got {factorization!r}",
                option="factorization",
                backend=self.name,
                valid=list(FACTORIZATIONS),
            )
        self.factorization = factorization
        #: whether the current setup gives DAQP the least-distance problem (see the module)
        self.least_distance = False

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        return frozenset(_defaults())

    @classmethod
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Check types against DAQP's defaults and set a one-variable QP up; raise InvalidOptionError."""
        defaults = _defaults()
        for key, value in values.items():
            default = defaults.get(key)
            if isinstance(default, int) and not is_integer(value):
                raise rejected(backend, f"must be an integer (DAQP's default is {default!r}), got {value!r}", key)
            if isinstance(default, float) and not is_real(value):
                raise rejected(backend, f"must be a real number (DAQP's default is {default!r}), got {value!r}", key)
        daqp = importlib.import_module("daqp")
        model = daqp.Model()
        with captured_c_output() as printed:
            try:
                current = model.settings
                current.update(values)
                model.settings = current
                flag, _ = model.setup(
                    H=TINY.P.copy(),
                    f=TINY.q.copy(),
                    A=np.zeros((0, 1)),
                    bupper=TINY.u.copy(),
                    blower=TINY.l.copy(),
                    sense=np.zeros(1, dtype=np.int32),
                )
                error = None if flag >= 0 else f"setup exit flag {flag}"
            except Exception as exc:
                error = f"{type(exc).__name__}: {exc}"
        if error is not None:
            raise rejected(backend, f"DAQP refused them ({native_text(printed) or error})")

    def _check_native_settings(self) -> None:
        self._probe(self._native_settings())

    def _native_settings(self) -> dict[str, Any]:
        values: dict[str, Any] = {"primal_tol": self.eps_abs, "iter_limit": self.max_iter}
        if self.time_limit is not None:
            values["time_limit"] = self.time_limit
        values.update(self.settings)
        return values

    def _setup(self, qp: QP, warm_start: np.ndarray | None, plain: bool = False) -> None:
        """Set DAQP up for ``qp`` (``plain``: with the QP as it is, whatever the option says)."""
        daqp = self.module()
        model = daqp.Model()
        equal = qp.eq_rows
        self._n_bounds = qp.n if qp.has_bounds else 0
        if self._n_bounds:
            equal = np.concatenate((qp.fixed_vars, equal))
        self._sense = np.where(equal, _EQUALITY, 0).astype(np.int32)
        # DAQP keeps views of the arrays given to setup and update, so they
        # are this object's: allocated here, refreshed in place by _update.
        self._H = DenseRows(qp.P, checked=True)
        self._A = DenseRows(qp.A)
        self._dense = not (sp.issparse(qp.P) or sp.issparse(qp.A))  # fixed by the structure
        self._f = np.array(qp.q, dtype=float)
        n_bounds = self._n_bounds
        bupper, blower = np.empty(n_bounds + qp.m), np.empty(n_bounds + qp.m)
        # [ub; u] and [lb; l]: views of the parts, refreshed by _load_sides.
        self._sides = (bupper[:n_bounds], blower[:n_bounds], bupper[n_bounds:], blower[n_bounds:])
        self._load_sides(qp)
        #: the QP as it is, the arrays that the bare call gives DAQP (and the plain setup)
        self._plain = {"H": self._H.out, "f": self._f, "A": self._A.out, "bupper": bupper, "blower": blower}
        self._plain_model: Any = None  # the bare call's DAQP in the least-distance setup
        self.least_distance = False
        if not plain and self._wants_least_distance(qp.n):
            n = qp.n
            self._factors = (np.zeros((n, n)), np.zeros((n, n)))  # L and U (solvers.ldp.factor)
            self._M, self._g = np.zeros((n_bounds + qp.m, n)), np.zeros(n)
            self.least_distance = self._form_least_distance()
        if self.least_distance:
            L = self._factors[0]
            self._arrays = {"H": np.eye(qp.n), "f": self._g, "A": self._M, "bupper": bupper, "blower": blower}
            if warm_start is not None:
                warm_start = L.T @ warm_start  # y = R x
        else:
            self._arrays = self._plain
        # What update is given: not an A without rows (DAQP's update indexes its first entry), and
        # not the least-distance problem's Hessian (the identity, never changed).
        skip = "H" if self.least_distance else None
        self._updated = {k: v for k, v in self._arrays.items() if (v.size or k != "A") and k != skip}
        self._plain_info: bool | None = None  # whether DAQP's info holds Python numbers only (besides lam)
        self._model = self._new_model(model, self._arrays, warm_start)
        self._configured_time_limit = float(model.settings["time_limit"])
        # The C handles for compiled callers (see native_handles), found while the problem is known to
        # point at this object's arrays (DAQP's simple bounds: none in the least-distance problem).
        arrays = self._arrays
        ms = 0 if self.least_distance else n_bounds
        found = locate(model, arrays, arrays["f"].shape[0], bupper.shape[0], ms)
        if found is not None and self.least_distance:
            found.least_distance(*self._factors)
        self._native_handles = (model, found, -1)

    def _new_model(self, model: Any, arrays: dict[str, np.ndarray], warm_start: np.ndarray | None) -> Any:
        """``model`` with this backend's settings, set up with ``arrays``."""
        current = model.settings
        current.update(self._native_settings())
        model.settings = current
        flag, _ = model.setup(sense=self._sense, primal_start=warm_start, **arrays)
        if flag < 0:
            raise NativeSolverError(f"DAQP setup failed with exit flag {flag}")
        return model

    def _wants_least_distance(self, n: int) -> bool:
        """Whether the option asks for the least-distance problem for ``n`` variables."""
        if self.factorization == "auto":
            return _COMPILED and n >= LDP_MIN_VARIABLES
        return self.factorization == "ldp"

    def _form_least_distance(self) -> bool:
        """The least-distance problem of the loaded QP (:func:`solvers.ldp.least_distance`); False if unusable."""
        L, U = self._factors
        plain = self._plain
        return bool(least_distance(plain["H"], plain["f"], plain["A"], self._n_bounds > 0, L, U, self._M, self._g))

    def _apply_time_limit(self, seconds: float | None) -> None:
        if seconds is None:
            seconds = self._configured_time_limit
        elif math.isinf(seconds):
            seconds = 0.0  # DAQP: no limit
        current = self._model.settings
        current["time_limit"] = seconds
        self._model.settings = current

    def _load_sides(self, qp: QP) -> None:
        ub_part, lb_part, u_part, l_part = self._sides
        if self._n_bounds:
            ub, lb = qp.ub, qp.lb
            if ub is None:
                ub_part.fill(np.inf)
            else:
                ub_part[...] = ub
            if lb is None:
                lb_part.fill(-np.inf)
            else:
                lb_part[...] = lb
        u_part[...] = qp.u
        l_part[...] = qp.l

    def _update(self, qp: QP) -> None:
        if self._dense:  # the condensed form: plain copies
            self._H.out[...] = qp.P
            self._A.out[...] = qp.A
        else:
            self._H.load(qp.P)
            self._A.load(qp.A)
        self._f[...] = qp.q
        self._load_sides(qp)
        if self.least_distance and not self._form_least_distance():
            # P is no longer positive definite (or is ill-conditioned): DAQP takes the QP as it is
            self._setup(qp, None, plain=True)
            self.setups += 1
            return
        flag = self._model.update(**self._updated)
        if flag is not None and flag < 0:
            raise NativeSolverError(f"DAQP update failed with exit flag {flag}")

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        return self._model.solve()  # (x, fval, exitflag, info)

    def _x(self, y: Any) -> Any:
        """The QP's answer from DAQP's: ``x = U y`` in the least-distance setup, else ``y`` itself."""
        if not self.least_distance:
            return y
        x = np.empty_like(y)
        primal(self._factors[1], y, x)
        return x

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        y, _, flag, info = handle
        x = self._x(y)
        message = self._messages.get(flag)
        return x, flag, f"exit flag {flag}" if message is None else message, info.get("iterations")

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        y, fval, flag, info = handle
        x = self._x(y)
        n_bounds = self._n_bounds
        # info is DAQP's new dict: its entries but "lam" are the extras. They are
        # C numbers made Python numbers by DAQP's binding (the same types on
        # every solve: checked once); anything else goes through scalar_fields.
        lam = info.pop("lam")
        plain = self._plain_info
        if plain is None:
            plain = self._plain_info = _PLAIN_SCALARS.issuperset(map(type, info.values()))
        extras = info if plain else scalar_fields(info)
        value = fval if type(fval) is float else _scalar(fval)
        if value is not None:
            extras["fval"] = value
        message = self._messages.get(flag)
        # Fields in order (_make is cheaper than keywords): x, y, y_bounds, code, message,
        # iterations, setup_time, solve_time, extras.
        return RawResult._make(
            (
                x,
                lam[n_bounds:],
                lam[:n_bounds] if n_bounds else None,
                flag,
                f"exit flag {flag}" if message is None else message,
                info.get("iterations"),
                None,
                None,
                extras,
            )
        )

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """``Model.update(H=, f=, A=, bupper=, blower=)`` and ``Model.solve()``.

        The function returns what ``Model.solve()`` returns: ``(x, fval, exitflag, info)``.
        It gives DAQP the QP as it is, also in the least-distance setup (on a DAQP of its own,
        set up on the first call after a setup): DAQP's own call on the QP, factorization included.
        """
        plain = self._plain
        arrays = {key: value.copy() for key, value in plain.items() if value.size or key != "A"}
        model = self._model
        if self.least_distance:
            model = self._plain_model
            if model is None:
                daqp = self.module()
                model = self._plain_model = self._new_model(daqp.Model(), plain, warm_start)
        update, solve = model.update, model.solve

        def bare() -> Any:
            update(**arrays)
            return solve()

        return bare

    def _reset(self) -> None:
        self._model = self._plain_model = None
        self._arrays = self._updated = self._plain = {}
        self._native_handles = None
        self.least_distance = False


@functools.cache
def _defaults() -> dict[str, Any]:
    """DAQP's default settings (``daqp.Model().settings``)."""
    return dict(importlib.import_module("daqp").Model().settings)
