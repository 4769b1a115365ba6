"""The native handles of a set-up DAQP backend, for a caller that updates and solves from compiled code.

:class:`NativeHandles` is the part of :class:`solvers.daqp_.DAQPBackend` that such a caller uses
(:mod:`lmpc_cvx.step` with DAQP on the condensed form): the handles of the workspace
(:meth:`~NativeHandles.native_handles`), the status of an exit flag, the count of a compiled solve
and the :class:`~solvers.QPSolution` of an answer that is not a usable one, each as
:meth:`~solvers.BackendBase.resolve` would give it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import NativeSolverError
from .qp import QP, Status

#: DAQP's exit flags as (status value, message), as :meth:`NativeHandles.native_status` gives them.
_FLAGS: dict[int, tuple[str, str]] = {}

#: The names whose instance attributes rule out native handles (a patched instance).
_OWN = frozenset(
    (
        "_update",
        "_solve",
        "_run",
        "_primal",
        "_complete",
        "_load_sides",
        "_x",
        "_form_least_distance",
        "solve",
        "resolve",
        "status_map",
        "_messages",
    )
)


class NativeHandles:
    """The compiled caller's access to a DAQP backend's workspace (a mixin of :class:`~solvers.daqp_.DAQPBackend`).

    The class that mixes it in sets ``_native_class = True`` in its own body: a subclass of it (which
    may load, solve or read answers otherwise) gets no handles.
    """

    _native_handles: tuple[Any, Any, int] | None = (
        None  # (the model, its handles, the size of the instance dict last checked)
    )
    _model: Any
    _structure: Any
    _loaded_time_limit: Any
    updates: int
    _call_time_limit: Any

    def native_handles(self, structure: Any = None) -> Any:
        """The C handles of the set-up workspace for a compiled caller, or None.

        For a caller that makes DAQP's update and solve itself, in compiled code
        (:func:`solvers.daqp_compiled.update`, :func:`solvers.daqp_compiled.solve`): the same calls
        on the same workspace as :meth:`~solvers.BackendBase.solve` makes for a QP of the structure
        the solver is set up for, after the QP's numbers are written into the returned handles'
        ``arrays`` (the backend's own, as ``_update`` writes them). After a compiled solve the
        caller reports it with :meth:`native_solved` (or turns it into an answer with
        :meth:`native_answer`); it must not use the handles after another setup (they belong to
        the model of this setup).

        Parameters
        ----------
        structure : QPStructure, optional
            The structure of the caller's QP: no handles unless the solver is set up for it.

        Returns
        -------
        solvers.daqp_native.DAQPNative or None
            ``None`` before a setup, for another structure, while a time limit is loaded (the
            next :meth:`solve` unloads it), for a subclass or an instance with a method of its
            own (either may load a QP, solve it or read its answer otherwise), or if the
            binding's problem struct was not found after the setup
            (:func:`solvers.daqp_native.locate`).
        """
        model = getattr(self, "_model", None)
        found = self._native_handles
        if model is None or self._structure is None or found is None or found[0] is not model:
            return None
        if structure is not None and structure is not self._structure and structure != self._structure:
            return None
        if self._loaded_time_limit is not None:
            return None
        if "_native_class" not in type(self).__dict__:
            return None  # a subclass may load, solve or read answers otherwise
        own = vars(self)
        if len(own) != found[2]:  # an attribute added since the last look: patched methods rule the handles out
            if not _OWN.isdisjoint(own):
                return None
            self._native_handles = (found[0], found[1], len(own))
        return found[1]

    def native_status(self, flag: int) -> tuple[str, str]:
        """The status value and message that :meth:`resolve` gives for DAQP's exit flag ``flag``.

        Parameters
        ----------
        flag : int
            DAQP's exit flag.

        Returns
        -------
        status : str
            The :class:`~solvers.Status` value.
        message : str
            DAQP's message.
        """
        known = _FLAGS.get(flag)
        if known is None:
            message = type(self)._messages.get(flag)  # type: ignore[attr-defined]
            status = type(self).status_map.get(flag, Status.UNKNOWN)  # type: ignore[attr-defined]
            known = _FLAGS[flag] = (status.value, f"exit flag {flag}" if message is None else message)
        return known

    def native_solved(self) -> None:
        """Count a compiled update and solve on :meth:`native_handles` as :meth:`resolve` counts its own."""
        self.updates += 1
        self._call_time_limit = None

    def native_answer(self, qp: QP, native: Any, flag: int, iterations: int, times: tuple[float, ...]) -> Any:
        """The :class:`~solvers.QPSolution` of a compiled update and solve whose answer is not a usable one.

        What :meth:`resolve` returns for the same answer: a failed update (``iterations < 0``) is a
        ``SOLVER_ERROR`` naming the flag (and resets the solver); a solve is read from the
        handles' ``result``, ``y`` and ``lam`` as :meth:`solve` reads DAQP's answer.

        Parameters
        ----------
        qp : QP
            The QP that was loaded into the handles' arrays.
        native : DAQPNative
            The handles used.
        flag, iterations : int
            DAQP's exit flag (the update's when it failed) and iterations (-1: the update failed).
        times : tuple of float
            :func:`time.perf_counter` before the update, after it and after the solve.

        Returns
        -------
        QPSolution
            The answer.
        """
        t0, updated, solved = times
        backend: Any = self  # the backend that mixes this in (its answer machinery)
        if iterations < 0:
            failure = NativeSolverError(f"DAQP update failed with exit flag {flag}")
            return backend._crashed(qp, failure, t0, updated)
        self.native_solved()
        result = native.result
        info = {  # what Model.solve returns
            "solve_time": float(result[6]),
            "setup_time": 0.0,
            "iterations": int(iterations),
            "nodes": int(result.view(np.int32)[10]),
            "lam": native.lam.copy(),
        }
        handle = (native.y.copy(), float(result[2]), int(flag), info)  # DAQP's answer (y = x but in ldp)
        try:
            return backend._finish(qp, backend._complete(qp, handle), updated - t0, solved - updated, t0)
        except Exception as exc:
            return backend._crashed(qp, exc, t0, updated)
