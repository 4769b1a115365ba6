"""The block of a step's arrays as the kernels read it: its layout, its views and its records.

Every array of a step is a view of one float64 block (:class:`~lmpc_cvx.step.buffers.Buffers`),
in the order of :data:`BLOCK`; a compiled kernel takes the block and its layout (per array: its
offset and dimensions) and reads the arrays it needs as the kernels' records, one record at a
time (``read_reference``, ``read_warm_start``, ...; :func:`records` reads them all). A view is
made by :func:`view1`, :func:`view2` or :func:`view3` and a record by its reader, intrinsics that
write the arrays' fields (a few instructions without checks), not by
``block[o:o + n].reshape(shape)``, whose checks and calls Numba compiles again at each view.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from ..kernels import STAGE, njit
from ..kernels.records import Box, Condensed, Costs, Gains, Linearization, Reference, Sparse, Vehicle, WarmStart

#: The arrays of a step in the block, in the order :func:`records` reads them, with their numbers
#: of dimensions: the horizon's times and offsets, then the records' fields in their own order,
#: then the plan a step rolls out.
_BLOCK = (
    ("t", 1),
    ("offsets", 1),
    *(("D", 3), ("eta", 2), ("eta_dot", 2), ("eta_ddot", 2), ("state", 2)),  # Reference
    *(("h", 1), ("g", 1), ("h_sat", 1), ("x_bar", 2), ("u_bar", 2)),  # WarmStart
    *(("A", 3), ("B", 3), ("error", 2)),  # Linearization
    *(("Kp", 2), ("Kd", 2)),  # Gains
    *(("M", 2), ("Minv", 2), ("Dl", 2), ("Dq", 1), ("Bm", 2), ("Bp", 2)),  # Vehicle (its coriolis flag apart)
    *(("lower", 1), ("upper", 1), ("center", 1), ("radius", 1), ("reach", 1)),  # Box (its symmetry apart)
    *(("W", 3), ("Rbar2", 2), ("q_u", 1)),  # Costs
    *(("G", 3), ("w_bar", 1), ("H", 2), ("f", 1)),  # Condensed
    *(("Arow", 2), ("l", 1), ("u", 1), ("lb", 1), ("ub", 1)),  # the condensed QP's constraints
    *(("vals", 1), ("beq", 1), ("q", 1)),  # Sparse
    ("q_scaled", 1),
    ("stamps", 1),
    ("plan", 2),
    ("z", 1),
)
#: Their names.
BLOCK = tuple(name for name, _ in _BLOCK)
#: Their numbers of dimensions.
BLOCK_NDIM = tuple(ndim for _, ndim in _BLOCK)
#: The indices of the plan's and the solution's views.
PLAN, Z = BLOCK.index("plan"), BLOCK.index("z")


def _make_view(context: Any, builder: Any, sig: Any, block: Any, layout: Any, i: Any, ndim: int) -> Any:
    """The LLVM value of array ``i`` (an intp value) of the block: a C-contiguous view, a new reference."""
    array = types.Array(types.float64, ndim, "C")
    source = context.make_array(sig.args[0])(context, builder, block)
    rows = context.make_array(sig.args[1])(context, builder, layout).data
    first = builder.mul(i, context.get_constant(types.intp, 4))

    def entry(k: int) -> Any:  # layout[i, k]
        return builder.load(cgutils.gep(builder, rows, builder.add(first, context.get_constant(types.intp, k))))

    shape = [entry(k + 1) for k in range(ndim)]
    itemsize = context.get_constant(types.intp, 8)
    strides: list[Any] = []
    stride = itemsize
    for extent in reversed(shape):
        strides.insert(0, stride)
        stride = builder.mul(stride, extent)
    view = context.make_array(array)(context, builder)
    data = cgutils.gep(builder, source.data, entry(0))
    populate_array(view, data=data, shape=shape, strides=strides, itemsize=itemsize, meminfo=source.meminfo)
    value = view._getvalue()
    context.nrt.incref(builder, array, value)  # a new reference to the block's memory
    return value


def _view(ndim: int) -> Any:
    """The intrinsic ``view(block, layout, i)``: array ``i`` of the block, C-contiguous, of ``ndim`` dimensions."""

    def typer(typingctx: Any, block: Any, layout: Any, i: Any) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            return _make_view(context, builder, sig, args[0], args[1], args[2], ndim)

        return types.Array(types.float64, ndim, "C")(block, layout, types.intp), codegen

    typer.__name__ = f"view{ndim}"
    return intrinsic(typer)


#: ``view1(block, layout, i)``, ``view2``, ``view3``: array ``i`` of the block (1, 2 or 3 dimensions).
view1, view2, view3 = _view(1), _view(2), _view(3)


def _reader(cls: Any, *names: str | None) -> Any:
    """The intrinsic ``read(block, layout[, flag])``: the record ``cls`` of the block's arrays ``names``.

    ``None`` in ``names`` is the record's flag (a bool field not in the block), the intrinsic's
    third argument. An intrinsic makes the record's views and the record itself in one step, where
    a stage would compile its code again at each call.
    """
    fields = tuple(None if name is None else (BLOCK.index(name), BLOCK_NDIM[BLOCK.index(name)]) for name in names)

    def typer(typingctx: Any, block: Any, layout: Any, *flag: Any) -> Any:
        members = [types.boolean if f is None else types.Array(types.float64, f[1], "C") for f in fields]
        record = types.BaseTuple.from_types(members, cls)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            values = []
            for f in fields:
                if f is None:
                    values.append(cgutils.unpack_tuple(builder, args[2], 1)[0])
                else:
                    index = context.get_constant(types.intp, f[0])
                    values.append(_make_view(context, builder, sig, args[0], args[1], index, f[1]))
            return context.make_tuple(builder, record, values)

        starred = (
            types.StarArgTuple.from_types((types.boolean,)) if None in names else types.StarArgTuple.from_types(())
        )
        return record(block, layout, starred), codegen

    typer.__name__ = f"read_{cls.__name__.lower()}"
    return intrinsic(typer)


#: Readers of the block's records: ``read_reference(block, layout)``, ..., ``read_vehicle(block,
#: layout, coriolis)``, ``read_box(block, layout, symmetric)``.
read_reference = _reader(Reference, "D", "eta", "eta_dot", "eta_ddot", "state")
read_warm_start = _reader(WarmStart, "h", "g", "h_sat", "x_bar", "u_bar")
read_linearization = _reader(Linearization, "A", "B", "error")
read_gains = _reader(Gains, "Kp", "Kd")
read_vehicle = _reader(Vehicle, "M", "Minv", "Dl", "Dq", None, "Bm", "Bp")
read_box = _reader(Box, "lower", "upper", "center", "radius", "reach", None)
read_costs = _reader(Costs, "W", "Rbar2", "q_u")
read_condensed = _reader(Condensed, "G", "w_bar", "H", "f")
read_constraints = _reader(tuple, "Arow", "l", "u", "lb", "ub")
read_sparse = _reader(Sparse, "vals", "beq", "q")


class StepRecords(NamedTuple):
    """The block read as records (:func:`records`)."""

    t: Any
    offsets: Any
    ref: Reference
    ws: WarmStart
    lin: Linearization
    gains: Gains
    vehicle: Vehicle
    box: Box
    costs: Costs
    qp: Condensed
    constraints: Any  # (Arow, l, u, lb, ub)
    sparse: Sparse
    q_scaled: Any
    stamps: Any
    plan: Any
    z: Any


(T, OFFSETS, D, ETA, ETA_DOT, ETA_DDOT, STATE, H, G_ROW, H_SAT, X_BAR, U_BAR, A, B, ERROR, KP, KD, M, MINV, DL, DQ,
 BM, BP, LOWER, UPPER, CENTER, RADIUS, REACH, W, RBAR2, Q_U, G, W_BAR, HESSIAN, F, AROW, L, U, LB, UB, VALS, BEQ, Q,
 Q_SCALED, STAMPS) = range(PLAN)  # fmt: skip


@njit(**STAGE)
def records(block: Any, layout: Any, coriolis: bool, symmetric: bool) -> StepRecords:
    """The block's arrays as the kernels' records, read in the order of :data:`BLOCK`.

    The kernels read the records they need one by one (``read_reference``, ``read_warm_start``,
    ...): a stage given the whole :class:`StepRecords` compiles a reference count for each of its
    arrays at each pass.

    Parameters
    ----------
    block : ndarray
        The step's arrays (:class:`~lmpc_cvx.step.buffers.Buffers`').
    layout : ndarray of int64, shape (len(BLOCK), 4)
        Each array's offset in ``block`` and its dimensions.
    coriolis, symmetric : bool
        The vehicle's Coriolis flag and the box's symmetry (not in the block).

    Returns
    -------
    StepRecords
    """
    b, o = block, layout
    return StepRecords(
        view1(b, o, T),
        view1(b, o, OFFSETS),
        read_reference(b, o),
        read_warm_start(b, o),
        read_linearization(b, o),
        read_gains(b, o),
        read_vehicle(b, o, coriolis),
        read_box(b, o, symmetric),
        read_costs(b, o),
        read_condensed(b, o),
        read_constraints(b, o),
        read_sparse(b, o),
        view1(b, o, Q_SCALED),
        view1(b, o, STAMPS),
        view2(b, o, PLAN),
        view1(b, o, Z),
    )
