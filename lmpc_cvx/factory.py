"""Controllers by name, and one-call runs of the named scenarios."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from .backstepping import Backstepping
from .control.base import Controller
from .errors import InvalidArgumentError, UnknownNameError
from .scenarios import Scenario, scenario
from .sim import SimulationResult, simulate
from .trajectory import Trajectory
from .vehicles.model import VehicleModel


def _backstepping(model: VehicleModel, trajectory: Trajectory, **options: Any) -> Controller:
    return Backstepping(model, trajectory, **options)


def _backstepping_sat(model: VehicleModel, trajectory: Trajectory, **options: Any) -> Controller:
    return Backstepping(model, trajectory, saturate=True, **options)


def _lmpc(model: VehicleModel, trajectory: Trajectory, **options: Any) -> Controller:
    from .control.lmpc import LMPC

    return LMPC(model, trajectory, **options)


def _nmpc(model: VehicleModel, trajectory: Trajectory, **options: Any) -> Controller:
    from .control.nmpc import NMPC

    return NMPC(model, trajectory, **options)


_FACTORIES: dict[str, Callable[..., Controller]] = {
    "backstepping": _backstepping,
    "backstepping-sat": _backstepping_sat,
    "lmpc": _lmpc,
    "nmpc": _nmpc,
}


def controller_names() -> list[str]:
    """Names accepted by :func:`make_controller`.

    Returns
    -------
    list of str
        ``["backstepping", "backstepping-sat", "lmpc", "nmpc"]``.
    """
    return list(_FACTORIES)


def make_controller(name: str, model: VehicleModel, trajectory: Trajectory, **options: Any) -> Controller:
    """Build the controller ``name`` (``backstepping``, ``backstepping-sat``, ``lmpc``, ``nmpc``).

    Parameters
    ----------
    name : str
        One of :func:`controller_names`: the backstepping law ``h(x)`` of eq. (23),
        ``h_sat(x)`` (``backstepping-sat``), the LMPC or the nonlinear MPC reference.
    model : VehicleModel
        The controller's (nominal) model, any vehicle.
    trajectory : Trajectory
        The planar reference ``p(t)``.
    **options
        Keyword arguments of the controller's constructor (:class:`~lmpc_cvx.backstepping.Backstepping`,
        :class:`~lmpc_cvx.LMPC` or :class:`~lmpc_cvx.control.nmpc.NMPC`).

    Returns
    -------
    Controller
        The new controller.

    Raises
    ------
    UnknownNameError
        For a ``name`` not in :func:`controller_names`.
    """
    try:
        factory = _FACTORIES[name]
    except KeyError:
        raise UnknownNameError(f"unknown controller {name!r}; known controllers: {', '.join(_FACTORIES)}") from None
    return factory(model, trajectory, **options)


def _with_scenario_options(sc: Scenario, controller: str, options: dict[str, Any]) -> dict[str, Any]:
    """The scenario's options under the given ones; a ``settings`` object given replaces them all."""
    if options.get("settings") is not None:
        return options
    return {**sc.controller_options(controller), **options}


def run_scenario(
    name: str | Scenario,
    controller: str | Controller = "backstepping",
    *,
    steps: int | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    **options: Any,
) -> SimulationResult:
    """Run a named scenario with a controller given by name (and options) or as an object.

    The controller is built on the scenario's nominal model, as in the paper, with the
    scenario's options for it (:meth:`~lmpc_cvx.scenarios.Scenario.controller_options`)
    under the ``options`` given here; a ``settings=`` object given here replaces the
    scenario's options altogether.

    Parameters
    ----------
    name : str or Scenario
        A name of :func:`~lmpc_cvx.scenarios.scenario_names`, or a scenario.
    controller : str or Controller
        A name of :func:`controller_names` (built by :func:`make_controller` on the
        scenario's nominal model and trajectory), or a controller object used as it is.
    steps : int, optional
        The number of control steps; the scenario's ``steps`` by default.
    progress : callable, optional
        A wrapper of the step iterator (e.g. ``tqdm.tqdm``) to show progress.
    **options
        Options of :func:`make_controller` when ``controller`` is a name; with a controller
        object they are an error (the object is already configured).

    Returns
    -------
    SimulationResult
        The closed-loop run of :func:`~lmpc_cvx.simulate`.

    Raises
    ------
    InvalidArgumentError
        If ``options`` are given together with a controller object.
    """
    if isinstance(controller, Controller) and options:
        raise InvalidArgumentError(
            f"options {sorted(options)} apply to a controller given by name, not to the object {controller!r}"
        )
    sc = scenario(name) if isinstance(name, str) else name
    ctrl = (
        controller
        if isinstance(controller, Controller)
        else make_controller(controller, sc.model, sc.trajectory, **_with_scenario_options(sc, controller, options))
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
