"""The names of the vehicle model under their historical module (compatibility).

The model lives in :mod:`lmpc_cvx.vehicles`: the Falcon of eq. (1)-(6) is the ``falcon``
preset of the one planar model (:class:`~lmpc_cvx.vehicles.falcon.FalconModel`, a
:class:`~lmpc_cvx.vehicles.VehicleModel`), the frames in :mod:`lmpc_cvx.vehicles.frames`
and the discrete steps in :mod:`lmpc_cvx.vehicles.integrators`. This module re-exports them
so that ``from lmpc_cvx.model import FalconModel, NX, NU, wrap_angle`` keeps working.
"""

from __future__ import annotations

from .vehicles.falcon import NU, FalconModel, FalconParameters
from .vehicles.frames import NX, rotation, wrap_angle
from .vehicles.integrators import INTEGRATORS, Integrator, check_integrator, integrate, integrate_with_jacobians
from .vehicles.model import VehicleModel
from .vehicles.parameters import as_hydro_error

__all__ = [
    "INTEGRATORS",
    "NU",
    "NX",
    "FalconModel",
    "FalconParameters",
    "Integrator",
    "VehicleModel",
    "as_hydro_error",
    "check_integrator",
    "integrate",
    "integrate_with_jacobians",
    "rotation",
    "wrap_angle",
]
