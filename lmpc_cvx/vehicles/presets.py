"""Vehicle presets by name; each one's sources are in docs/vehicles.md."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import UnknownNameError
from .falcon import from_falcon
from .parameters import VehicleParameters

#: kilogram-force [N]
KGF = 9.80665
#: 1/sqrt(2): the direction cosines of the BlueROV2's vectored thrusters at +-45 deg
_S = 0.7071067811865476
#: the BlueROV2's yaw arm (0.156 + 0.111) / sqrt(2) m of every horizontal thruster
_ARM = 0.18879751057680816


def bluerov2_heavy() -> VehicleParameters:
    """The BlueROV2 Heavy, planar part of the benchmark model of von Benzon et al. (2022).

    Inertia, added mass and damping from Table A1 of the paper; the four vectored
    horizontal T200 thrusters (front-right, front-left, rear-right, rear-left at
    ``(+-0.156, +-0.111)`` m, pointing at -45, 45, -135, 135 deg) with the benchmark's
    thrust configuration matrix; bounds from Blue Robotics' T200 data at 14 V (forward
    4.524 kgf, reverse 3.517 kgf). Sources and derivations: docs/vehicles.md.

    Returns
    -------
    VehicleParameters
        The vehicle (4 thrusters, asymmetric bounds).
    """
    return VehicleParameters(
        name="bluerov2-heavy",
        M_rigid=np.diag([13.5, 13.5, 0.37]),
        M_added=np.diag([6.36, 7.12, 0.222]),
        D_linear=np.diag([13.7, 0.0, 0.0]),
        D_quadratic=np.array([141.0, 217.0, 1.5]),
        B=np.array(
            [
                [_S, _S, -_S, -_S],
                [-_S, _S, -_S, _S],
                [-_ARM, _ARM, _ARM, -_ARM],
            ]
        ),
        thrust_lower=np.full(4, -3.517 * KGF),
        thrust_upper=np.full(4, 4.524 * KGF),
    )


def supply_vessel() -> VehicleParameters:
    """Fossen's 76.2 m offshore supply vessel (6000 t), the low-speed dynamic-positioning model.

    The bis-normalized ``M`` and ``D`` of Fossen's Python Vehicle Simulator (``supply.py``)
    and MSS toolbox (``supply.m``), scaled to SI with ``m = 6.0e6`` kg, ``L = 76.2`` m,
    ``g = 9.81``; two bow and two stern tunnel thrusters and two main propellers
    (``n = 6``) with the bounds ``K_i n_max,i^2``. A linear model without ``C(nu)``
    (``coriolis=False``), as in the source. Sources and derivations: docs/vehicles.md.

    Returns
    -------
    VehicleParameters
        The vehicle (6 thrusters).
    """
    m, L, g = 6000.0e3, 76.2, 9.81
    Tinv = np.diag([1.0, 1.0, L])
    M_bis = np.array([[1.1274, 0.0, 0.0], [0.0, 1.8902, -0.0744], [0.0, -0.0744, 0.1278]])
    D_bis = np.array([[0.0358, 0.0, 0.0], [0.0, 0.1183, -0.0124], [0.0, -0.0041, 0.0308]])
    M = m * Tinv @ M_bis @ Tinv
    M_rigid = np.diag([m, m, 0.0])  # the sources give the total M only; the rest is in M_added
    K = np.array([3.2, 3.2, 3.2, 3.2, 31.2, 31.2])  # thrust coefficients [N / rpm^2]
    n_max = np.array([250.0, 250.0, 250.0, 250.0, 160.0, 160.0])  # [rpm]
    return VehicleParameters(
        name="supply-vessel",
        M_rigid=M_rigid,
        M_added=M - M_rigid,
        D_linear=m * np.sqrt(g / L) * Tinv @ D_bis @ Tinv,
        D_quadratic=np.zeros(3),
        B=np.array(
            [
                [0.0, 0.0, 0.0, 0.0, 1.0, 1.0],
                [1.0, 1.0, 1.0, 1.0, 0.0, 0.0],
                [30.0, 22.0, -22.0, -30.0, -8.0, 8.0],
            ]
        ),
        thrust_lower=-K * n_max**2,
        thrust_upper=K * n_max**2,
        coriolis=False,
    )


_PRESETS: dict[str, Callable[[], VehicleParameters]] = {
    "falcon": from_falcon,
    "bluerov2-heavy": bluerov2_heavy,
    "supply-vessel": supply_vessel,
}


def vehicles() -> list[str]:
    """The names of the vehicle presets.

    Returns
    -------
    list of str
        Names accepted by :func:`vehicle`.
    """
    return list(_PRESETS)


def vehicle(name: str) -> VehicleParameters:
    """The parameters of a preset vehicle.

    Parameters
    ----------
    name : str
        One of :func:`vehicles`.

    Returns
    -------
    VehicleParameters
        The preset (a new, immutable object).

    Raises
    ------
    UnknownNameError
        If ``name`` is not a preset; the message lists them.
    """
    try:
        make = _PRESETS[name]
    except (KeyError, TypeError):
        raise UnknownNameError(f"unknown vehicle {name!r}; presets: {', '.join(_PRESETS)}") from None
    return make()
