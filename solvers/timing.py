"""Bare native calls: the solver's own per-step work, for benchmarks only.

:meth:`BareCalls.bare_call` and :meth:`BareCalls.bare_calls` return functions
that do what a hand-written loop on a solver's own API does per step, so that
timing them against :meth:`~solvers.BackendBase.solve` measures this
package's overhead. A backend provides them by implementing ``_bare``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from ._convert import warm_start_arg
from .errors import InvalidArgumentError, UnsupportedError
from .qp import QP, QPStructure

__all__ = ["BareCalls"]


class _Backend(Protocol):
    """What the bare calls use of a :class:`~solvers.BackendBase`."""

    name: str
    _call_time_limit: float | None

    def reset(self) -> None: ...

    def _new_setup(self, qp: QP, structure: QPStructure, x0: np.ndarray | None) -> None: ...

    def _update(self, qp: QP) -> None: ...

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]: ...

    def bare_call(self, qp: QP, warm_start: np.ndarray | None = None) -> Callable[[], Any]: ...


class BareCalls:
    """The bare native calls of a :class:`~solvers.BackendBase` (a base class of it)."""

    # Set by BackendBase and the backends.
    name: str
    _call_time_limit: float | None

    def bare_call(self: _Backend, qp: QP, warm_start: np.ndarray | None = None) -> Callable[[], Any]:
        """The native solver's own per-step work for ``qp``, as a function without arguments.

        Sets the native solver up for ``qp`` as a first :meth:`~solvers.BackendBase.solve` would
        (counted in :attr:`~solvers.BackendBase.setups`; the data are converted to the native
        layout once, here) and returns a function that does exactly what a
        hand-written loop on the solver's own API does per step for a QP of
        this structure: the native in-place update with these pre-converted
        arrays (and the warm start, where :meth:`~solvers.BackendBase.solve` passes one on the
        update path), then the native solve call. It converts, checks and
        builds nothing, so timing it against :meth:`~solvers.BackendBase.solve` on the same QP
        measures this package's overhead.

        The function owns copies of the data: later changes to the arrays of
        ``qp`` do not reach it. It drives the backend's native solver, so it
        shares that solver's state with later calls of :meth:`~solvers.BackendBase.solve` on QPs
        of the same structure; a structure change sets :meth:`~solvers.BackendBase.solve` up on a
        new native solver and leaves the function with the old one.

        Parameters
        ----------
        qp : QP
            The problem whose numbers every call loads.
        warm_start : ndarray, shape (n,), optional
            Primal guess, used as :meth:`~solvers.BackendBase.solve` uses it.

        Returns
        -------
        callable
            Takes no argument and returns what the native solve call returns
            (see each backend's docstring).

        Raises
        ------
        InvalidArgumentError
            If ``qp`` is not a :class:`~solvers.qp.QP` or ``warm_start`` is
            not a finite real vector of shape ``(n,)``.
        UnsupportedError
            If the backend has no native per-step call (a backend that does
            not implement ``_bare``; the cvxpy backends, see
            :mod:`solvers.cvxpy_`).
        NativeSolverError
            If the native setup fails.
        """
        if not isinstance(qp, QP):
            raise InvalidArgumentError(f"qp must be a solvers.QP, got {type(qp).__name__}")
        x0 = None if warm_start is None else warm_start_arg(qp, warm_start)
        if type(self)._bare is BareCalls._bare:
            raise UnsupportedError(f"backend {self.name!r} has no bare native call")
        self.reset()
        try:
            self._new_setup(qp, qp.structure, x0)
            self._call_time_limit = None
            return self._bare(qp, x0)
        except Exception:
            self.reset()
            raise

    def bare_calls(
        self: _Backend, qps: Sequence[QP], warm_starts: Sequence[np.ndarray | None] | None = None
    ) -> list[Callable[[], Any]]:
        """:meth:`bare_call` for QPs of one structure on one native solver: a function per QP.

        The native solver is set up for the first QP (as :meth:`bare_call` sets it up) and
        each function makes the native update with its own QP's numbers and the native solve,
        all on that one solver. Called in order, they are a hand-written loop over the QPs:
        each solve starts from what the one before left (the previous working set of an
        active-set solver, the previous iterate of a warm-started one), as in a closed loop,
        whereas a single :meth:`bare_call` called again and again re-solves a QP from its own
        answer.

        Parameters
        ----------
        qps : sequence of QP
            The problems, of one structure.
        warm_starts : sequence of ndarray or None, optional
            A primal guess per QP (or ``None``), used as :meth:`bare_call` uses it.

        Returns
        -------
        list of callable
            One function per QP, as :meth:`bare_call` returns it.

        Raises
        ------
        InvalidArgumentError
            If ``qps`` is empty, if an entry is not a :class:`~solvers.qp.QP` or has another
            structure than the first, or for a bad warm start (as :meth:`bare_call`).
        UnsupportedError, NativeSolverError
            As :meth:`bare_call`.
        """
        qps = list(qps)
        starts = [None] * len(qps) if warm_starts is None else list(warm_starts)
        if not qps or len(starts) != len(qps):
            raise InvalidArgumentError(
                f"qps must be a non-empty sequence with one warm start each, got {len(qps)} QPs "
                f"and {len(starts)} warm starts"
            )
        for i, qp in enumerate(qps):
            if not isinstance(qp, QP):
                raise InvalidArgumentError(f"qps[{i}] must be a solvers.QP, got {type(qp).__name__}")
            if qp.structure != qps[0].structure or qp.has_bounds != qps[0].has_bounds:
                raise InvalidArgumentError(f"qps[{i}] has another structure than qps[0]")
        calls = [self.bare_call(qps[0], starts[0])]
        try:
            for qp, start in zip(qps[1:], starts[1:]):
                x0 = None if start is None else warm_start_arg(qp, start)
                self._update(qp)  # the backend's arrays now hold this QP's numbers, which _bare copies
                calls.append(self._bare(qp, x0))
        except Exception:
            self.reset()
            raise
        return calls

    def _bare(self, qp: QP, warm_start: np.ndarray | None) -> Callable[[], Any]:
        """The per-step native calls for ``qp``, just set up (see :meth:`bare_call`; override)."""
        raise UnsupportedError(f"backend {self.name!r} has no bare native call")
