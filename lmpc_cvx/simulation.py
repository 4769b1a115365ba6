"""Closed-loop simulation under its historical module: the names of :mod:`lmpc_cvx.sim`.

The loop is :mod:`lmpc_cvx.sim.loop` and the result with its JSON form
:mod:`lmpc_cvx.sim.result`; this module re-exports them so that
``from lmpc_cvx.simulation import simulate, SimulationResult, MAX_STEPS`` keeps working.
"""

from __future__ import annotations

from .io import write_json_atomic
from .sim.loop import MAX_STEPS, DisturbanceFunction, InertialForce, simulate
from .sim.result import RESULT_SCHEMA, RESULT_SCHEMA_V1, RESULT_SCHEMA_V2, SimulationResult, tracking_mse

__all__ = [
    "MAX_STEPS",
    "RESULT_SCHEMA",
    "RESULT_SCHEMA_V1",
    "RESULT_SCHEMA_V2",
    "DisturbanceFunction",
    "InertialForce",
    "SimulationResult",
    "simulate",
    "tracking_mse",
    "write_json_atomic",
]
