"""Planar marine vehicles: the one 3-DOF model (eq. 1-6), its parameters, its discrete steps and the presets.

By job: :mod:`~lmpc_cvx.vehicles.parameters` (the numbers of a vehicle),
:mod:`~lmpc_cvx.vehicles.model` (its dynamics and Jacobians), :mod:`~lmpc_cvx.vehicles.integrators`
(Euler and RK4 steps), :mod:`~lmpc_cvx.vehicles.frames` (``R(psi)`` and angle wrapping),
:mod:`~lmpc_cvx.vehicles.presets` (the vehicles by name), :mod:`~lmpc_cvx.vehicles.falcon` (the
paper's Falcon as a preset) and :mod:`~lmpc_cvx.vehicles.symbolic` (the same model in CasADi).
"""

from .falcon import FalconModel, FalconParameters, from_falcon
from .model import VehicleModel
from .parameters import VehicleParameters, thruster_matrix
from .presets import vehicle, vehicles

__all__ = [
    "FalconModel",
    "FalconParameters",
    "VehicleModel",
    "VehicleParameters",
    "from_falcon",
    "thruster_matrix",
    "vehicle",
    "vehicles",
]
