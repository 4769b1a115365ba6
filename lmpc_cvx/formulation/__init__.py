"""The LMPC problem (12) as a time-varying QP, linearized along a warm start (Section III).

At the measured state ``x(t)``:

1. :func:`~lmpc_cvx.formulation.linearization.rollout` - the warm start: the nominal discrete
   model rolled forward ``N`` steps under ``h_sat`` (or along a given thrust guess);
2. :func:`~lmpc_cvx.formulation.linearization.linearize` - the discrete model's analytic
   Jacobians along it, ``dx_{k+1} = A_k dx_k + B_k du_k``;
3. :func:`~lmpc_cvx.formulation.condensed.condensed_qp` or
   :func:`~lmpc_cvx.formulation.sparse.sparse_qp` - the QP of the cost (12a), the bounds
   (12d) and the contraction constraint (12e).

The decision variables are the normalized thrusts ``w_k = (u_k - c) / r`` of the
thrust box (:class:`~lmpc_cvx.thrust.ThrustBox`: ``c`` its center, ``r`` its half-width
per thruster), so that every stage's box is ``-1 <= w <= 1`` whatever the vehicle; for the
Falcon's symmetric ``+-u_max``, ``w = u / u_max``. The sparse form adds the state
deviations ``dx_1 .. dx_N`` from the warm start. Where a bound argument is documented as
``bounds``, a :class:`~lmpc_cvx.thrust.ThrustBox` or a symmetric ``u_max`` vector is accepted.

By job: :mod:`~lmpc_cvx.formulation.problem` (the weights, (12e), the linearization's record,
the cost (12a) and its pieces), :mod:`~lmpc_cvx.formulation.linearization` (the warm start,
the Jacobians, the prediction matrix), :mod:`~lmpc_cvx.formulation.condensed` and
:mod:`~lmpc_cvx.formulation.sparse` (the two QP forms). This package re-exports their names,
so that ``from lmpc_cvx.formulation import CondensedQP, rollout, Weights`` keeps working (and
the NumPy rollout ``_rollout_numpy``, the readable reference the tests hold the kernels to).
"""

from .condensed import CondensedQP, condensed_qp
from .linearization import _rollout_compiled as _rollout_compiled
from .linearization import _rollout_numpy as _rollout_numpy
from .linearization import linearize, prediction_matrix, rollout
from .problem import (
    SCALED_COST,
    UNSCALED_COST,
    Contraction,
    Linearization,
    Weights,
    cost_scale,
    horizon_cost,
    normalized_contraction_row,
    stage_weights,
    thrust_cost,
    tracking_error,
)
from .sparse import SparseQP, sparse_qp

__all__ = [
    "SCALED_COST",
    "UNSCALED_COST",
    "CondensedQP",
    "Contraction",
    "Linearization",
    "SparseQP",
    "Weights",
    "condensed_qp",
    "cost_scale",
    "horizon_cost",
    "linearize",
    "normalized_contraction_row",
    "prediction_matrix",
    "rollout",
    "sparse_qp",
    "stage_weights",
    "thrust_cost",
    "tracking_error",
]
