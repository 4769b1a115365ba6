"""Controllers by name, and one-call runs of the named scenarios."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from .backstepping import Backstepping
from .controller import Controller
from .errors import UnknownNameError
from .model import FalconModel
from .reference import Trajectory
from .scenarios import Scenario, scenario
from .simulation import SimulationResult, simulate


def _backstepping(model: FalconModel, trajectory: Trajectory, **options: Any) -> Controller:
    return Backstepping(model, trajectory, **options)


def _backstepping_sat(model: FalconModel, trajectory: Trajectory, **options: Any) -> Controller:
    return Backstepping(model, trajectory, saturate=True, **options)


def _lmpc(model: FalconModel, trajectory: Trajectory, **options: Any) -> Controller:
    from .lmpc import LMPC

    return LMPC(model, trajectory, **options)


def _nmpc(model: FalconModel, trajectory: Trajectory, **options: Any) -> Controller:
    from .nmpc import NMPC

    return NMPC(model, trajectory, **options)


_FACTORIES: dict[str, Callable[..., Controller]] = {
    "backstepping": _backstepping,
    "backstepping-sat": _backstepping_sat,
    "lmpc": _lmpc,
    "nmpc": _nmpc,
}


def controller_names() -> list[str]:
    """Names accepted by :func:`make_controller`."""
    return list(_FACTORIES)


def make_controller(name: str, model: FalconModel, trajectory: Trajectory, **options: Any) -> Controller:
    """Build the controller ``name`` (``backstepping``, ``backstepping-sat``, ``lmpc``, ``nmpc``)."""
    try:
        factory = _FACTORIES[name]
    except KeyError:
        raise UnknownNameError(f"unknown controller {name!r}; known controllers: {', '.join(_FACTORIES)}") from None
    return factory(model, trajectory, **options)


def run_scenario(
    name: str | Scenario,
    controller: str | Controller = "backstepping",
    *,
    steps: int | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    **options: Any,
) -> SimulationResult:
    """Run a named scenario with a controller given by name (and options) or as an object.

    The controller is built on the scenario's nominal model, as in the paper.
    """
    sc = scenario(name) if isinstance(name, str) else name
    ctrl = controller if isinstance(controller, Controller) else make_controller(
        controller, sc.model, sc.trajectory, **options
    )
    return simulate(
        sc.plant,
        ctrl,
        sc.trajectory,
        sc.x0,
        sc.steps if steps is None else steps,
        dt=sc.dt,
        disturbance=sc.disturbance,
        integrator=sc.integrator,
        scenario=sc.name,
        progress=progress,
    )
