"""Backend for `DAQP <https://darnstrom.github.io/daqp/>`_ 0.11 (dual active set, dense).

DAQP solves ``min 0.5 x'Hx + f'x  s.t.  blower <= [I; A] x <= bupper``
where the first ``n`` entries of the bound vectors are simple bounds on the
variables (only when the QP has bounds). Equality rows and fixed variables
are flagged with ``sense = 5`` (equality). Matrices are passed dense.

Update path: ``daqp.Model.update(H=, f=, A=, bupper=, blower=)`` on the
existing workspace; DAQP keeps the working set of the previous solve, which
is the warm start that matters for an active-set method. A caller's
``warm_start`` is used as ``primal_start`` when the workspace is (re)built
and ignored on the update path (the previous working set is better). DAQP
keeps views of the arrays it is given, so they belong to the backend:
allocated at setup (dense ``H`` and ``A``, the stacked bound vectors) and
refreshed in place from each QP.
:meth:`~solvers.base.BackendBase.bare_call`: ``Model.update`` with the same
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
from ._options import TINY, native_text, rejected
from ._quiet import captured_c_output
from .base import _PLAIN_SCALARS, BackendBase, RawResult, _scalar, is_integer, is_real, scalar_fields
from .daqp_native import locate
from .errors import NativeSolverError
from .qp import QP, Status

__all__ = ["DAQPBackend"]

#: DAQP's ``sense`` flag for an equality constraint.
_EQUALITY = 5


class DAQPBackend(BackendBase):
    """DAQP.

    ``eps_abs`` maps to ``primal_tol`` (allowed constraint violation);
    ``eps_rel`` is not used (the dual tolerance stays at DAQP's default);
    ``max_iter`` maps to ``iter_limit`` and ``time_limit`` to ``time_limit``.
    ``P`` should be positive definite; for a singular ``P`` DAQP's automatic
    proximal regularization (``eps_prox < 0``, the default) is used.
    """

    name = "daqp"
    fresh_results = True  # DAQP returns copies of x and of its multipliers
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
    _native_handles: tuple[Any, Any] | None = None  # (the model, its native handles or None)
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

    def _setup(self, qp: QP, warm_start: np.ndarray | None) -> None:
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
        self._arrays = {"H": self._H.out, "f": self._f, "A": self._A.out, "bupper": bupper, "blower": blower}
        # What update is given: not an A without rows (DAQP's update indexes its first entry).
        self._updated = {key: value for key, value in self._arrays.items() if value.size or key != "A"}
        self._plain_info: bool | None = None  # whether DAQP's info holds Python numbers only (besides lam)
        current = model.settings
        current.update(self._native_settings())
        model.settings = current
        flag, _ = model.setup(sense=self._sense, primal_start=warm_start, **self._arrays)
        if flag < 0:
            raise NativeSolverError(f"DAQP setup failed with exit flag {flag}")
        self._model = model
        self._configured_time_limit = float(model.settings["time_limit"])
        # The C handles for compiled callers (see native_handles), found while the problem is known to
        # point at this object's arrays.
        arrays = self._arrays
        self._native_handles = (model, locate(model, arrays, arrays["f"].shape[0], bupper.shape[0], n_bounds))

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
        flag = self._model.update(**self._updated)
        if flag is not None and flag < 0:
            raise NativeSolverError(f"DAQP update failed with exit flag {flag}")

    def _solve(self, qp: QP, warm_start: np.ndarray | None) -> RawResult:
        return self._complete(qp, self._run(qp, warm_start))

    def _run(self, qp: QP, warm_start: np.ndarray | None) -> Any:
        return self._model.solve()  # (x, fval, exitflag, info)

    def _primal(self, qp: QP, handle: Any) -> tuple[Any, Any, Any, Any]:
        x, _, flag, info = handle
        message = self._messages.get(flag)
        return x, flag, f"exit flag {flag}" if message is None else message, info.get("iterations")

    def _complete(self, qp: QP, handle: Any) -> RawResult:
        x, fval, flag, info = handle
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
        """
        arrays = {key: value.copy() for key, value in self._updated.items()}
        update, solve = self._model.update, self._model.solve

        def bare() -> Any:
            update(**arrays)
            return solve()

        return bare

    def _reset(self) -> None:
        self._model = None
        self._arrays = self._updated = {}
        self._native_handles = None

    def native_handles(self) -> Any:
        """The C handles of the set-up workspace for a compiled caller, or None.

        For a caller that makes DAQP's update and solve itself, in compiled code
        (:func:`solvers.daqp_native.update_and_solve`): the same calls on the same
        workspace as :meth:`~solvers.BackendBase.solve` makes for a QP of the structure the
        solver is set up for, after the QP's numbers are written into the returned
        handles' ``arrays`` (the backend's own, as ``_update`` writes them). The caller
        counts the update (:attr:`updates`) and must not use the handles while a time
        limit is loaded or after another setup (they belong to the model of this setup).

        Returns
        -------
        solvers.daqp_native.DAQPNative or None
            ``None`` before a setup, for a subclass or an instance with a method of its own
            (either may load a QP, solve it or read its answer otherwise), or if the binding's
            problem struct was not found after the setup (:func:`solvers.daqp_native.locate`).
        """
        model = getattr(self, "_model", None)
        found = self._native_handles
        if model is None or self._structure is None or found is None or found[0] is not model:
            return None
        if type(self) is not DAQPBackend or not _OWN.isdisjoint(vars(self)):
            return None  # a subclass or a patched instance may load, solve or read answers otherwise
        return found[1]


#: The names whose instance attributes rule out native handles (a patched instance).
_OWN = frozenset(
    ("_update", "_solve", "_run", "_primal", "_complete", "_load_sides", "solve", "resolve", "status_map", "_messages")
)


@functools.cache
def _defaults() -> dict[str, Any]:
    """DAQP's default settings (``daqp.Model().settings``)."""
    return dict(importlib.import_module("daqp").Model().settings)
