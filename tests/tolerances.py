"""Per-backend tolerances of the agreement tests, in one table (one entry per registered backend)."""

from __future__ import annotations

#: How closely each backend's first thrust matches Clarabel at 1e-10 on the same QP [N].
#: The QP's variables are thrusts / 500 N, so a solution accurate to eps in w is
#: accurate to 500 eps in newtons. Interior-point and active-set solvers reach ~1e-8
#: in w; OSQP (ADMM, eps 1e-6, polished) reaches ~1e-6 when polishing succeeds.
THRUST_ATOL = {
    "clarabel": 1e-3,
    "piqp": 1e-3,
    "daqp": 1e-3,
    "highs": 1e-3,
    "hpipm": 1e-3,
    "proxqp": 1e-2,
    "osqp": 5e-2,
    "cvxpy-clarabel": 1e-3,
    "cvxpy-piqp": 1e-3,
    "cvxpy-daqp": 1e-3,
    "cvxpy-osqp": 5e-2,
}
DEFAULT_THRUST_ATOL = 5e-2
#: Backends known to fail now and then on feasible QPs, and the fraction of such QPs allowed.
#: HiGHS's QP solver sometimes stops with "QP solver claims optimality, but with primal
#: infeasibilities" (HiGHS issue 768); it is reported as NUMERICAL_ERROR and, in a closed
#: loop, answered by the h_sat fallback.
UNRELIABLE = {"highs": 0.2}  # measured: 0 of 20 condensed, 3 of 20 sparse QPs
