"""Planar marine vehicles: the general 3-DOF model, its parameters and the presets."""

from .model import VehicleModel
from .parameters import VehicleParameters, thruster_matrix
from .presets import from_falcon, vehicle, vehicles

__all__ = ["VehicleModel", "VehicleParameters", "from_falcon", "thruster_matrix", "vehicle", "vehicles"]
