"""The LMPC's compiled per-step path: buffers allocated once, the kernels of :mod:`lmpc_cvx.kernels`.

:class:`StepPath` computes, at each measured state, what :class:`~lmpc_cvx.LMPC` computes
through its readable NumPy route (:meth:`~lmpc_cvx.LMPC.reference`,
:meth:`~lmpc_cvx.LMPC.contraction_at`, :meth:`~lmpc_cvx.LMPC.warm_start_trajectory`,
:meth:`~lmpc_cvx.LMPC.linearize`, :meth:`~lmpc_cvx.LMPC.build`), into arrays it owns:

1. :meth:`StepPath.warm_start` - the reference (7)-(10) at ``t_0 .. t_N``, ``h(x)``, ``g(x)``,
   ``h_sat(x)`` and the warm start (:meth:`StepPath.reference` and :meth:`StepPath.predict`
   apart);
2. :meth:`StepPath.linearize` - ``A_k``, ``B_k``, the errors ``e_k`` and the numbers of the QP
   of the controller's form with the row of (12e);
3. :meth:`StepPath.build` - the QP object of those numbers (cost scale, checks);

and, for a solution of that QP, :meth:`StepPath.finish` - the plan, the objective and the
certification of the first thrust (:mod:`lmpc_cvx.kernels.finish`).

Each phase is one call of a compiled kernel. The arrays are views of one float64 block
(in the order of :data:`lmpc_cvx.compiled_step.BLOCK`), so that the whole step can also be
one compiled call with the block as one argument
(:func:`~lmpc_cvx.compiled_step.condensed_daqp_step`).

The QP returned by :meth:`StepPath.build` refers to these buffers: it is valid until the next
step (the controller hands it to its backend and reads the answer before that).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP, QPStructure

from ._validation import FloatArray, all_finite
from .compiled_step import BLOCK, BLOCK_NDIM
from .errors import InvalidArgumentError
from .formulation import (
    CondensedQP,
    Contraction,
    SparseQP,
    Weights,
    cost_scale,
    stage_weights,
    thrust_cost,
)
from .kernels import finish as finish_kernels
from .kernels import horizon as horizon_kernels
from .kernels import qp as qp_kernels
from .kernels import records
from .kernels.records import Answer, Box, Condensed, Costs, Gains, Linearization, Reference, Sparse, Vehicle, WarmStart
from .kernels.reference import augment
from .model import NX
from .reference import _MIN_SPEED2 as MIN_SPEED2
from .reference import Trajectory, augmented_reference
from .thrust import ThrustBox

#: The names of the model's arrays in the block (``B`` is the thruster matrix).
_MODEL = ("M", "Minv", "Dl", "Dq", "Bm", "Bp")


def _block(shapes: dict[str, tuple[int, ...]]) -> tuple[FloatArray, np.ndarray, dict[str, FloatArray]]:
    """One float64 block holding arrays of the given shapes, its layout and the arrays (views).

    Parameters
    ----------
    shapes : dict of str to tuple of int
        The arrays, in order, with their shapes (at most 3 dimensions).

    Returns
    -------
    block : ndarray, shape (total,)
        Zeros.
    layout : ndarray of int64, shape (len(shapes), 4)
        Per array: its offset in the block and its dimensions (unused ones 0).
    views : dict of str to ndarray
        The arrays, C-contiguous views of the block.
    """
    sizes = [math.prod(shape) for shape in shapes.values()]
    block = np.zeros(sum(sizes))
    layout = np.zeros((len(shapes), 4), dtype=np.int64)
    views = {}
    offset = 0
    for i, ((name, shape), size) in enumerate(zip(shapes.items(), sizes)):
        layout[i, 0] = offset
        layout[i, 1 : 1 + len(shape)] = shape
        views[name] = block[offset : offset + size].reshape(shape)
        offset += size
    return block, layout, views


def _filled(view: FloatArray, values: Any) -> FloatArray:
    """``view`` with ``values`` written into it."""
    view[...] = values
    return view


class StepPath:
    """The buffers and kernels of one controller's steps (any vehicle, either QP form).

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The controller's nominal model.
    trajectory : Trajectory
        The reference path.
    Kp, Kd : ndarray, shape (3, 3)
        The gains of the law (23).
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
        The controller's builder: its form, and its cost scale (shared, so that a run's
        scale is the same on either route).

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        The times of the last reference.
    eta, eta_dot, eta_ddot, state : ndarray
        The last reference: ``eta_d`` and its derivatives ``(N + 1, 3)``, ``x_d`` ``(N + 1, 6)``.
    h, g, h_sat : ndarray, shape (n,)
        The law's thrust, the row of (12e) and the saturated thrust at the last state.
    x_bar : ndarray, shape (N + 1, 6)
        The last warm start's states.
    u_bar : ndarray, shape (N, n)
        Its thrusts.
    A, B : ndarray, shape (N, 6, 6) and (N, 6, n)
        The last Jacobians.
    error : ndarray, shape (N, 6)
        The last warm start's errors ``e_1 .. e_N``.
    """

    def __init__(
        self,
        model: Any,
        trajectory: Trajectory,
        Kp: FloatArray,
        Kd: FloatArray,
        box: ThrustBox,
        weights: Weights,
        horizon: int,
        dt: float,
        integrator: str,
        builder: CondensedQP | SparseQP,
    ) -> None:
        N, n = horizon, box.n
        self.model, self.trajectory, self.builder = model, trajectory, builder
        self.form = builder.form
        self._arrays = records.vehicle(model)
        self.box = box
        self.horizon, self.dt, self._rk4 = N, float(dt), integrator == "rk4"
        M, Minv, Dl, Dq, cor, B, Bp = self._arrays
        W = stage_weights(weights, N)
        Rw, q_u = thrust_cost(weights, box, N)
        condensed = self.form == "condensed"
        m = N * n if condensed else 0  # the condensed QP's variables (its arrays are empty in the sparse form)
        # Every array of a step in one block, whose views the attributes are (a compiled step
        # takes the block as one argument: compiled_step.BLOCK lists them in this order).
        shapes = {
            "t": (N + 1,),
            "offsets": (N + 1,),
            "D": (4, N + 1, 2),
            "eta": (N + 1, 3),
            "eta_dot": (N + 1, 3),
            "eta_ddot": (N + 1, 3),
            "state": (N + 1, NX),
            "h": (n,),
            "g": (n,),
            "h_sat": (n,),
            "x_bar": (N + 1, NX),
            "u_bar": (N, n),
            "A": (N, NX, NX),
            "B": (N, NX, n),
            "error": (N, NX),
            "Kp": (3, 3),
            "Kd": (3, 3),
            "M": M.shape,
            "Minv": Minv.shape,
            "Dl": Dl.shape,
            "Dq": Dq.shape,
            "Bm": B.shape,
            "Bp": Bp.shape,
            "lower": (n,),
            "upper": (n,),
            "center": (n,),
            "radius": (n,),
            "reach": (n,),
            "W": W.shape,
            "Rbar2": (m, m),
            "q_u": (0,) if q_u is None else q_u.shape,
            "G": (N if condensed else 0, NX, m),
            "w_bar": (m,),
            "H": (m, m),
            "f": (m,),
            "Arow": (1 if condensed else 0, m),
            "l": (1 if condensed else 0,),
            "u": (1 if condensed else 0,),
            "lb": (m,),
            "ub": (m,),
            "stamps": (6,),
        }
        assert tuple(shapes) == BLOCK and tuple(len(shape) for shape in shapes.values()) == BLOCK_NDIM
        self._block, self._layout, views = _block(shapes)
        self.t, self._offsets, self._D = views["t"], views["offsets"], views["D"]
        self._offsets[:] = np.arange(N + 1) * dt
        self.eta, self.eta_dot, self.eta_ddot = views["eta"], views["eta_dot"], views["eta_ddot"]
        self.state = views["state"]
        self.h, self.g, self.h_sat = views["h"], views["g"], views["h_sat"]
        self.x_bar, self.u_bar = views["x_bar"], views["u_bar"]
        self.A, self.B = views["A"], views["B"]
        self.error = views["error"]
        self._Kp, self._Kd = views["Kp"], views["Kd"]
        self._Kp[...], self._Kd[...] = Kp, Kd
        M, Minv, Dl, Dq, B, Bp = (_filled(views[key], a) for key, a in zip(_MODEL, (M, Minv, Dl, Dq, B, Bp)))
        self._lower, self._upper = _filled(views["lower"], box.lower), _filled(views["upper"], box.upper)
        self._center, self._radius = _filled(views["center"], box.center), _filled(views["radius"], box.radius)
        self._reach = _filled(views["reach"], box.reach)
        self._W = _filled(views["W"], W)
        self._q_u = views["q_u"] if q_u is None else _filled(views["q_u"], q_u)
        self._stamps = views["stamps"]
        self._no_plan = np.empty((0, n))
        #: the block's arrays as the kernels' records
        self._vehicle = Vehicle(M, Minv, Dl, Dq, bool(cor), B, Bp)
        self._gains = Gains(self._Kp, self._Kd)
        self._box = Box(self._lower, self._upper, self._center, self._radius, self._reach, bool(box.symmetric))
        self._ref = Reference(self._D, self.eta, self.eta_dot, self.eta_ddot, self.state)
        self._ws = WarmStart(self.h, self.g, self.h_sat, self.x_bar, self.u_bar)
        self._lin = Linearization(self.A, self.B, self.error)
        self._row = np.empty(n)  # the condensed form's is the first entries of its constraint row (below)
        self._zero = np.zeros(n)
        self._finite, self._rhs, self._key = True, math.inf, False
        self._structures: dict[bool, QPStructure] = {}
        if condensed:
            self._Rbar2 = _filled(views["Rbar2"], 2.0 * np.kron(np.eye(N), Rw))
            self.G = views["G"]
            self.w_bar, self._H, self._f = views["w_bar"], views["H"], views["f"]
            self._costs = Costs(self._W, self._Rbar2, self._q_u)
            self._cond = Condensed(self.G, self.w_bar, self._H, self._f)
            self._Arow = views["Arow"]
            self._row = self._Arow[0, :n]  # the kernel writes the row of (12e) into the QP's constraint
            self._scaled_by: float | None = None  # the scale the last linearization applied to H and f
            self._l, self._u = views["l"], views["u"]
            self._l[0] = -np.inf
            self._lb, self._ub = views["lb"], views["ub"]
            self._lb[:] = -1.0
            self._ub[:] = 1.0
        else:
            assert isinstance(builder, SparseQP)
            sb = builder
            nx = N * NX
            self._nx = nx
            self._vals = np.empty(sb._perm.shape[0])
            self._beq, self._q = np.empty(nx), np.empty(nx + N * n)
            self._sparse_numbers = Sparse(self._vals, self._beq, self._q)
            self._q[nx:] = sb._q_w
            self._l, self._u = np.empty(nx + 1), np.empty(nx + 1)
            self._l[nx] = -np.inf
            #: the constraint matrix, its entries refilled in place each step, and the scaled gradient
            self._A = sp.csc_matrix((np.zeros(sb._perm.shape[0]), sb._indices, sb._indptr), shape=(nx + 1, sb.n))
            self._q_scaled = np.empty(nx + N * n)
            self._P: Any = None  # the scaled Hessian of the last build

    # --- the phases of a step -----------------------------------------------------------------
    def _derivatives(self, t: float) -> FloatArray:
        """The trajectory's derivatives at ``t, t + dt, .., t + N dt`` (compiled for the built-ins)."""
        np.add(t, self._offsets, out=self.t)
        kernel = self.trajectory._kernel
        if kernel is not None:
            kernel[0](self.t, kernel[1], self._D)
            return self._D
        return np.ascontiguousarray(self.trajectory.derivatives(self.t), dtype=float)

    def _slow_reference(self, t: float) -> None:
        augmented_reference(self.model, self.trajectory, self.t.copy())  # raises, naming the time
        raise InvalidArgumentError(f"the reference is not finite on the horizon at t = {t:g} s")

    def reference(self, t: float) -> None:
        """The reference (7)-(10) at ``t, t + dt, .., t + N dt`` into :attr:`eta`, ... :attr:`state`.

        Parameters
        ----------
        t : float
            The current time [s].

        Raises
        ------
        AssumptionViolationError
            If the reference speed falls below ``MIN_REFERENCE_SPEED`` on the horizon (the
            error of :func:`~lmpc_cvx.reference.augmented_reference`).
        """
        D = self._derivatives(t)
        if not augment(self._ref._replace(D=D)) >= MIN_SPEED2:
            self._slow_reference(t)

    def warm_start(self, t: float, x: FloatArray, plan: FloatArray | None = None) -> tuple[float, bool]:
        """:meth:`reference` and :meth:`predict` in one kernel call: the first phase of a step.

        Parameters
        ----------
        t : float
            The current time [s].
        x : ndarray, shape (6,)
            The measured state (finite).
        plan : ndarray, shape (N, n), optional
            Thrusts to roll out (clipped to the box); ``None``: under ``h_sat``.

        Returns
        -------
        fastest : float
            The largest speed along the warm start (NaN when it diverged to non-finite values).
        finite : bool
            Whether the law is finite at ``x``; if not, the warm start was not computed.

        Raises
        ------
        AssumptionViolationError
            If the reference speed falls below ``MIN_REFERENCE_SPEED`` on the horizon.
        """
        D = self._derivatives(t)
        if not augment(self._ref._replace(D=D)) >= MIN_SPEED2:
            self._slow_reference(t)
        return self.predict(x, plan)

    def predict(self, x: FloatArray, plan: FloatArray | None = None) -> tuple[float, bool]:
        """The law at ``x`` into :attr:`h`, :attr:`g`, :attr:`h_sat`; the warm start into :attr:`x_bar`, :attr:`u_bar`.

        Uses the last :meth:`reference`.

        Parameters
        ----------
        x : ndarray, shape (6,)
            The measured state (finite).
        plan : ndarray, shape (N, n), optional
            Thrusts to roll out (clipped to the box); ``None``: under ``h_sat``.

        Returns
        -------
        fastest : float
            The largest speed along the warm start (NaN when it diverged to non-finite values).
        finite : bool
            Whether the law is finite at ``x``; if not, nothing else was computed.
        """
        args = (self._vehicle, self._gains, self._box, self._ref, x, self.dt, self._rk4, self._plan(plan), self._ws)
        return horizon_kernels.predict(*args)

    def _plan(self, plan: FloatArray | None) -> FloatArray:
        return self._no_plan if plan is None else np.ascontiguousarray(plan, dtype=float)

    def linearize(self, contraction: Contraction | None) -> None:
        """The linearized problem's numbers along the last warm start, in one kernel call.

        The Jacobians into :attr:`A`, :attr:`B`, the errors into :attr:`error`, and the numbers of
        the QP of the builder's form: the condensed Hessian and gradient, or the sparse
        constraint entries, right-hand sides and gradient; and the normalized row of (12e)
        unless ``contraction`` is None. :meth:`build` makes the QP of them.

        Parameters
        ----------
        contraction : Contraction or None
            (12e) at the measured state; ``None`` leaves it out (the plain MPC).
        """
        if contraction is None:
            self.linearize_at(False, self._zero, self._zero)
        else:
            self.linearize_at(True, contraction.g, contraction.h_aux)

    def linearize_at(self, on: bool, g: FloatArray, h_aux: FloatArray) -> None:
        """:meth:`linearize` with (12e) given by its arrays (no :class:`Contraction` object).

        Parameters
        ----------
        on : bool
            Whether (12e) is imposed.
        g, h_aux : ndarray, shape (n,)
            Its row and auxiliary thrust (ignored when ``on`` is False).
        """
        self._key = not on
        horizon_kernels.linearize(self._vehicle, self._ws, self.state, self.dt, self._rk4, self._lin)
        if self.form == "condensed":
            scale = self._scaled_by = self.builder._fixed_scale
            factor = 1.0 if scale is None else scale
            self._finite = qp_kernels.condense(self._lin, self.u_bar, self._costs, self._box, self._cond, factor)
        else:
            self._finite = True  # checked by build, on the scaled numbers
            qp_kernels.sparse_values(self._lin, self.u_bar, self._W, self._box, self._vals, self._beq, self._q)
        if on:
            self._rhs = qp_kernels.contraction_row(g, h_aux, self._box, self._row)
        else:
            self._row[:] = 0.0
            self._rhs = math.inf
        if self.form != "condensed":
            self._vals[-self.box.n :] = self._row

    def linearized_in_kernel(self, on: bool, rhs: float) -> None:
        """Record a finite condensed linearization that a compiled step made, as :meth:`linearize_at` records its own.

        For :meth:`build` after :func:`~lmpc_cvx.compiled_step.condensed_prepare` (or the DAQP
        step), which wrote the block's numbers at the builder's fixed cost scale.

        Parameters
        ----------
        on : bool
            Whether (12e) is imposed.
        rhs : float
            The right-hand side of (12e)'s row.
        """
        self._key, self._scaled_by, self._finite, self._rhs = not on, self.builder._fixed_scale, True, rhs

    def built_in_kernel(self, on: bool, rhs: float) -> tuple[QP, FloatArray]:
        """:meth:`linearized_in_kernel`, :meth:`build` and :meth:`initial_point` of the condensed form in one call.

        For the lean step after :func:`~lmpc_cvx.compiled_step.condensed_prepare`, which wrote
        the block's numbers (``u[0]`` included) at the builder's fixed cost scale and checked
        them finite: the same QP as ``build`` makes of them, and its initial point.

        Parameters
        ----------
        on : bool
            Whether (12e) is imposed (the row the kernel wrote).
        rhs : float
            Its right-hand side, as the kernel returned it.

        Returns
        -------
        qp : QP
            As :meth:`build`.
        x0 : ndarray
            As :meth:`initial_point` (``w_bar``, a copy).
        """
        b = self.builder
        key = not on
        scale = b._fixed_scale
        assert scale is not None  # fixed by the run's first step, which the general route takes
        self._key, self._scaled_by, self._finite, self._rhs = key, scale, True, rhs
        b.scale = scale
        structure = self._structures.get(key)
        qp = QP.trusted(self._H, self._f, self._Arow, self._l, self._u, self._lb, self._ub, structure=structure)
        if structure is None:
            self._structures[key] = qp.structure
        return qp, self.w_bar.copy()

    def build(self) -> QP:
        """The QP of the builder's form from the numbers of the last :meth:`linearize`.

        The cost scale is the builder's (chosen at the first QP of a run, then fixed).

        Returns
        -------
        QP
            As :meth:`CondensedQP.build` or :meth:`SparseQP.build` would build it; its arrays are
            this object's buffers, valid until the next step.

        Raises
        ------
        InvalidArgumentError
            If the linearization produced a non-finite QP.
        """
        return self._condensed() if self.form == "condensed" else self._sparse()

    def _condensed(self) -> QP:
        b = self.builder
        H, f = self._H, self._f
        if self._scaled_by is not None:  # scaled by the linearization (the run's scale was fixed)
            b._fixed_scale = self._scaled_by
        elif b._fixed_scale is None:  # the first QP of a run chooses the scale
            b._fixed_scale = cost_scale(float(np.max(np.diagonal(H))), float(np.max(np.abs(f)))) if H.size else 1.0
        b.scale = b._fixed_scale
        if b.scale != 1.0 and self._scaled_by is None:
            H *= b.scale
            f *= b.scale
        self._u[0] = self._rhs
        if not self._finite:
            raise InvalidArgumentError("the linearization produced a non-finite QP (state or reference out of range)")
        key = self._key
        qp = QP.trusted(H, f, self._Arow, self._l, self._u, self._lb, self._ub, structure=self._structures.get(key))
        self._structures.setdefault(key, qp.structure)
        return qp

    def _sparse(self) -> QP:
        b = self.builder
        assert isinstance(b, SparseQP)
        nx = self._nx
        A = self._A
        data = A.data
        np.take(self._vals, b._perm, out=data)
        q = self._q
        if b._fixed_scale is None:
            b._fixed_scale = cost_scale(b._h_max, float(np.max(np.abs(q))))
        b.scale = b._fixed_scale
        H = b._scaled_H.get(b.scale)
        if H is None:
            H = b._scaled_H.setdefault(b.scale, (b._H * b.scale).tocsc())
        self._P = H
        q_out = np.multiply(q, b.scale, out=self._q_scaled)
        self._l[:nx] = self._beq
        self._u[:nx] = self._beq
        self._u[nx] = self._rhs
        if not all_finite(data, q_out, self._beq):
            raise InvalidArgumentError("the linearization produced a non-finite QP (state or reference out of range)")
        key = self._key
        qp = QP.trusted(H, q_out, A, self._l, self._u, b._lb, b._ub, structure=self._structures.get(key))
        self._structures.setdefault(key, qp.structure)
        return qp

    # --- a solution -----------------------------------------------------------------------------
    def initial_point(self) -> FloatArray:
        """The warm start as a point of the last QP (as the builder's ``initial_point``).

        Returns
        -------
        ndarray
            ``w_bar`` (condensed) or ``(0, w_bar)`` (sparse).
        """
        if self.form == "condensed":
            return self.w_bar.copy()  # computed by the build
        return np.concatenate((np.zeros(self._nx), self.box.normalize(self.u_bar).reshape(-1)))

    def finish(
        self, z: FloatArray, check: bool, h_aux: FloatArray, bound_rtol: float, rtol: float
    ) -> tuple[int, float, float, float, FloatArray, FloatArray, FloatArray]:
        """A solution of the last QP in one kernel call: the plan, the objective, the certified first thrust.

        Parameters
        ----------
        z : ndarray
            A finite point of the last QP (as :meth:`build` returned it).
        check : bool
            Whether (12e) is imposed.
        h_aux : ndarray, shape (n,)
            The auxiliary thrust of (12e) (its row is :attr:`g`).
        bound_rtol, rtol : float
            ``BOUND_PROJECTION_RTOL`` and ``CONTRACTION_RTOL``.

        Returns
        -------
        code : int
            0 or 1: the first thrust is accepted (1 after clipping a rounding excess); 2: it
            is left to :func:`~lmpc_cvx.certify.certify`.
        violation, scale : float
            ``g (u_0 - h_aux)`` of the clipped first thrust and ``sum |g_i| reach_i``.
        objective : float
            The QP's objective at ``z`` (cost-scaled, as solved).
        thrusts : ndarray, shape (N, n)
            The planned thrusts [N].
        states : ndarray, shape (N + 1, 6)
            Their linearized prediction (as :meth:`states`).
        thrust : ndarray, shape (n,)
            The first thrust clipped to the box [N] (meaningful when accepted).
        """
        N, n = self.horizon, self.box.n
        out = Answer(np.empty((N, n)), np.empty((N + 1, NX)), np.empty(n))
        box = self._box
        if self.form == "condensed":
            finish_kernels.condensed_plan(z, box, self.x_bar, self._cond, out)
            objective = finish_kernels.dense_objective(self._H, self._f, z)
        else:
            P = self._P
            finish_kernels.sparse_plan(z, box, self.x_bar, out)
            objective = finish_kernels.sparse_objective(P.data, P.indices, P.indptr, self._q_scaled, z)
        tolerances = (bound_rtol, rtol)
        code, violation, scale = finish_kernels.certify_first(
            out.thrusts[0], self.g, h_aux, box, tolerances, check, out.thrust
        )
        return code, violation, scale, objective, out.thrusts, out.states, out.thrust

    def states(self, z: FloatArray) -> FloatArray:
        """The linearized prediction of a solution of the last QP, ``x_0 .. x_N`` ``(N + 1, 6)``.

        Parameters
        ----------
        z : ndarray
            A point of the last QP.

        Returns
        -------
        ndarray, shape (N + 1, 6)
            ``x_bar_0`` and ``x_bar_k + dx_k``.
        """
        out = self.x_bar.copy()
        if self.form == "condensed":
            N = self.horizon
            out[1:] += (self.G.reshape(N * NX, -1) @ (z - self.w_bar)).reshape(N, NX)
        else:
            out[1:] += z[: self._nx].reshape(self.horizon, NX)
        return out
