"""The paper's theory as numbers: Assumption 1, Propositions 1-2, Lemma 1, Theorem 1 and the ROA (42).

Section IV-B of the paper guarantees recursive feasibility of the LMPC (12) on the set (42) of
initial states whose ``||gamma(0)||_2 = ||col(eta~(0), s(0))||_2`` satisfies condition (36). This
package evaluates every bound of that chain for a given vehicle (any
:class:`~lmpc_cvx.VehicleModel`, the :class:`~lmpc_cvx.FalconModel` included), trajectory and pair of gains:

* :mod:`.bounds` -- Assumption 1's bounds of ``p`` and its derivatives
  (:func:`trajectory_bounds`), Proposition 1, eq. (11a)-(11c), next to the sampled maxima
  (:func:`reference_bounds`), Proposition 2, eq. (26) (:func:`force_limit`) and Lemma 1,
  eq. (29)-(30) (:func:`coriolis_damping_bounds`);
* :mod:`.region` -- Theorem 1 and (42) (:func:`condition_36`, :func:`gamma0`,
  :func:`region_of_attraction`);
* :mod:`.gains` -- the remark after Theorem 2, smaller gains giving a larger region
  (:func:`roa_versus_gains`);
* :mod:`.report` -- the plain-text report of ``lmpc-cvx roa`` (:func:`format_region`);
* :mod:`.assumptions` -- which of the proofs' model assumptions hold for a vehicle
  (:func:`proof_assumptions`).

Two steps of the printed derivation are not valid as printed, and both are corrected here
(``printed=True`` reproduces the formulas as printed, for comparison):

1. **Eq. (10)-(11).** The first term of (10) must contain the *third* derivatives,
   ``(x' y''' - y' x''')/(x'^2 + y'^2)``, and the bound of the second term,
   ``2 (x'x'' + y'y'')(x'y'' - y'x'')/(x'^2 + y'^2)^2``, needs ``p1_lo^4`` (not ``p1_lo^2``) in
   the denominator when it is bounded factor by factor; the printed (11c) is not even
   dimensionally consistent. (11b) also drops the factor that the infinity norm costs. Done
   right, with ``||a||_inf <= ||a||_2 <= sqrt(2) ||a||_inf`` in the plane,

   ``|psi_d'|  <= ||p''||_2 / ||p'||_2 <= sqrt(2) p2_hi / p1_lo``,
   ``|psi_d''| <= ||p'''||_2 / ||p'||_2 + ||p''||_2^2 / ||p'||_2^2
   <= sqrt(2) p3_hi / p1_lo + 2 p2_hi^2 / p1_lo^2``

   (the second term because ``2 |a.b| |a x b| = |a|^2 |b|^2 |sin 2 theta|``).

2. **Eq. (31).** ``dV2/dt <= 0`` with ``V2 = 1/2 gamma'^T diag(Kp, M) gamma'`` does *not* give
   ``||gamma(t)||_2 <= ||gamma(0)||_2`` unless ``diag(Kp, M)`` is a multiple of the identity
   (for the Falcon ``M = diag(283.6, 593.2, 29.0)``): with ``eta~(0) = 0`` and ``s(0) != 0`` the
   error ``eta~`` grows towards ``s`` (``eta~' = -eta~ + s``) while ``s`` decays slowly, and
   ``||gamma||_2`` rises above ``||gamma(0)||_2``. What does hold, and is all that Lemma 1 and
   Theorem 1 use, is ``||eta~(t)||_inf, ||s(t)||_inf <= rho`` with

   ``rho = kappa ||gamma(0)||_2``,  ``kappa = sqrt(max(lambda_max(Kp), m_max) / m_min)``

   because ``||s(t)||_2^2 <= 2 V2(t) / m_min <= 2 V2(0) / m_min`` and ``eta~`` is a running
   average of ``s`` (``||eta~(t)||_2 <= max(||eta~(0)||_2, sup ||s||_2)``). The corrected
   condition is (36) with ``||gamma(0)||_2`` replaced by ``rho`` in (29), (30), (36) and in
   ``v_r_bar``, ``v_r1_bar``; ``kappa`` does not depend on the gains while
   ``lambda_max(Kp) <= m_max``, so the remark after Theorem 2 still holds.

All the bounds are very conservative: for the paper's Cases I and II with ``Kp = Kd = I`` the
guaranteed region is empty (the bound (39) of ``||tau||_inf`` exceeds ``tau_max`` already at
``gamma(0) = 0``), although backstepping tracks both references with a fraction of the thrust.

What the proofs assume for a general vehicle
--------------------------------------------
The paper proves Proposition 2, Lemma 1 and Theorem 1 for the Falcon; for another vehicle the
bounds here are generalized as follows, and :func:`proof_assumptions` checks (and
:func:`format_region` prints as ``WARNING:`` / ``note:`` lines, never raising) what the code
can check:

* **Assumption 2** (every thruster ``|u_i| <= u_max``): Proposition 2 is used with the
  per-thruster box, ``tau_max = min_i min(u_hi_i, -u_lo_i) / ||row_i(B^+)||_1``
  (:func:`force_limit`); Theorem 1 then gives ``thrust_lower <= h(x) <= thrust_upper``. The
  symmetric inner box wastes the larger side of asymmetric bounds.
* **P-1 and eq. (2)** (diagonal ``M``, ``m_bar I > M``): (39) bounds ``||M v_r'||_inf``, which
  needs ``m_bar = ||M||_inf``, not ``lambda_max(M)`` (equal only for a diagonal ``M``);
  ``kappa`` uses the extreme eigenvalues of the full ``M``, symmetric positive definite as
  :class:`~lmpc_cvx.VehicleParameters` checks.
* **Eq. (4)** (Lemma 1's Coriolis bound assumes the diagonal ``C`` of the Falcon): for the
  planar skew form ``C(v)`` with ``a = M v``,
  ``||C(v)||_inf = |a_1| + |a_2| <= 2 max(||M_1,:||_1, ||M_2,:||_1) ||v||_inf``, which is
  ``2 m_bar ||v||_inf`` for the Falcon. With ``coriolis=False``, ``C = 0``: ``c_bar = 0`` and
  P-2 and (22) hold trivially, but the bound is then one of the model without ``C``.
* **P-4** (``D(v)`` diagonal and positive definite): (30) uses ``||D_linear||_inf``; (24)
  needs ``-s^T (D(v) + Kd) s <= 0``. With ``D_quadratic >= 0`` it suffices that
  ``D_linear + D_linear^T`` is positive semi-definite (a singular one is a note, ``Kd > 0``
  covers it); if it is indefinite, ``-s^T D s`` is not necessarily dissipative, ``V2`` may
  grow and the region is *not* guaranteed unless ``lambda_min(Kd)`` covers the negative
  eigenvalue of the symmetric part (a warning).
* **P-5** (``B`` of full row rank) and **P-3** hold for every :class:`~lmpc_cvx.VehicleModel`;
  **P-6** is ``g = 0`` in the horizontal plane for every vehicle.
"""

from .assumptions import ProofAssumptions, proof_assumptions
from .bounds import (
    SQRT2,
    CoriolisDampingBounds,
    ReferenceBounds,
    TrajectoryBounds,
    coriolis_damping_bounds,
    force_limit,
    psi_d_bounds,
    reference_bounds,
    trajectory_bounds,
)
from .gains import DEFAULT_GAINS, GainRow, roa_versus_gains
from .region import (
    Condition36,
    RegionOfAttraction,
    condition_36,
    gamma0,
    region_of_attraction,
    transient_factor,
)
from .report import format_region

__all__ = [
    "DEFAULT_GAINS",
    "SQRT2",
    "Condition36",
    "CoriolisDampingBounds",
    "GainRow",
    "ProofAssumptions",
    "ReferenceBounds",
    "RegionOfAttraction",
    "TrajectoryBounds",
    "condition_36",
    "coriolis_damping_bounds",
    "force_limit",
    "format_region",
    "gamma0",
    "proof_assumptions",
    "psi_d_bounds",
    "reference_bounds",
    "region_of_attraction",
    "roa_versus_gains",
    "trajectory_bounds",
    "transient_factor",
]
