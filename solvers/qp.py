r"""Solver-neutral quadratic program (:class:`QP`) and its solution.

The problem solved by every backend is

.. math::

    \min_z \; \tfrac12 z^T P z + q^T z
    \quad \text{s.t.} \quad l \le A z \le u, \quad lb \le z \le ub.

Dual convention (shared by all backends): the multipliers ``y`` (one per row
of ``A``) and ``y_bounds`` (one per variable) satisfy the stationarity
condition

.. math::

    P z + q + A^T y + y_{bounds} = 0,

with ``y[i] > 0`` only where the upper side ``u[i]`` is active and
``y[i] < 0`` only where the lower side ``l[i]`` is active (the OSQP
convention); likewise for ``y_bounds`` and ``ub``/``lb``.

Optimality measures (:meth:`QP.primal_residual`, :meth:`QP.dual_residual`,
:meth:`QP.duality_gap`, and the same methods of :class:`QPSolution`):

* primal residual: largest violation of ``l <= Az <= u`` and ``lb <= z <= ub``;
* dual residual: :math:`\|P z + q + A^T y + y_{bounds}\|_\infty`;
* duality gap: :math:`|z^T P z + q^T z + \sum_i (u_i \max(y_i, 0) + l_i \min(y_i, 0))
  + \sum_j (ub_j \max(y_{bounds,j}, 0) + lb_j \min(y_{bounds,j}, 0))|`,
  the difference between the primal cost at ``z`` and the Lagrange dual
  cost at ``(y, y_bounds)`` when ``z`` is stationary (the definition of
  OSQP). Terms of infinite sides are left out: a multiplier there is a sign
  error of the duals, which the gap does not measure.
"""

from __future__ import annotations

from .problem import QP, Matrix, QPStructure
from .solution import QPSolution, Status

__all__ = ["QP", "Matrix", "QPSolution", "QPStructure", "Status"]
