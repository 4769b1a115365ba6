"""The remark after Theorem 2: smaller gains give a larger guaranteed region.

:func:`roa_versus_gains` tabulates the region (42) of :func:`~lmpc_cvx.theory.region_of_attraction`
for ``Kp = Kd = k I`` over a list of gains ``k``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from .._validation import as_positive, as_span
from ..errors import InvalidArgumentError
from ..trajectory import Trajectory, as_trajectory
from ..vehicles import VehicleModel
from ..vehicles.model import as_vehicle_model
from .bounds import reference_bounds
from .region import region_of_attraction

#: gains of the default table of :func:`roa_versus_gains` (``Kp = Kd = k I``)
DEFAULT_GAINS: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class GainRow:
    """One row of :func:`roa_versus_gains`: ``Kp = Kd = k I``.

    Attributes
    ----------
    k : float
        The gain.
    radius : float
        The admitted ``||gamma(0)||_2``.
    rho_max : float
        The bound of ``||eta~||_inf``, ``||s||_inf`` it guarantees.
    lhs_at_zero : float
        The left side of (36) at ``||gamma(0)|| = 0`` [N].
    tau_max : float
        Eq. (26) [N].
    """

    k: float
    radius: float
    rho_max: float
    lhs_at_zero: float
    tau_max: float

    @property
    def empty(self) -> bool:
        """Whether the guaranteed region is empty at this gain."""
        return self.radius == 0.0


def roa_versus_gains(
    model: VehicleModel,
    trajectory: Trajectory,
    gains: Iterable[float] = DEFAULT_GAINS,
    *,
    span: tuple[float, float],
    printed: bool = False,
    samples: int | None = None,
) -> list[GainRow]:
    """The remark after Theorem 2: the admitted ``||gamma(0)||_2`` for ``Kp = Kd = k I``, each ``k``.

    Only the last term ``sqrt(2)(kp_bar + kd_bar) rho`` of (36) depends on the gains (and
    ``kappa`` does not while ``k <= m_max``), so the radius does not decrease as ``k`` shrinks.
    Rows come in the order of ``gains``.

    Parameters
    ----------
    model : VehicleModel
        The controller's nominal vehicle.
    trajectory : Trajectory
        The reference ``p(t)``.
    gains : Iterable of float
        The values of ``k``, each ``> 0``.
    span : tuple of float
        ``(t0, t1)`` of the bounds.
    printed : bool
        Use the paper's formulas as printed.
    samples : int or None
        Grid size of the numerical bounds.

    Returns
    -------
    list of GainRow
    """
    model = as_vehicle_model("model", model)
    trajectory = as_trajectory("trajectory", trajectory)
    t0, t1 = as_span("span", span)
    if isinstance(gains, (str, bytes)):
        raise InvalidArgumentError(f"gains must be a sequence of positive numbers, got {gains!r}")
    try:
        ks = [as_positive("gains", k) for k in gains]
    except TypeError as exc:
        raise InvalidArgumentError(f"gains must be a sequence of positive numbers, got {gains!r}") from exc
    if not ks:
        raise InvalidArgumentError("gains must not be empty")
    bounds = reference_bounds(trajectory, t0, t1, printed=printed, samples=samples)
    rows = []
    for k in ks:
        roa = region_of_attraction(model, trajectory, k, k, span=(t0, t1), printed=printed, bounds=bounds)
        rows.append(GainRow(k, roa.radius, roa.rho_max, roa.at_zero.lhs, roa.tau_max))
    return rows
