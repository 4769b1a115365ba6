"""The step pipeline of an LMPC: prepare (one kernel) -> the QP -> the backend -> finish (one kernel).

:class:`Pipeline` owns a controller's :class:`~lmpc_cvx.step.buffers.Buffers` and calls the
kernels of :mod:`lmpc_cvx.step.compiled` on them; every step of every configuration goes
through these calls (:mod:`lmpc_cvx.step.runner` loops around them):

1. :meth:`Pipeline.prepare` - the reference on the horizon, the law at the measured state,
   the warm start along it (or along a plan), the linearization and the QP's numbers with the
   row of (12e), in one kernel call;
2. :meth:`Pipeline.qp` - the :class:`~solvers.QP` of those numbers (views of the buffers,
   valid until the next prepare), at the run's cost scale;
3. the backend's solve, by the runner;
4. :meth:`Pipeline.finish` - the plan, the objective and the accepting branch of the
   certification of the first thrust, in one kernel call.

With DAQP on the condensed form, :meth:`Pipeline.daqp_step` makes 1-4 one compiled call (the
same kernel, :func:`~lmpc_cvx.step.compiled.condensed_step`, with DAQP's own update and solve
between the prepare and the finish).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from solvers import packing
from solvers.qp import QP, QPStructure

from .._validation import FloatArray
from ..control.certify import BOUND_PROJECTION_RTOL, CONTRACTION_RTOL
from ..formulation.condensed import CondensedQP
from ..formulation.problem import Weights
from ..formulation.sparse import SparseQP
from ..kernels import reference as reference_kernels
from ..kernels.dynamics import EULER
from ..kernels.qp import sparse_rows
from ..reference import _MIN_SPEED2 as MIN_SPEED2
from ..reference import Trajectory
from ..thrust import ThrustBox
from ..vehicles.frames import NX
from . import compiled, phases
from .buffers import Buffers
from .calls import DERIVATIVES_GIVEN, OneCallSteps
from .compiled import FINISH, PREPARE
from .phases import CONTRACTION

#: The trajectory kernels that the compiled step calls itself, by their kind.
_TRAJECTORIES: dict[Any, int] = {
    reference_kernels.sine_derivatives: reference_kernels.SINE,
    reference_kernels.figure_eight_derivatives: reference_kernels.FIGURE_EIGHT,
}
#: DAQP's arrays and handles in :func:`~lmpc_cvx.step.compiled.condensed_step`'s packed arguments
#: without DAQP's solve (a prepare, a finish): empty arrays and zero handles of the types the
#: template :data:`~lmpc_cvx.step.compiled.CONDENSED_STABLE` gives them.
NO_DAQP: tuple[Any, ...] = (
    *(np.zeros((0, 0)), np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0)),  # Hd, fd, Ad, bupper, blower
    np.zeros(2, dtype=np.int64),  # functions
    *(0, 0, 0),  # work, qp, mask
    *(np.zeros(5, dtype=np.uint64), np.zeros(5, dtype=np.uint64)),  # pointers, expected
    *(np.zeros(8), np.zeros(0)),  # result, lam
)


def _clock() -> int:
    """:func:`solvers.native.clock` (0 where the platform's clock cannot be read from compiled code)."""
    from solvers.native import clock

    return clock()


class Pipeline(OneCallSteps):
    """The kernels of one controller's steps on its buffers.

    Parameters
    ----------
    model : VehicleModel
        The controller's nominal model.
    trajectory : Trajectory
        The reference path.
    gains : tuple of ndarray
        ``(Kp, Kd)`` of the law (23).
    box : ThrustBox
        The thrust box of (12d).
    weights : Weights
        ``Q``, ``R``, ``P`` of (12a).
    horizon : int
        ``N``.
    dt : float
        The sampling period [s].
    integrator : str
        ``"euler"`` or ``"rk4"``.
    builder : CondensedQP or SparseQP
        The controller's QP builder: its form and the run's cost scale.
    speed_limit : float
        A predicted speed [m/s, rad/s] beyond which the warm start diverged.

    Attributes
    ----------
    buffers : Buffers
        The arrays of a step.
    form : str
        ``"condensed"`` or ``"sparse"``.
    """

    def __init__(
        self,
        model: Any,
        trajectory: Trajectory,
        gains: tuple[FloatArray, FloatArray],
        box: ThrustBox,
        weights: Weights,
        horizon: int,
        dt: float,
        integrator: str,
        builder: CondensedQP | SparseQP,
        speed_limit: float,
    ) -> None:
        self.buffers = b = Buffers(model, *gains, box, weights, horizon, dt, builder)
        self.box = box
        self.trajectory, self.builder, self.form = trajectory, builder, builder.form
        self.horizon, self.n, self.dt = horizon, box.n, float(dt)
        self._rk4 = True if integrator == "rk4" else EULER  # an Euler run compiles no RK4 code
        self._speed_limit, self._symmetric = float(speed_limit), bool(box.symmetric)
        self._clock, self._timespec = _clock(), np.zeros(2, dtype=np.int64)
        kernel: Any = trajectory._kernel
        self._kind = DERIVATIVES_GIVEN if kernel is None else _TRAJECTORIES.get(kernel[0], DERIVATIVES_GIVEN)
        # the trajectory's parameters as a tuple of three (no array in the settings: a tuple of
        # numbers costs compiled code no reference counts)
        given = () if self._kind == DERIVATIVES_GIVEN else tuple(float(p) for p in kernel[1])
        self._params = (*given, *(0.0,) * (3 - len(given)))
        self._settings: tuple[Any, ...] = (None, None, None, None)
        self._kernels: dict[Any, Any] = {}  # the addresses of the step's kernels, per types of the settings
        self._structures: dict[bool, QPStructure] = {}
        self._daqp: tuple[Any, Any] = (None, None)  # (the handles, their arguments of the DAQP step)
        self._prepared: tuple[bool, float] = (True, np.inf)  # (12e) on, its right-hand side (sparse form)
        #: The outputs and the solution a kernel call that makes no finish is given (never read).
        self._unused = (np.empty((horizon, self.n)), np.empty((horizon + 1, NX)), np.empty(self.n)), np.empty(0)
        self._hpipm_compiling: tuple[Any, Any] = (None, None)  # (handles, their compilation)
        if self.form == "condensed":
            self._initial = b.condensed.w_bar
            #: the condensed kernel's arguments that never change, without DAQP's (prepare, finish)
            self._stable = packing.pack((b.block, b.layout, NO_DAQP, self._timespec), compiled.CONDENSED_STABLE)
        else:
            assert isinstance(builder, SparseQP)
            nx = horizon * NX
            self._nx, self._perm = nx, builder._perm
            self._A = sp.csc_matrix(
                (np.zeros(builder._perm.shape[0]), builder._indices, builder._indptr), shape=(nx + 1, builder.n)
            )
            self._l, self._u = np.empty(nx + 1), np.empty(nx + 1)
            self._l[nx] = -np.inf
            self._initial = np.zeros(builder.n)
            self._z = np.empty(builder.n)  # the QP's solution of the HPIPM step
            self._P: Any = None
            H = builder.scaled_hessian(1.0)  # the types of the Hessian's arrays, for a prepare's P
            self._no_P = (np.zeros(0), np.zeros(0, dtype=H.indices.dtype), np.zeros(0, dtype=H.indptr.dtype))

    # --- the kernels' settings ---------------------------------------------------------------
    def settings(self, scale: float, contraction: bool, saturated: bool) -> tuple[Any, ...]:
        """The fields of :class:`~lmpc_cvx.step.phases.Settings` for a step (cached per argument set).

        Parameters
        ----------
        scale : float
            The cost scale the prepare applies (1.0 at a run's first step, which chooses it).
        contraction, saturated : bool
            Whether (12e) is imposed; whether its auxiliary thrust is ``h_sat`` (else ``h``).

        Returns
        -------
        tuple
            The settings, in the order of the record.
        """
        cached = self._settings
        if cached[0] == scale and cached[1] is contraction and cached[2] is saturated:
            return cached[3]
        values: tuple[Any, ...] = (
            self._kind,
            self._params,
            self.dt,
            self._rk4,
            self.buffers.vehicle.coriolis,
            self._symmetric,
            MIN_SPEED2,
            self._speed_limit,
            saturated,
            contraction,
            float(scale),
            (BOUND_PROJECTION_RTOL, CONTRACTION_RTOL),
        )
        # the kernels' addresses depend on the settings' types only, the same for every call but
        # for the types of the two flags
        kind = (type(contraction), type(saturated))
        kernels = self._kernels.get(kind)
        if kernels is None:
            P = None if self.form == "condensed" else self._no_P
            kernels = self._kernels[kind] = phases.addresses(self.buffers, values, self._unused[0], P, self._timespec)
        values = (*values, kernels)
        self._settings = (scale, contraction, saturated, values)
        return values

    def _derivatives(self, t: float) -> None:
        """The derivatives of a trajectory without a compiled kernel, into the buffers (Python)."""
        b = self.buffers
        np.add(t, b.offsets, out=b.t)
        b.D[...] = np.ascontiguousarray(self.trajectory.derivatives(b.t.copy()), dtype=float)

    # --- 1. prepare ---------------------------------------------------------------------------
    def prepare(self, t: float, x: FloatArray, plan: FloatArray | None, settings: tuple[Any, ...]) -> int:
        """The step up to its QP's numbers, in one kernel call.

        Parameters
        ----------
        t : float
            The time [s].
        x : ndarray, shape (6,)
            The measured state (finite).
        plan : ndarray, shape (N, n), optional
            Thrusts to roll out for the warm start (clipped to the box); ``None``: under ``h_sat``.
        settings : tuple
            :meth:`settings`.

        Returns
        -------
        int
            :data:`~lmpc_cvx.step.compiled.READY` or why there is nothing to solve
            (:data:`~lmpc_cvx.step.compiled.LAW_NOT_FINITE`, ``SLOW_REFERENCE``, ``DIVERGED``,
            ``NON_FINITE``).
        """
        b = self.buffers
        if settings[0] == DERIVATIVES_GIVEN:
            self._derivatives(t)
        out, z = self._unused
        if self.form == "condensed":
            answer = compiled.condensed_step(
                self._stable.words, None, x, b.plan(plan), z, t, settings, out, self._clock, PREPARE
            )
            if answer[0] == compiled.NOT_PACKED:
                raise compiled.stale("condensed_step")
            code = answer[1]
        else:
            code, rhs, *_ = compiled.sparse_step(
                b.block,
                b.layout,
                x,
                b.plan(plan),
                t,
                settings,
                z,
                out,
                self._no_P,
                self._clock,
                self._timespec,
                PREPARE,
            )
            self._prepared = (bool(settings[CONTRACTION]), rhs)
        if not self._clock:
            b.stamps[0] = b.stamps[1] = time.perf_counter()
        return int(code)

    def rescale(self, scale: float) -> None:
        """Multiply the prepared cost by ``scale`` (a run's first step, prepared unscaled, once it chose it).

        Parameters
        ----------
        scale : float
            The run's cost scale.
        """
        b = self.buffers
        if self.form == "condensed":
            b.condensed.H[...] *= scale
            b.condensed.f[...] *= scale
        else:
            np.multiply(b.sparse.q, scale, out=b.q_scaled)

    def unscaled(self) -> tuple[Any, FloatArray]:
        """The Hessian (condensed form; ``None`` for the sparse form's constant one) and gradient just prepared."""
        b = self.buffers
        if self.form == "condensed":
            return b.condensed.H, b.condensed.f
        return None, b.sparse.q

    # --- 2. the QP ------------------------------------------------------------------------------
    def qp(self, contraction: bool) -> QP:
        """The QP of the last :meth:`prepare`, at the builder's cost scale (its arrays are the buffers').

        Parameters
        ----------
        contraction : bool
            Whether (12e) is imposed (the QPs with and without it have different structures).

        Returns
        -------
        QP
            ``min 0.5 z'Hz + q'z`` with the row of (12e) and the normalized box, as
            :meth:`~lmpc_cvx.formulation.condensed.CondensedQP.build` or
            :meth:`~lmpc_cvx.formulation.sparse.SparseQP.build` builds it.
        """
        b = self.buffers
        key = not contraction
        structure = self._structures.get(key)
        if self.form == "condensed":
            qp = QP.trusted(b.condensed.H, b.condensed.f, b.Arow, b.l, b.u, b.lb, b.ub, structure=structure)
        else:
            builder: Any = self.builder
            sparse_rows(b.sparse.vals, self._perm, self._A.data, b.sparse.beq, self._prepared[1], self._l, self._u)
            self._P = self.hessian()
            qp = QP.trusted(
                self._P,
                b.q_scaled,
                self._A,
                self._l,
                self._u,
                builder._lb,
                builder._ub,
                structure=structure,
                stages=builder.stages,
            )
        if structure is None:
            self._structures[key] = qp.structure
        return qp

    def contraction(self) -> tuple[FloatArray, float]:
        """(12e) of the last :meth:`prepare` in ``w_0``: its normalized row and right-hand side (views).

        Returns
        -------
        row : ndarray, shape (n,)
            The row (zeros when (12e) is off).
        rhs : float
            Its right-hand side (``inf`` when (12e) is off).
        """
        b = self.buffers
        if self.form == "condensed":
            return b.Arow[0, : self.n], float(b.u[0])
        return b.sparse.vals[-self.n :], float(self._prepared[1])

    def structure(self, contraction: bool) -> QPStructure | None:
        """The structure of this pipeline's QPs with or without (12e).

        Parameters
        ----------
        contraction : bool
            Whether (12e) is imposed.

        Returns
        -------
        QPStructure or None
            ``None`` before the first such QP.
        """
        return self._structures.get(not contraction)

    def initial_point(self) -> FloatArray:
        """The warm start as a point of the last QP: ``w_bar`` (condensed) or ``(0, w_bar)`` (sparse), a copy."""
        if self.form == "condensed":
            return self._initial.copy()
        z = self._initial.copy()
        z[self._nx :] = self.box.normalize(self.buffers.ws.u_bar).reshape(-1)
        return z

    # --- 4. finish ------------------------------------------------------------------------------
    def finish(self, z: FloatArray, settings: tuple[Any, ...]) -> tuple[Any, ...]:
        """A solution of the last QP in one kernel call: the plan, the objective, the certified first thrust.

        Parameters
        ----------
        z : ndarray
            A finite, C-contiguous float64 point of the last QP.
        settings : tuple
            :meth:`settings`.

        Returns
        -------
        code : int
            0 or 1: the first thrust is accepted (1 after clipping a rounding excess); 2: it
            is left to :func:`~lmpc_cvx.control.certify.certify`.
        violation, scale : float
            ``g (u_0 - h_aux)`` of the clipped first thrust and ``sum |g_i| reach_i``.
        objective : float
            The QP's objective at ``z`` (cost-scaled, as solved).
        thrusts : ndarray, shape (N, n)
            The planned thrusts [N].
        states : ndarray, shape (N + 1, 6)
            Their linearized prediction.
        thrust : ndarray, shape (n,)
            The first thrust clipped to the box [N] (meaningful when accepted).
        """
        b = self.buffers
        out = (np.empty((self.horizon, self.n)), np.empty((self.horizon + 1, NX)), np.empty(self.n))
        x = z  # a state the finish does not read
        if self.form == "condensed":
            words = self._stable.words
            answer = compiled.condensed_step(words, None, x, b.plan(None), z, 0.0, settings, out, 0, FINISH)
            if answer[0] == compiled.NOT_PACKED:
                raise compiled.stale("condensed_step")
            answer = answer[3:]
        else:
            P = (self._P.data, self._P.indices, self._P.indptr)
            answer = compiled.sparse_step(
                b.block, b.layout, x, b.plan(None), 0.0, settings, z, out, P, 0, self._timespec, FINISH
            )[2:]
        return (*answer, *out)

    def hessian(self) -> Any:
        """The sparse form's Hessian at the builder's cost scale (the QP's ``P``, one matrix per scale)."""
        builder: Any = self.builder
        return builder.scaled_hessian(builder.scale)
