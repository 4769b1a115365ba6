"""lmpc_cvx: Lyapunov-based model predictive control of the Falcon AUV as convex QPs.

Shen, Shi and Buckham, "Trajectory Tracking Control of an Autonomous Underwater
Vehicle Using Lyapunov-Based Model Predictive Control", IEEE TIE 65(7), 2018.
Equation numbers in the docstrings refer to that paper.
"""

from .backstepping import Backstepping
from .control.base import Controller, SolverInfo, StepRecord
from .control.horizon import Plan
from .control.lmpc import LMPC
from .errors import (
    AssumptionViolationError,
    InvalidArgumentError,
    LmpcError,
    OutputFileError,
    ResultFileError,
    SimulationError,
    TrajectorySpanError,
    UnknownNameError,
    UnknownOptionError,
)
from .factory import controller_names, make_controller, run_scenario
from .reference import AugmentedReference, augmented_reference
from .scenarios import PAPER_TABLES, Scenario, scenario, scenario_names
from .settings import HorizonSettings
from .sim import InertialForce, SimulationResult, simulate
from .thrust import ThrustBox
from .trajectory import Trajectory
from .vehicles import FalconModel, FalconParameters, VehicleModel, VehicleParameters, thruster_matrix, vehicle, vehicles
from .vehicles.frames import rotation, wrap_angle

__version__ = "0.1.0"

__all__ = [
    "LMPC",
    "PAPER_TABLES",
    "AssumptionViolationError",
    "AugmentedReference",
    "Backstepping",
    "Controller",
    "FalconModel",
    "FalconParameters",
    "HorizonSettings",
    "InertialForce",
    "InvalidArgumentError",
    "LmpcError",
    "OutputFileError",
    "Plan",
    "ResultFileError",
    "Scenario",
    "SimulationError",
    "SimulationResult",
    "SolverInfo",
    "StepRecord",
    "ThrustBox",
    "Trajectory",
    "TrajectorySpanError",
    "UnknownNameError",
    "UnknownOptionError",
    "VehicleModel",
    "VehicleParameters",
    "__version__",
    "augmented_reference",
    "controller_names",
    "make_controller",
    "rotation",
    "run_scenario",
    "scenario",
    "scenario_names",
    "simulate",
    "thruster_matrix",
    "vehicle",
    "vehicles",
    "wrap_angle",
]
