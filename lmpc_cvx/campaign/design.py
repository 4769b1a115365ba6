"""The design of a campaign: the parameters it varies, their values and distributions, its runs.

The pieces that :mod:`lmpc_cvx.campaign.spec` validates and assembles into a
:class:`~lmpc_cvx.campaign.CampaignSpec`: the parameters (:data:`PLANT_PARAMETERS`,
:data:`CONTROLLER_PARAMETERS`) with the checks of their values, the random
:class:`Distribution` of a parameter, a :class:`ControllerSpec`, a
:class:`~lmpc_cvx.campaign.RunSpec` and the stable keys of the runs
(:func:`scenario_fingerprint`), and the check that builds every controller of a spec once on
each of its scenarios, before any run.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import MAX_DT
from ..errors import InvalidArgumentError, UnknownNameError
from ..settings import MAX_HORIZON
from ..sim.loop import MAX_STEPS

if TYPE_CHECKING:
    from .spec import CampaignSpec

#: parameters of the simulated plant and the task: (kind, lower bound, bound included, description)
PLANT_PARAMETERS: dict[str, tuple[str, float | None, bool, str]] = {
    "hydro_error": ("float", -1.0, False, "relative error of the plant's hydrodynamic coefficients"),
    "disturbance_magnitude": ("float", 0.0, True, "body-frame force [N] replacing the scenario's disturbance"),
    "disturbance_direction": ("float", None, True, "its direction in the horizontal plane [rad] (0: surge)"),
    "offset_x": ("float", None, True, "added to the initial x [m]"),
    "offset_y": ("float", None, True, "added to the initial y [m]"),
    "offset_psi": ("float", None, True, "added to the initial heading [rad]"),
    "dt": ("float", 0.0, False, "sampling period [s] of the plant and the controllers"),
    "steps": ("int", 1, True, "number of control steps"),
}
#: options of the receding-horizon controllers (``Kp``, ``Kd`` also of backstepping)
CONTROLLER_PARAMETERS: dict[str, tuple[str, float | None, bool, str]] = {
    "horizon": ("int", 1, True, "prediction horizon N"),
    "Kp": ("float", 0.0, False, "backstepping position gain (scalar)"),
    "Kd": ("float", 0.0, False, "backstepping velocity gain (scalar)"),
    "R": ("float", 0.0, False, "thrust weight (scalar, times I)"),
    "Q": ("float", 0.0, True, "state weight (scalar, times I)"),
    "P": ("float", 0.0, True, "terminal weight (scalar, times I)"),
}
PARAMETERS = {**PLANT_PARAMETERS, **CONTROLLER_PARAMETERS}
#: the largest values of the integer parameters that a run accepts (simulate's and Settings' limits)
INTEGER_MAXIMA: dict[str, int] = {"steps": MAX_STEPS, "horizon": MAX_HORIZON}
#: the largest values of the real parameters that a run accepts
REAL_MAXIMA: dict[str, float] = {"dt": MAX_DT}
#: the parameters the backstepping laws take
LAW_PARAMETERS = ("Kp", "Kd")
DISTRIBUTIONS = ("uniform", "normal", "choice")


class CampaignSpecError(InvalidArgumentError):
    """A campaign spec that cannot be run; the message names the key and the value."""


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a campaign.

    Attributes
    ----------
    controller : str
        A name of :func:`lmpc_cvx.controller_names`.
    backend : str or None
        The QP backend of the LMPC.
    label : str
        Its name in the table and the report (default ``"lmpc [daqp]"``, ``"nmpc"``, ...).
    options : dict
        Keyword options of the controller's constructor.
    """

    controller: str
    backend: str | None
    label: str
    options: dict[str, Any] = field(default_factory=dict)

    def takes(self, parameter: str) -> bool:
        """Whether a grid or random ``parameter`` applies to this controller.

        Parameters
        ----------
        parameter : str
            A name of :data:`PARAMETERS`.

        Returns
        -------
        bool
            True for plant parameters, and for controller parameters the controller takes.
        """
        if parameter in PLANT_PARAMETERS:
            return True
        return self.controller in ("lmpc", "nmpc") or parameter in LAW_PARAMETERS


@dataclass(frozen=True)
class Distribution:
    """A random parameter: ``uniform = [low, high]``, ``normal = [mean, std]`` or ``choice = [...]``.

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    args : tuple
        Its arguments.
    """

    kind: str
    args: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        """One value.

        Parameters
        ----------
        rng : numpy.random.Generator
            The run's generator.

        Returns
        -------
        float or object
            The drawn value.
        """
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run of a campaign, everything a worker needs (plain data: it pickles).

    Attributes
    ----------
    key : str
        Stable identifier: a hash of :attr:`identity`.
    identity : dict
        Scenario, controller, grid point, sample, seed and steps: what makes the run.
    params : dict
        The parameter values of the run, the random draws included.
    save_trajectory : bool
        Whether the full trajectory is kept.
    """

    key: str
    identity: dict[str, Any]
    params: dict[str, Any]
    save_trajectory: bool = False


def scenario_fingerprint(name: str) -> str:
    """A hash of what a scenario defines (so that a changed scenario changes its runs' keys).

    Parameters
    ----------
    name : str
        A scenario name.

    Returns
    -------
    str
        16 hex digits.
    """
    from ..scenarios import scenario

    sc = scenario(name)
    disturbance = None if sc.disturbance is None else np.asarray(sc.disturbance).tolist()
    settings = {k: np.asarray(v).tolist() for k, v in sc.settings.items()}
    what = [
        sc.description,
        repr(sc.plant),
        np.asarray(sc.x0).tolist(),
        sc.steps,
        sc.dt,
        disturbance,
        sc.integrator,
        settings,
    ]
    return _digest(what)[:16]


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str).encode()).hexdigest()


def _integer(value: Any, key: str, minimum: int, fail: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise fail(key, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _parameter(key: str, where: str, fail: Any) -> None:
    if key not in PARAMETERS:
        raise fail(where, f"unknown parameter; known: {', '.join(PARAMETERS)}")


def _value(key: str, value: Any, where: str, fail: Any) -> Any:
    kind, lower, inclusive, _ = PARAMETERS[key]
    if kind == "int":
        number = _integer(value, where, int(lower or 0), fail)
        top = INTEGER_MAXIMA.get(key)
        if top is not None and number > top:
            raise fail(where, f"must be an integer from {int(lower or 0)} to {top}, got {value!r}")
        return number
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(where, f"must be a finite number, got {value!r}")
    if lower is not None and (value < lower or (value == lower and not inclusive)):
        raise fail(where, f"must be {'>=' if inclusive else '>'} {lower:g}, got {value!r}")
    high = REAL_MAXIMA.get(key)
    if high is not None and value > high:
        raise fail(where, f"must be at most {high:g}, got {value!r}")
    return float(value) + 0.0  # -0.0 is 0.0


def _distribution(key: str, dist: Any, where: str, fail: Any) -> Distribution:
    if not isinstance(dist, dict) or len(dist) != 1:
        raise fail(
            where,
            f"must be one of {{ uniform = [a, b] }}, {{ normal = [mean, std] }}, {{ choice = [...] }}; got {dist!r}",
        )
    ((kind, args),) = dist.items()
    if kind not in DISTRIBUTIONS:
        raise fail(where, f"unknown distribution {kind!r}; known: {', '.join(DISTRIBUTIONS)}")
    if not isinstance(args, list) or not args:
        raise fail(f"{where}.{kind}", f"must be a non-empty list, got {args!r}")
    if kind == "choice":
        return Distribution(kind, tuple(_value(key, v, f"{where}.choice", fail) for v in args))
    if PARAMETERS[key][0] == "int":
        raise fail(where, f"{key} is an integer parameter: use choice = [...], not {kind}")
    if len(args) != 2 or not all(
        isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args
    ):
        raise fail(f"{where}.{kind}", f"must be two finite numbers, got {args!r}")
    a, b = float(args[0]), float(args[1])
    if kind == "uniform":
        if not a < b:
            raise fail(f"{where}.uniform", f"needs low < high, got {args!r}")
        if not math.isfinite(b - a):  # NumPy's uniform draws low + (high - low) u
            raise fail(f"{where}.uniform", f"needs a finite high - low, got {args!r}")
        _value(key, a, f"{where}.uniform", fail)
        _value(key, b, f"{where}.uniform", fail)
    elif not b > 0.0:
        raise fail(f"{where}.normal", f"needs a standard deviation > 0, got {args!r}")
    elif PARAMETERS[key][1] is not None:
        raise fail(where, f"{key} is bounded below by {PARAMETERS[key][1]:g}: use uniform or choice, not normal")
    return Distribution(kind, (a, b))


def _check_controllers(spec: CampaignSpec, fail: Any) -> None:
    """Build each controller on each base scenario, once per value of each controller parameter.

    So that options and grid values a controller rejects (an ``R`` of the wrong size for the
    vehicle, a horizon beyond the limit) fail here, before any run, not in every worker.
    """
    from ..factory import make_controller
    from ..scenarios import scenario

    for i, ctrl in enumerate(spec.controllers):
        where = f"controllers[{i}]"
        trials: list[tuple[str, dict[str, Any]]] = [("options", {})]
        for name, values in spec.grid.items():
            if name in CONTROLLER_PARAMETERS and ctrl.takes(name):
                trials += [(f"grid.{name} = {v!r}", {name: v}) for v in values]
        for name, dist in spec.random.items():
            if name in CONTROLLER_PARAMETERS and ctrl.takes(name):
                trials += [(f"random.{name} = {v!r}", {name: v}) for v in dist.args]
        for scenario_name in spec.scenarios:
            sc = scenario(scenario_name)
            for label, extra in trials:
                options = {**sc.controller_options(ctrl.controller), **ctrl.options, **extra}
                if spec.grid.get("dt") is None and ctrl.controller in ("lmpc", "nmpc"):
                    options["dt"] = sc.dt
                if ctrl.backend is not None:
                    options["backend"] = ctrl.backend
                try:
                    built = make_controller(ctrl.controller, sc.model, sc.trajectory, **options)
                except (InvalidArgumentError, UnknownNameError, TypeError, ValueError) as exc:
                    raise fail(
                        f"{where}.options" if label == "options" else label,
                        f"rejected by {ctrl.label} on {scenario_name}: {exc}",
                    ) from None
                close = getattr(built, "close", None)
                if callable(close):
                    close()
