"""The steps of :class:`~lmpc_cvx.step.pipeline.Pipeline` made in one compiled call, on a backend's own arrays.

A mixin of the pipeline: its prepare and finish kernels with DAQP's update and solve between them
(the condensed form, :func:`~lmpc_cvx.step.compiled.condensed_step` with ``mode=WHOLE``, and
``SHIFTED`` with the previous plan), or with HPIPM's load and active-set guess (the sparse form,
:func:`~lmpc_cvx.step.compiled.hpipm_step`). The arguments that stay the same from step to step
are packed once (:mod:`solvers.packing`), and the calls are given their words.
:mod:`lmpc_cvx.step.fused` takes a step through them.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numba
import numpy as np

from solvers import InvalidArgumentError, packing

from .._validation import FloatArray
from ..kernels import background
from ..vehicles.frames import NX
from . import compiled
from .compiled import SHIFTED, WHOLE
from .phases import CONTRACTION

__all__ = ["DERIVATIVES_GIVEN", "OneCallSteps"]

#: The kind of a trajectory whose derivatives are computed in Python.
DERIVATIVES_GIVEN = 0
#: The compilations of the HPIPM call in a second process, per argument types, with their start
#: (:func:`time.monotonic`): one per types in a process, whatever the pipelines that wait for it.
_COMPILING: dict[tuple[Any, ...], tuple[Any, float]] = {}


class OneCallSteps:
    """The one-call steps of the pipeline (a mixin of :class:`~lmpc_cvx.step.pipeline.Pipeline`)."""

    buffers: Any
    builder: Any
    horizon: int
    n: int
    _clock: int
    _timespec: np.ndarray
    _daqp: tuple[Any, Any]  # (the handles, their arguments of the DAQP step or None)
    _A: Any
    _l: np.ndarray
    _u: np.ndarray
    _perm: np.ndarray
    _prepared: tuple[bool, float]
    _z: np.ndarray
    _hpipm_compiling: tuple[Any, Any]
    _hpipm_packed: tuple[Any, ...] = ()  # (handles, P and its arrays, A's arrays, lb, ub, their Packed)

    def _derivatives(self, t: float) -> None:
        """The trajectory's derivatives into the buffers (the pipeline's)."""
        raise NotImplementedError

    def hessian(self) -> Any:
        """The sparse form's Hessian at the cost scale (:meth:`lmpc_cvx.step.pipeline.Pipeline.hessian`)."""
        raise NotImplementedError

    # --- 1-4 in one call --------------------------------------------------------------------------
    def daqp_step(
        self, t: float, x: FloatArray, previous: FloatArray | None, settings: tuple[Any, ...], native: Any
    ) -> tuple[Any, ...]:
        """Prepare, DAQP's update and solve on the backend's workspace, and finish, in one compiled call.

        Parameters
        ----------
        t : float
            The time [s].
        x : ndarray, shape (6,)
            The measured state (finite).
        previous : ndarray, shape (N, n), optional
            The previous step's plan, rolled out a step on for the warm start (the kernel shifts
            it: :data:`~lmpc_cvx.step.compiled.SHIFTED`); ``None``: under ``h_sat``.
        settings : tuple
            :meth:`settings`.
        native : solvers.daqp_native.DAQPNative
            The backend's handles (:meth:`solvers.daqp_.DAQPBackend.native_handles`).

        Returns
        -------
        tuple
            :func:`~lmpc_cvx.step.compiled.condensed_step`'s answer, then the plan's
            thrusts, states and first thrust (as :meth:`finish`).
        """
        b = self.buffers
        if settings[0] == DERIVATIVES_GIVEN:
            self._derivatives(t)
        out = (np.empty((self.horizon, self.n)), np.empty((self.horizon + 1, NX)), np.empty(self.n))
        cached = self._daqp
        daqp = cached[1] if cached[0] is native else self._daqp_arguments(native)
        if daqp is None:  # its arrays do not pack: nothing done
            return (compiled.NOT_PACKED, 0, 0, 2, 0.0, 0.0, 0.0, *out)
        kernel: Any = compiled.condensed_step
        mode = WHOLE if previous is None else WHOLE | SHIFTED
        answer = kernel(daqp[0].words, daqp[1], x, b.plan(previous), native.x, t, settings, out, self._clock, mode)
        return (*answer, *out)

    def hpipm_step(
        self, t: float, x: FloatArray, previous: FloatArray | None, settings: tuple[Any, ...], hpipm: Any
    ) -> Any:
        """Prepare, the QP's rows, HPIPM's load and active-set guess on the backend's arrays, and finish, in one call.

        Parameters
        ----------
        t : float
            The time [s].
        x : ndarray, shape (6,)
            The measured state (finite).
        previous : ndarray, shape (N, n), optional
            The previous step's plan, rolled out a step on for the warm start (the kernel
            shifts it); ``None``: under ``h_sat``.
        settings : tuple
            :meth:`settings`.
        hpipm : tuple
            The backend's handles (:meth:`solvers.hpipm_handles.GuessHandles.guess_handles`, for
            :meth:`hessian`).

        Returns
        -------
        tuple
            :func:`~lmpc_cvx.step.compiled.hpipm_step`'s answer but ``rhs``, then the plan's
            thrusts, states and first thrust (as :meth:`finish`); :meth:`qp` then gives the QP
            whose numbers the call wrote.
        """
        if settings[0] == DERIVATIVES_GIVEN:
            self._derivatives(t)
        out = (np.empty((self.horizon, self.n)), np.empty((self.horizon + 1, NX)), np.empty(self.n))
        kernel: Any = compiled.hpipm_step
        if self._hpipm_stable(hpipm) is None:  # its arrays do not pack: nothing done
            return (compiled.NOT_PACKED, 0, 0, 2, 0.0, 0.0, 0.0, *out)
        *answer, rhs = kernel(*self._hpipm_arguments(t, x, previous, settings, hpipm, out))
        self._prepared = (bool(settings[CONTRACTION]), rhs)
        return (*answer, *out)

    def _hpipm_arguments(self, t: float, x: Any, previous: Any, settings: Any, hpipm: Any, out: Any) -> tuple[Any, ...]:
        plan, shift = self.buffers.plan(previous), 0 if previous is None else 1
        return (self._hpipm_stable(hpipm).words, x, plan, shift, t, settings, out, self._clock)

    def _hpipm_stable(self, hpipm: Any) -> Any:
        """The arguments of :func:`~lmpc_cvx.step.compiled.hpipm_step` that do not change, packed.

        Packed once per handles, Hessian, constraint matrix (their arrays) and bounds
        (:data:`~lmpc_cvx.step.compiled.HPIPM_STABLE`); the :class:`~solvers.packing.Packed` is
        kept (it holds the arrays its words point to) until one of them changes. ``None`` where
        they do not pack (an array of other indices, a handle of another type: :meth:`hpipm_ready`
        then says to take the loop).
        """
        P, A, builder = self.hessian(), self._A, self.builder
        key = (hpipm, P, P.data, P.indices, P.indptr, A.data, A.indices, A.indptr, builder._lb, builder._ub)
        c = self._hpipm_packed
        if c and c[0] is hpipm and c[1] is P and c[2] is key[2] and c[3] is key[3] and c[4] is key[4]:
            if c[5] is key[5] and c[6] is key[6] and c[7] is key[7] and c[8] is key[8] and c[9] is key[9]:
                return c[10]
        b = self.buffers
        matrices = (self._perm, P.data, P.indices, P.indptr, A.data, A.indices, A.indptr)
        qp = (*matrices, b.q_scaled, self._l, self._u, builder._lb, builder._ub)
        try:
            packed = packing.pack((b.block, b.layout, qp, hpipm, self._z, self._timespec), compiled.HPIPM_STABLE)
        except InvalidArgumentError:
            packed = None
        self._hpipm_packed = (*key, packed)
        return packed

    def hpipm_ready(self, x: FloatArray, settings: tuple[Any, ...], hpipm: Any) -> bool:
        """Whether :meth:`hpipm_step` is compiled (or in Numba's cache) for ``hpipm``; else it is being compiled.

        It takes 10-20 s to compile where the cache is empty. With a second CPU
        (:mod:`lmpc_cvx.kernels.background`) a second process compiles it into the cache while
        this one steps on (the runner's loop, the same answers), and this says ``False`` until
        that process is done; without one, ``True``: the call compiles it here. One second
        process per argument types, for every pipeline of this process; one that takes longer
        than :data:`~lmpc_cvx.kernels.background.TIMEOUT` is stopped (with a warning), and the
        call compiles here.

        Parameters
        ----------
        x : ndarray, shape (6,)
            A measured state (its type).
        settings : tuple
            :meth:`settings`.
        hpipm : tuple
            The backend's handles.

        Returns
        -------
        bool
            Whether to make the call (``False`` also where the arguments do not pack).
        """
        if self._hpipm_stable(hpipm) is None:
            return False
        state = self._hpipm_compiling
        if state[0] is not hpipm:  # new handles: the call's types (the same for any handles, as packed), once a process
            out = (np.empty((self.horizon, self.n)), np.empty((self.horizon + 1, NX)), np.empty(self.n))
            types = tuple(map(numba.typeof, self._hpipm_arguments(0.0, x, None, settings, hpipm, out)))
            entry = _COMPILING.get(types)
            if entry is None:
                entry = _COMPILING[types] = (background.start([(compiled.hpipm_step, types)]), time.monotonic())
            state = self._hpipm_compiling = (hpipm, entry)
        compilation, started = state[1]
        if compilation.done():
            compilation.wait()  # reaped (a failed process: warned, and the call compiles here)
            return True
        if time.monotonic() - started > background.TIMEOUT:  # stopped: the call compiles here
            compilation.stop()
            warnings.warn(
                f"the background compilation of {', '.join(compilation.names)} took over "
                f"{background.TIMEOUT:g} s: this process compiles it",
                RuntimeWarning,
                stacklevel=2,
            )
            return True
        return False

    def _daqp_arguments(self, native: Any) -> tuple[Any, Any] | None:
        """The backend's DAQP arrays and handles as :func:`~lmpc_cvx.step.compiled.condensed_step` reads them.

        ``(stable, ldp)``: the block, its layout, DAQP's arrays and handles and the clock's
        scratch packed (:data:`~lmpc_cvx.step.compiled.CONDENSED_STABLE`), and the least-distance
        form ``(L, U, y)`` or ``None``; ``None`` where they do not pack (an array of another type).
        """
        b = self.buffers
        daqp = (
            *native.arrays,
            native.functions,
            native.work,
            native.qp,
            native.mask,
            native.pointers,
            native.expected,
            native.result,
            native.lam,
        )
        try:
            stable = packing.pack((b.block, b.layout, daqp, self._timespec), compiled.CONDENSED_STABLE)
        except InvalidArgumentError:
            self._daqp = (native, None)
            return None
        arguments = (stable, (native.L, native.U, native.y) if native.ldp else None)  # None: no least-distance code
        self._daqp = (native, arguments)
        return arguments
