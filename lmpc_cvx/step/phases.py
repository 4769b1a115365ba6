"""The kernels of a step that the entries of :mod:`lmpc_cvx.step.compiled` call by address.

Numba compiles a kernel with a copy of each kernel it calls (linked into its module, optimized
and turned into machine code again), so a kernel called from an entry costs its compilation
twice. The entries therefore call the large kernels of a prepare through their addresses
(:func:`lmpc_cvx.kernels.linking.by_address`), which :func:`addresses` reads once per
pipeline from the kernels' compiled (or cached) code, so that each is compiled once, alone:

* the trajectory's derivatives (:func:`~lmpc_cvx.kernels.reference.sine_derivatives` or
  :func:`~lmpc_cvx.kernels.reference.figure_eight_derivatives`, whichever the run's is: the
  two take the same arguments, so one call serves both and only the run's is compiled);
* the law at the measured state and the warm start (:func:`~lmpc_cvx.kernels.horizon.predict`);
* the linearization along it (:func:`~lmpc_cvx.kernels.horizon.linearize`);
* condensing (:func:`~lmpc_cvx.kernels.qp.condense`) or the sparse QP's numbers
  (:func:`~lmpc_cvx.kernels.qp.sparse_values`).

An address is that of the kernel compiled for the types of the arguments the entry passes it:
:func:`addresses` takes them as ``numba.typeof`` of the same arrays (the records of
:class:`~lmpc_cvx.step.buffers.Buffers`, views of the block as the entry's are) and of the
settings' fields.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from ..kernels.horizon import linearize, predict
from ..kernels.linking import address, by_address
from ..kernels.qp import condense, sparse_values
from ..kernels.reference import FIGURE_EIGHT, SINE, figure_eight_derivatives, sine_derivatives

#: What a prepare found: a QP to solve, or why there is none.
READY, LAW_NOT_FINITE, SLOW_REFERENCE, DIVERGED, NON_FINITE = 0, 1, 2, 3, 4


class Settings(NamedTuple):
    """The numbers of a run that the compiled step reads (:meth:`~lmpc_cvx.step.pipeline.Pipeline.settings`).

    Attributes
    ----------
    kind : int
        The trajectory whose derivatives the step computes (:data:`~lmpc_cvx.kernels.reference.SINE`,
        :data:`~lmpc_cvx.kernels.reference.FIGURE_EIGHT`) or 0 (already in the block).
    params : ndarray
        The trajectory's parameters (empty for 0).
    dt, rk4, coriolis, symmetric : float and bool
        The step, the integrator (``rk4``: ``True``, or ``None`` for Euler, so that an Euler run
        compiles no RK4 code), the model's Coriolis terms, the box's symmetry.
    min_speed2, speed_limit : float
        The smallest squared reference speed allowed; the largest speed of a warm start that
        has not diverged.
    saturated, contraction : bool
        Whether (12e)'s auxiliary thrust is ``h_sat`` (else ``h``); whether (12e) is imposed.
    scale : float
        The run's cost scale.
    tolerances : tuple of float
        ``(BOUND_PROJECTION_RTOL, CONTRACTION_RTOL)``.
    kernels : ndarray of int64
        The addresses of the kernels the step calls, in the order of :data:`DERIVATIVES` ..
        :data:`QP` (:func:`addresses`; 0 for the derivatives of a trajectory without a kernel).
    """

    kind: int
    params: Any
    dt: float
    rk4: bool | None
    coriolis: bool
    symmetric: bool
    min_speed2: float
    speed_limit: float
    saturated: bool
    contraction: bool
    scale: float
    tolerances: Any
    kernels: Any


#: The index of ``contraction`` and ``kernels`` in :class:`Settings`.
CONTRACTION, KERNELS = Settings._fields.index("contraction"), Settings._fields.index("kernels")


#: The calls by address: the derivatives (either trajectory's), the warm start, the linearization,
#: condensing, the sparse QP's numbers.
call_derivatives = by_address(sine_derivatives)
call_predict, call_linearize = by_address(predict), by_address(linearize)
call_condense, call_sparse_values = by_address(condense), by_address(sparse_values)
#: The places of the addresses in ``Settings.kernels``.
DERIVATIVES, PREDICT, LINEARIZE, QP = 0, 1, 2, 3


def addresses(buffers: Any, settings: tuple[Any, ...]) -> None:
    """Fill ``settings``' ``kernels`` with the addresses of the kernels a step of these buffers calls.

    Each kernel is compiled (or loaded from the cache) for the types of the arguments the entry
    passes it: the buffers' records (the entry reads the same views of the block) and the
    settings' fields.

    Parameters
    ----------
    buffers : Buffers
        The pipeline's buffers (their form: condensing or the sparse QP's numbers).
    settings : tuple
        The fields of :class:`Settings` (their ``kernels`` array is written).
    """
    f = numba.typeof
    b, s = buffers, Settings(*settings)
    dt, rk4 = f(s.dt), f(s.rk4)
    kernels = np.asarray(s.kernels)
    kernels[DERIVATIVES] = 0
    if s.kind in (SINE, FIGURE_EIGHT):
        kernel = sine_derivatives if s.kind == SINE else figure_eight_derivatives
        kernels[DERIVATIVES] = address(kernel, (f(b.t), f(s.params), f(b.D)))
    plan = b.plan_view[:0]
    kernels[PREDICT] = address(
        predict, tuple(map(f, (b.vehicle, b.gains, b.box, b.ref, b.ws.x_bar[0], s.dt, s.rk4, plan, b.ws)))
    )
    kernels[LINEARIZE] = address(linearize, (f(b.vehicle), f(b.ws), f(b.ref.state), dt, rk4, f(b.lin)))
    if b.form == "condensed":
        kernels[QP] = address(condense, tuple(map(f, (b.lin, b.ws.u_bar, b.costs, b.box, b.condensed, s.scale))))
    else:
        W, (vals, beq, q) = b.costs.W, b.sparse
        kernels[QP] = address(sparse_values, tuple(map(f, (b.lin, b.ws.u_bar, W, b.box, vals, beq, q))))
