"""The arrays of one controller's steps: one float64 block, allocated once, and its records.

Every array a step reads or writes (the horizon's times, the reference, the law at the
measured state, the warm start, the Jacobians, the vehicle, the box, the weights, the QP's
numbers of either form, the clock's stamps) is a view of one block, in the order of
:data:`lmpc_cvx.step.layout.BLOCK`. A compiled kernel takes the block and its layout as two
arguments and reads the records from them (:func:`lmpc_cvx.step.layout.records`); Python
reads the same arrays through the attributes of :class:`Buffers`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..formulation.condensed import CondensedQP
from ..formulation.problem import Weights, stage_weights, thrust_cost
from ..formulation.sparse import SparseQP
from ..kernels import records
from ..kernels.records import Box, Condensed, Costs, Gains, Linearization, Reference, Sparse, Vehicle, WarmStart
from ..thrust import ThrustBox
from ..vehicles.frames import NX
from .layout import BLOCK, BLOCK_NDIM

#: The names of the vehicle's arrays in the block (``Bm`` is the thruster matrix).
_MODEL = ("M", "Minv", "Dl", "Dq", "Bm", "Bp")


def allocate(shapes: dict[str, tuple[int, ...]]) -> tuple[FloatArray, np.ndarray, dict[str, FloatArray]]:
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


def _shapes(
    vehicle: Vehicle, W: FloatArray, q_u: FloatArray | None, N: int, n: int, builder: CondensedQP | SparseQP
) -> dict[str, tuple[int, ...]]:
    """The shape of every array of :data:`~lmpc_cvx.step.layout.BLOCK` (the other form's are empty)."""
    condensed = builder.form == "condensed"
    m = N * n if condensed else 0  # the condensed QP's variables
    nv = 0 if condensed else builder._perm.shape[0]  # type: ignore[union-attr]  # the sparse constraint entries
    ns = 0 if condensed else N * (NX + n)  # the sparse QP's variables
    nb = 0 if condensed else N * NX  # its equality rows
    row = 1 if condensed else 0
    M, Minv, Dl, Dq, _, B, Bp = vehicle
    return {
        "t": (N + 1,),
        "offsets": (N + 1,),
        **{"D": (4, N + 1, 2), "eta": (N + 1, 3), "eta_dot": (N + 1, 3), "eta_ddot": (N + 1, 3), "state": (N + 1, NX)},
        **{"h": (n,), "g": (n,), "h_sat": (n,), "x_bar": (N + 1, NX), "u_bar": (N, n)},
        **{"A": (N, NX, NX), "B": (N, NX, n), "error": (N, NX)},
        **{"Kp": (3, 3), "Kd": (3, 3)},
        **{"M": M.shape, "Minv": Minv.shape, "Dl": Dl.shape, "Dq": Dq.shape, "Bm": B.shape, "Bp": Bp.shape},
        **{"lower": (n,), "upper": (n,), "center": (n,), "radius": (n,), "reach": (n,)},
        **{"W": W.shape, "Rbar2": (m, m), "q_u": (0,) if q_u is None else q_u.shape},
        **{"G": (N if condensed else 0, NX, m), "w_bar": (m,), "H": (m, m), "f": (m,)},
        **{"Arow": (row, m), "l": (row,), "u": (row,), "lb": (m,), "ub": (m,)},
        **{"vals": (nv,), "beq": (nb,), "q": (ns,), "q_scaled": (ns,)},
        "stamps": (6,),
        "plan": (N, n),
        "z": (m if condensed else ns,),
    }


class Buffers:
    """The block of one controller's steps, its views and its records (any vehicle, either QP form).

    Parameters
    ----------
    model : VehicleModel
        The controller's nominal model.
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
    builder : CondensedQP or SparseQP
        The controller's QP builder (its form; the sparse form's constraint pattern).

    Attributes
    ----------
    block, layout : ndarray
        The block and its layout (:func:`allocate`).
    t : ndarray, shape (N + 1,)
        The times of the last reference.
    D : ndarray, shape (4, N + 1, 2)
        The trajectory's derivatives at those times (written by the step, or by Python for a
        trajectory without a compiled kernel).
    ref, ws, lin : Reference, WarmStart, Linearization
        The records of the last reference (7)-(10), of the law at the measured state and the
        warm start, and of the Jacobians along it.
    vehicle, gains, box : Vehicle, Gains, Box
        The records of the constant numbers.
    costs, condensed : Costs, Condensed
        The condensed form's weights and QP numbers (empty arrays in the sparse form).
    sparse : Sparse
        The sparse form's constraint entries, right-hand sides and gradient (empty in the
        condensed form); ``q_scaled`` its gradient at the run's cost scale.
    Arow, l, u, lb, ub : ndarray
        The condensed QP's constraint row of (12e), its sides and the normalized box.
    stamps : ndarray, shape (6,)
        The clock after each phase of a compiled step.
    """

    def __init__(
        self,
        model: Any,
        Kp: FloatArray,
        Kd: FloatArray,
        box: ThrustBox,
        weights: Weights,
        horizon: int,
        dt: float,
        builder: CondensedQP | SparseQP,
    ) -> None:
        N, n = horizon, box.n
        vehicle = records.vehicle(model)
        W = stage_weights(weights, N)
        Rw, q_u = thrust_cost(weights, box, N)
        shapes = _shapes(vehicle, W, q_u, N, n, builder)
        assert tuple(shapes) == BLOCK and tuple(len(shape) for shape in shapes.values()) == BLOCK_NDIM
        self.block, self.layout, v = allocate(shapes)
        v["offsets"][:] = np.arange(N + 1) * dt
        for key, value in zip(_MODEL, (vehicle.M, vehicle.Minv, vehicle.Dl, vehicle.Dq, vehicle.B, vehicle.Bp)):
            v[key][...] = value
        for key in ("lower", "upper", "center", "radius", "reach"):
            v[key][...] = getattr(box, key)
        v["Kp"][...], v["Kd"][...], v["W"][...] = Kp, Kd, W
        if q_u is not None:
            v["q_u"][...] = q_u
        self.t, self.offsets, self.D, self.stamps = v["t"], v["offsets"], v["D"], v["stamps"]
        self.ref = Reference(v["D"], v["eta"], v["eta_dot"], v["eta_ddot"], v["state"])
        self.ws = WarmStart(v["h"], v["g"], v["h_sat"], v["x_bar"], v["u_bar"])
        self.lin = Linearization(v["A"], v["B"], v["error"])
        self.vehicle = Vehicle(v["M"], v["Minv"], v["Dl"], v["Dq"], bool(vehicle.coriolis), v["Bm"], v["Bp"])
        self.gains = Gains(v["Kp"], v["Kd"])
        self.box = Box(v["lower"], v["upper"], v["center"], v["radius"], v["reach"], bool(box.symmetric))
        self.costs = Costs(v["W"], v["Rbar2"], v["q_u"])
        self.condensed = Condensed(v["G"], v["w_bar"], v["H"], v["f"])
        self.sparse = Sparse(v["vals"], v["beq"], v["q"])
        self.q_scaled = v["q_scaled"]
        self.Arow, self.l, self.u, self.lb, self.ub = (v[key] for key in ("Arow", "l", "u", "lb", "ub"))
        if builder.form == "condensed":
            v["Rbar2"][...] = 2.0 * np.kron(np.eye(N), Rw)
            self.l[0] = -np.inf
            self.lb[:] = -1.0
            self.ub[:] = 1.0
        else:
            v["q"][N * NX :] = builder._q_w  # type: ignore[union-attr]  # the thrusts' part of the gradient
        self.no_plan = np.empty((0, n))
        #: The plan a compiled prepare rolls out (its copy of the caller's), and the form.
        self.plan_view, self.form = v["plan"], builder.form

    def plan(self, plan: FloatArray | None) -> FloatArray:
        """``plan`` as the kernels take it.

        Parameters
        ----------
        plan : ndarray, shape (N, n), optional
            Thrusts to roll out.

        Returns
        -------
        ndarray
            A contiguous, writeable float array (a copy of a read-only one, so that the kernels
            are called with the types they were compiled for), or an empty ``(0, n)`` one for ``None``.
        """
        if plan is None:
            return self.no_plan
        plan = np.ascontiguousarray(plan, dtype=float)
        return plan if plan.flags.writeable else plan.copy()
