"""The closed-loop simulation: the loop, its result and the result's JSON form.

By job: :mod:`~lmpc_cvx.sim.loop` (:func:`simulate`: a controller and a plant in closed
loop, the disturbance, the failures that keep the steps before them) and
:mod:`~lmpc_cvx.sim.result` (:class:`SimulationResult`, the tracking MSE and the JSON
schema :data:`~lmpc_cvx.sim.result.RESULT_SCHEMA`). ``lmpc_cvx.simulation`` re-exports
these names under their historical module.
"""

from .loop import MAX_STEPS, DisturbanceFunction, InertialForce, simulate
from .result import RESULT_SCHEMA, RESULT_SCHEMA_V1, RESULT_SCHEMA_V2, SimulationResult, tracking_mse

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
]
