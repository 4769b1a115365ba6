"""The named simulation scenarios: the paper's (Section V, docs/protocol.md) and one pair per preset.

``paper-case1`` and ``paper-case2`` are the nominal runs of Figs. 2-7;
``paper-case1-disturbed`` and ``paper-case2-disturbed`` are the robustness runs of
Figs. 8-11 and Tables I-II: the plant's hydrodynamic coefficients are 1.3 times the
nominal ones and a constant body-frame force [100 N, 100 N, 0 N m] acts on it.

The other presets (:func:`lmpc_cvx.vehicles`) get the same pair, sized to the vehicle:
``bluerov2-sine`` / ``bluerov2-sine-disturbed`` (the BlueROV2 Heavy on a 0.3 m/s sinusoid,
dt = 0.1 s) and ``supply-vessel-sine`` / ``supply-vessel-sine-disturbed`` (the 76 m supply
vessel on a 2 m/s sinusoid of 40 m amplitude, dt = 1 s, horizon 10), and for the vessel
``supply-vessel-long``, the nominal run with a horizon sized to its slowest dynamics (N = 50
at dt = 2 s). Their controllers take
the thrust weight :func:`falcon_equivalent_R`, so that the cost weighs the normalized thrusts
as the paper weighs the Falcon's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validation import FloatArray
from .errors import UnknownNameError
from .model import FalconModel
from .settings import PAPER_R, HorizonSettings
from .thrust import ThrustBox
from .trajectory import Trajectory
from .vehicles import VehicleModel, vehicle

#: initial state of every paper scenario (Section V-A)
PAPER_X0 = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
#: the disturbed runs' constant body-frame force (Section V-C)
PAPER_DISTURBANCE = (100.0, 100.0, 0.0)

#: MSE values printed in the paper's Tables I and II (for comparison only)
PAPER_TABLES: dict[str, dict[str, dict[str, float]]] = {
    "paper-case1-disturbed": {
        "backstepping": {"x": 0.0418, "y": 0.0297, "psi": 0.3207},
        "lmpc": {"x": 0.0052, "y": 0.0015, "psi": 0.0184},
    },
    "paper-case2-disturbed": {
        "backstepping": {"x": 0.1483, "y": 0.0977, "psi": 1.0081},
        "lmpc": {"x": 0.0059, "y": 0.0005, "psi": 0.2480},
    },
}


@dataclass(frozen=True)
class Scenario:
    """Everything :func:`~lmpc_cvx.simulate` needs besides the controller.

    Attributes
    ----------
    name : str
        The scenario's name (one of :func:`scenario_names` for the paper's).
    description : str
        A one-line description (case, trajectory, plant).
    plant : VehicleModel
        The simulated vehicle; its ``nominal`` model is the controllers' (:attr:`model`).
        The disturbed runs use ``hydro_error=0.3``.
    trajectory : Trajectory
        The planar reference ``p(t)``; in the paper's runs the sinusoid (43) or the figure eight (44).
    x0 : ndarray, shape (6,)
        The initial state ``x(0) = [eta, nu] = [x, y, psi, u, v, r]`` [m, m, rad, m/s, m/s, rad/s].
    steps : int
        The number of control steps.
    dt : float
        The sampling period [s].
    disturbance : ndarray, shape (3,), optional
        The constant body-frame generalized force on the plant [N, N, N m]; ``None`` for none.
    integrator : str
        The plant's discrete step: ``"euler"`` or ``"rk4"``.
    figures : tuple of int
        The paper's figures that the run reproduces.
    paper_mse : dict
        The MSE values of Tables I-II, ``{controller: {"x" | "y" | "psi": mse}}`` (empty when
        the paper prints none).
    settings : dict
        Options of :class:`~lmpc_cvx.settings.HorizonSettings` sized to the vehicle (``dt``,
        ``horizon``, ``R``, ...), given to the receding-horizon controllers built for the
        scenario; the gains ``Kp``, ``Kd`` among them also go to the backstepping law. Empty
        for the paper's scenarios (the defaults are the paper's).
    """

    name: str
    description: str
    plant: VehicleModel
    trajectory: Trajectory
    x0: FloatArray
    steps: int
    dt: float = 0.1
    disturbance: FloatArray | None = None
    integrator: str = "euler"
    figures: tuple[int, ...] = ()
    paper_mse: dict[str, dict[str, float]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> VehicleModel:
        """The controllers' model: the nominal vehicle."""
        return self.plant.nominal

    @property
    def horizon(self) -> int:
        """int: The receding-horizon controllers' horizon ``N`` (:attr:`settings`, else the paper's 5)."""
        return int(self.settings.get("horizon", HorizonSettings().horizon))

    @property
    def vehicle(self) -> str:
        """str: The vehicle's preset name (``"falcon"`` for the paper's scenarios)."""
        return self.plant.name

    def controller_options(self, controller: str) -> dict[str, Any]:
        """The options this scenario gives a controller built by name.

        Parameters
        ----------
        controller : str
            A name of :func:`~lmpc_cvx.factory.controller_names`.

        Returns
        -------
        dict
            :attr:`settings` for ``lmpc`` and ``nmpc``; its gains ``Kp``, ``Kd`` for the
            backstepping laws.
        """
        if controller in ("lmpc", "nmpc"):
            return dict(self.settings)
        return {k: v for k, v in self.settings.items() if k in ("Kp", "Kd")}


def falcon_equivalent_R(model: Any) -> FloatArray:
    """The thrust weight that weighs a vehicle's normalized thrusts as ``R = 1e-4 I`` weighs the Falcon's.

    With ``u = c + r w`` (:class:`~lmpc_cvx.thrust.ThrustBox`), the thrust cost is
    ``w^T diag(r) R diag(r) w`` (plus terms linear in ``w``); the Falcon's ``r = 500 N`` and
    ``R = 1e-4`` give ``25`` per thruster. This returns ``R = diag(25 / r_i^2)``.

    Parameters
    ----------
    model : VehicleModel
        The vehicle (its thrust bounds).

    Returns
    -------
    ndarray, shape (n, n)
        The diagonal weight [1/N^2].
    """
    r = ThrustBox.of_model(model).radius
    return np.diag(PAPER_R[0] * 500.0**2 / r**2)


def _paper(name: str) -> Scenario:
    case2 = "case2" in name
    disturbed = name.endswith("-disturbed")
    trajectory = Trajectory.figure_eight() if case2 else Trajectory.sine()
    if case2:
        figures = (10, 11) if disturbed else (5, 6, 7)
    else:
        figures = (8, 9) if disturbed else (2, 3, 4)
    what = "eight-shaped trajectory (44)" if case2 else "sinusoidal trajectory (43)"
    extra = ", 30 % hydrodynamic error and a [100 N, 100 N, 0] body-frame force" if disturbed else ", nominal plant"
    return Scenario(
        name=name,
        description=f"Case {'II' if case2 else 'I'}: {what}{extra}",
        plant=FalconModel(hydro_error=0.3 if disturbed else 0.0),
        trajectory=trajectory,
        x0=np.array(PAPER_X0),
        steps=295 if case2 else 195,
        dt=0.1,
        disturbance=np.array(PAPER_DISTURBANCE) if disturbed else None,
        figures=figures,
        paper_mse=PAPER_TABLES.get(name, {}),
    )


def _bluerov2(name: str) -> Scenario:
    disturbed = name.endswith("-disturbed")
    plant = VehicleModel(vehicle("bluerov2-heavy"), hydro_error=0.3 if disturbed else 0.0)
    extra = ", 30 % hydrodynamic error and a [5 N, 5 N, 0] body-frame force" if disturbed else ", nominal plant"
    return Scenario(
        name=name,
        description=f"BlueROV2 Heavy: sinusoid at 0.3 m/s (amplitude 1 m, 0.3 rad/s){extra}",
        plant=plant,
        trajectory=Trajectory.sine(speed=0.3, amplitude=1.0, omega=0.3),
        x0=np.array(PAPER_X0),
        steps=300,
        dt=0.1,
        disturbance=np.array([5.0, 5.0, 0.0]) if disturbed else None,
        settings={"R": falcon_equivalent_R(plant)},
    )


def _supply_vessel(name: str) -> Scenario:
    disturbed = name.endswith("-disturbed")
    plant = VehicleModel(vehicle("supply-vessel"), hydro_error=0.3 if disturbed else 0.0)
    extra = ", 30 % hydrodynamic error and a [50 kN, 50 kN, 0] body-frame force" if disturbed else ", nominal plant"
    return Scenario(
        name=name,
        description=f"supply vessel (76 m): sinusoid at 2 m/s (amplitude 40 m, 0.02 rad/s), 10 m off{extra}",
        plant=plant,
        trajectory=Trajectory.sine(speed=2.0, amplitude=40.0, omega=0.02),
        x0=np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        steps=300,
        dt=1.0,
        disturbance=np.array([5e4, 5e4, 0.0]) if disturbed else None,
        settings={"dt": 1.0, "horizon": 10, "R": falcon_equivalent_R(plant)},
    )


#: the horizon of ``supply-vessel-long`` and its sampling period [s]: 100 s of prediction
LONG_HORIZON, LONG_DT = 50, 2.0


def _supply_vessel_long(name: str) -> Scenario:
    """The supply vessel with a horizon as long as its slowest dynamics: N = 50 at dt = 2 s.

    The nominal model's time constants (the eigenvalues of ``M^-1 D``) are 11.5 s (surge),
    44 s (sway) and 88 s (yaw); ``supply-vessel-sine``'s 10 steps of 1 s see less than the
    fastest of them. 50 steps of 2 s predict 100 s: 1.1 times the slowest, 2.3 times sway's,
    8.7 times surge's, and a third of the reference's period (2 pi / 0.02 rad/s = 314 s),
    while dt stays a sixth of the fastest time constant (the explicit Euler step of the plant and
    the prediction stays accurate and stable). 300 steps run 600 s, about two periods.
    """
    plant = VehicleModel(vehicle("supply-vessel"))
    return Scenario(
        name=name,
        description=(
            "supply vessel (76 m): sinusoid at 2 m/s (amplitude 40 m, 0.02 rad/s), 10 m off, nominal plant;"
            f" N = {LONG_HORIZON} at dt = {LONG_DT:g} s (100 s, past the 88 s yaw time constant)"
        ),
        plant=plant,
        trajectory=Trajectory.sine(speed=2.0, amplitude=40.0, omega=0.02),
        x0=np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        steps=300,
        dt=LONG_DT,
        settings={"dt": LONG_DT, "horizon": LONG_HORIZON, "R": falcon_equivalent_R(plant)},
    )


#: the paper's scenarios (Figs. 2-11, Tables I-II)
PAPER_SCENARIOS: tuple[str, ...] = ("paper-case1", "paper-case2", "paper-case1-disturbed", "paper-case2-disturbed")
#: the other presets' scenarios, by vehicle
VEHICLE_SCENARIOS: dict[str, tuple[str, ...]] = {
    "bluerov2-heavy": ("bluerov2-sine", "bluerov2-sine-disturbed"),
    "supply-vessel": ("supply-vessel-sine", "supply-vessel-sine-disturbed", "supply-vessel-long"),
}
SCENARIOS: tuple[str, ...] = PAPER_SCENARIOS + tuple(n for names in VEHICLE_SCENARIOS.values() for n in names)


def scenario_names() -> list[str]:
    """Names accepted by :func:`scenario`.

    Returns
    -------
    list of str
        :data:`SCENARIOS`: the paper's, then the other presets'.
    """
    return list(SCENARIOS)


def scenario(name: str) -> Scenario:
    """The named scenario; unknown names raise an error that lists the known ones.

    Parameters
    ----------
    name : str
        One of :func:`scenario_names`.

    Returns
    -------
    Scenario
        A new scenario object.

    Raises
    ------
    UnknownNameError
        For an unknown ``name``.
    """
    if name not in SCENARIOS:
        raise UnknownNameError(f"unknown scenario {name!r}; known scenarios: {', '.join(SCENARIOS)}")
    if name.startswith("bluerov2"):
        return _bluerov2(name)
    if name == "supply-vessel-long":
        return _supply_vessel_long(name)
    if name.startswith("supply-vessel"):
        return _supply_vessel(name)
    return _paper(name)
