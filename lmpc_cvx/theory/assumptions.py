"""What the proofs of Lemma 1 and Theorem 1 assume, checked for one vehicle.

The paper proves its bounds for the Falcon: a diagonal ``M`` (eq. 2), the diagonal Coriolis
matrix of eq. (4), a diagonal positive damping (P-4) and four thrusters of equal, symmetric
capacity ``+-u_max`` (Assumption 2). :func:`proof_assumptions` checks, for any
:class:`~lmpc_cvx.VehicleModel` (the :class:`~lmpc_cvx.FalconModel` included), which of these hold, which
ones the generalized bounds of :mod:`lmpc_cvx.theory` replace (``notes``) and which needed
property fails (``warnings``); :func:`~lmpc_cvx.theory.format_region` prints both. The list of
assumptions is in :mod:`lmpc_cvx.theory`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_weight
from ..vehicles import VehicleModel
from ..vehicles.model import as_vehicle_model

#: the vehicles the theory accepts (checked by :func:`~lmpc_cvx.vehicles.model.as_vehicle_model`)
Vehicle = VehicleModel

#: relative tolerance of the definiteness check of ``D_linear + D_linear^T`` (P-4)
DEFINITE_RTOL = 1e-12


@dataclass(frozen=True)
class ProofAssumptions:
    """The paper's model assumptions, checked for one vehicle.

    Attributes
    ----------
    vehicle : str
        The vehicle's name.
    symmetric_bounds : bool
        Assumption 2: every thruster has the bounds ``+-u_max`` with one ``u_max``.
    diagonal_inertia : bool
        ``M`` is diagonal as in eq. (2).
    diagonal_damping : bool
        ``D_linear`` is diagonal as in eq. (4).
    coriolis : bool
        The model includes ``C(nu)``.
    damping_eig_min : float
        The smallest eigenvalue of the symmetric part ``(D_linear + D_linear^T) / 2``; P-4
        (``D(nu) > 0``) at ``nu = 0`` needs it ``> 0``.
    kd_eig_min : float or None
        The smallest eigenvalue of ``Kd``, if the gain was given.
    warnings : tuple of str
        Properties the proofs need that fail: the guaranteed region is then not guaranteed.
    notes : tuple of str
        Deviations from the paper's model that the generalized bounds account for.
    """

    vehicle: str
    symmetric_bounds: bool
    diagonal_inertia: bool
    diagonal_damping: bool
    coriolis: bool
    damping_eig_min: float
    kd_eig_min: float | None
    warnings: tuple[str, ...]
    notes: tuple[str, ...]

    @property
    def holds(self) -> bool:
        """Whether every property the proofs need holds (no warning)."""
        return not self.warnings

    def lines(self) -> list[str]:
        """The warnings (``WARNING: ...``) and notes (``note: ...``) as report lines.

        Returns
        -------
        list of str
            Empty for the Falcon of the paper.
        """
        return [f"WARNING: {w}" for w in self.warnings] + [f"note: {n}" for n in self.notes]


def _diagonal(a: np.ndarray) -> bool:
    return bool(np.array_equal(a, np.diag(np.diag(a))))


def proof_assumptions(model: VehicleModel, Kd: ArrayLike | None = None) -> ProofAssumptions:
    """Check the assumptions of Lemma 1 and Theorem 1 for a vehicle (and optionally a gain ``Kd``).

    Never raises on a failed property: each becomes a line of ``warnings`` (a needed property
    fails) or ``notes`` (the generalized bounds replace the paper's). The checks:

    * P-4 through the damping: ``V2`` is non-increasing, eq. (24), if
      ``s^T (D(nu) + Kd) s >= 0``. ``D_quadratic >= 0`` (checked by the parameters), so
      ``lambda_min((D_linear + D_linear^T)/2) >= 0`` suffices; if it is negative, it still
      suffices that ``lambda_min(Kd)`` exceeds its magnitude (checked when ``Kd`` is given).
      Otherwise ``-s^T D s`` is not necessarily dissipative and the region is not guaranteed.
      A singular (semi-definite) symmetric part is a note: P-4 fails at ``nu = 0`` but
      ``Kd > 0`` keeps ``dV2/dt <= 0``.
    * Assumption 2 (equal symmetric bounds), a diagonal ``M`` and ``D_linear`` and
      ``coriolis=False``: notes on the bound that replaces the paper's.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    Kd : ArrayLike or None
        The damping gain of eq. (23), if known (matrix, diagonal or scalar).

    Returns
    -------
    ProofAssumptions
    """
    model = as_vehicle_model("model", model)
    kd_min = None if Kd is None else float(np.linalg.eigvalsh(as_weight("Kd", Kd, 3, definite=True)).min())
    M, D = np.asarray(model.M, dtype=float), np.asarray(model.D_linear, dtype=float)
    lower, upper = np.asarray(model.thrust_lower, dtype=float), np.asarray(model.thrust_upper, dtype=float)
    symmetric = bool(np.all(upper == -lower) and np.all(upper == upper[0]))
    coriolis = model.vehicle.coriolis
    d_eig = float(np.linalg.eigvalsh(0.5 * (D + D.T)).min())
    scale = DEFINITE_RTOL * max(float(np.abs(D).max()), 1e-300)
    warnings: list[str] = []
    notes: list[str] = []
    if d_eig < -scale:
        if kd_min is not None and kd_min + d_eig >= 0.0:
            notes.append(
                f"(D_linear + D_linear^T)/2 has eigenvalue {d_eig:.6g} < 0 (P-4 fails), but lambda_min(Kd) = "
                f"{kd_min:.6g} covers it: dV2/dt <= 0 in (24) still holds"
            )
        else:
            warnings.append(
                f"P-4 fails: (D_linear + D_linear^T)/2 has eigenvalue {d_eig:.6g} < 0, so -s^T D(nu) s is not "
                f"necessarily dissipative; V2 may grow, and the region (42) is NOT guaranteed unless "
                f"lambda_min(Kd) >= {-d_eig:.6g}"
            )
    elif d_eig <= scale:
        notes.append(
            "P-4 holds only semi-definitely: D_linear + D_linear^T is singular (D(0) is not > 0); "
            "dV2/dt <= 0 in (24) still holds because Kd > 0"
        )
    if not symmetric:
        notes.append(
            "Assumption 2 fails (thrust bounds not all +-u_max): Proposition 2 uses the per-thruster "
            "box min(thrust_upper_i, -thrust_lower_i), and Theorem 1 guarantees thrust_lower <= h(x) <= thrust_upper"
        )
    if not _diagonal(M):
        notes.append(
            "M is not diagonal (eq. 2): m_bar = ||M||_inf in (39) (not lambda_max(M) of P-1), "
            "max(||M_1,:||_1, ||M_2,:||_1) in (29); kappa uses the eigenvalues of M"
        )
    if not _diagonal(D):
        notes.append("D_linear is not diagonal: d1_bar = ||D_linear||_inf in (30)")
    if not coriolis:
        notes.append("the model has no Coriolis matrix (coriolis=False): c_bar = 0, and P-2 and (22) hold trivially")
    return ProofAssumptions(
        vehicle=str(getattr(model, "name", "falcon")),
        symmetric_bounds=symmetric,
        diagonal_inertia=_diagonal(M),
        diagonal_damping=_diagonal(D),
        coriolis=coriolis,
        damping_eig_min=d_eig,
        kd_eig_min=kd_min,
        warnings=tuple(warnings),
        notes=tuple(notes),
    )
