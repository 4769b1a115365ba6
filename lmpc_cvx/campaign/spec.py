"""The campaign spec: what to run, validated before any run starts.

A spec (TOML or JSON, or the same structure as a dict) has five tables::

    [campaign]                      # name (required), seed, samples, steps, save_trajectories
    name = "demo"
    seed = 7
    samples = 3

    [base]                          # scenario = "NAME" or scenarios = ["NAME", ...]
    scenario = "paper-case1-disturbed"

    [[controllers]]                 # one per controller: controller, backend, label, options
    controller = "lmpc"
    backend = "daqp"

    [grid]                          # parameter = [values]: the conditions (every combination)
    hydro_error = [0.0, 0.3]

    [random]                        # parameter = {uniform | normal | choice = [...]}: per sample
    disturbance_magnitude = { uniform = [0.0, 200.0] }

The runs are the scenarios x controllers x grid points x samples. Parameters (in ``grid`` or
``random``, not both) are :data:`PLANT_PARAMETERS` (the plant, the disturbance, the start) and
:data:`CONTROLLER_PARAMETERS` (options of the receding-horizon controllers; the backstepping law
takes ``Kp`` and ``Kd`` only, and runs that differ only in parameters a controller does not take
are one run). Every error names the key and the value.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError, UnknownNameError

SPEC_SCHEMA = "lmpc-cvx/campaign-spec/1"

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
#: the parameters the backstepping laws take
LAW_PARAMETERS = ("Kp", "Kd")
DISTRIBUTIONS = ("uniform", "normal", "choice")
TABLES = {
    "campaign": ("name", "seed", "samples", "steps", "save_trajectories", "description"),
    "base": ("scenario", "scenarios"),
    "controllers": ("controller", "backend", "label", "options"),
}
TOP_LEVEL = ("schema", "campaign", "base", "controllers", "grid", "random")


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


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring for the format).

    Attributes
    ----------
    name : str
        The campaign's name.
    seed : int
        The master seed of the random parameters.
    samples : int
        Monte Carlo samples per condition.
    steps : int or None
        Control steps of every run (``None``: each scenario's own).
    scenarios : tuple of str
        The base scenarios.
    controllers : tuple of ControllerSpec
        The controllers.
    grid : dict
        Parameter -> list of values.
    random : dict
        Parameter -> :class:`Distribution`.
    save_trajectories : bool
        Keep every run's full trajectory (``DIR/trajectories/``).
    description : str
        Free text.
    raw : dict
        The spec as given (normalized), for the campaign directory.
    """

    name: str
    seed: int
    samples: int
    steps: int | None
    scenarios: tuple[str, ...]
    controllers: tuple[ControllerSpec, ...]
    grid: dict[str, list[Any]]
    random: dict[str, Distribution]
    save_trajectories: bool = False
    description: str = ""
    raw: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def digest(self) -> str:
        """str: A hash of the normalized spec; a campaign directory holds runs of one digest."""
        camp = self.raw["campaign"]
        fixed = {k: camp[k] for k in ("seed", "steps", "save_trajectories")}  # samples may grow or shrink
        return _digest({k: v for k, v in self.raw.items() if k != "campaign"} | {"campaign": fixed})

    def with_samples(self, samples: int) -> CampaignSpec:
        """The same campaign with another sample count (``run --samples``).

        Parameters
        ----------
        samples : int
            Monte Carlo samples per condition, ``>= 1``.

        Returns
        -------
        CampaignSpec
            The new spec.
        """
        raw = json.loads(json.dumps(self.raw))
        raw["campaign"]["samples"] = samples
        return parse_spec(raw)

    def runs(self) -> list[RunSpec]:
        """Every run, in a stable order, with duplicates (same key) removed.

        Returns
        -------
        list of RunSpec
            Scenarios x controllers x grid points x samples.
        """
        from .. import __version__

        names = list(self.grid)
        points = [dict(zip(names, values)) for values in itertools.product(*(self.grid[n] for n in names))]
        out: dict[str, RunSpec] = {}
        for scenario_name in self.scenarios:
            fingerprint = scenario_fingerprint(scenario_name)
            for point in points:
                plant_point = {k: v for k, v in point.items() if k in PLANT_PARAMETERS}
                for sample in range(self.samples):
                    draws = self._draws(scenario_name, plant_point, sample)
                    for ctrl in self.controllers:
                        params = {k: v for k, v in {**point, **draws}.items() if ctrl.takes(k)}
                        grid_part = {k: v for k, v in point.items() if ctrl.takes(k)}
                        identity = {
                            "scenario": scenario_name,
                            "controller": ctrl.controller,
                            "backend": ctrl.backend,
                            "label": ctrl.label,
                            "options": ctrl.options,
                            "grid": grid_part,
                            "random": sorted(k for k in self.random if ctrl.takes(k)),
                            "sample": sample,
                            "seed": self.seed,
                            "steps": self.steps,
                            "params": params,
                            "scenario_fingerprint": fingerprint,
                            "version": __version__,
                        }
                        key = _digest(identity)[:16]
                        out.setdefault(key, RunSpec(key, identity, params, self.save_trajectories))
        return list(out.values())

    def _draws(self, scenario_name: str, plant_point: dict[str, Any], sample: int) -> dict[str, Any]:
        """The random parameters of one sample: the same for every controller (paired comparison)."""
        if not self.random:
            return {}
        out = {}
        for name, dist in sorted(self.random.items()):  # one stream per parameter: adding one changes no other
            key = _digest({"scenario": scenario_name, "grid": plant_point, "sample": sample, "parameter": name})
            words = tuple(int(key[i : i + 8], 16) for i in range(0, 32, 8))
            out[name] = dist.draw(np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=words)))
        return out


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


# --- parsing ---------------------------------------------------------------------------------------
def load_spec(path: str | os.PathLike[str]) -> CampaignSpec:
    """Read and validate a spec file (``.toml`` or ``.json``).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    CampaignSpec
        The validated spec.

    Raises
    ------
    CampaignSpecError
        If the file cannot be read or parsed, or the spec is invalid.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise CampaignSpecError(f"cannot read the campaign spec {str(p)!r}: {exc.strerror or exc}") from None
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CampaignSpecError(f"{p}: not valid JSON: {exc}") from None
    else:
        import importlib
        import sys

        tomllib: Any = importlib.import_module("tomllib" if sys.version_info >= (3, 11) else "tomli")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise CampaignSpecError(f"{p}: not valid TOML: {exc}") from None
    return parse_spec(data, source=str(p))


def parse_spec(data: Any, source: str = "spec") -> CampaignSpec:
    """Validate a spec given as a dict (the structure of the TOML file).

    Parameters
    ----------
    data : dict
        The spec.
    source : str
        Where it came from, for the messages.

    Returns
    -------
    CampaignSpec
        The validated spec.

    Raises
    ------
    CampaignSpecError
        For an unknown key, a wrong type, an empty grid, a bad distribution, a non-positive
        sample count, an unknown scenario, controller or backend; the message names the key.
    """
    from ..factory import controller_names
    from ..scenarios import scenario_names

    def fail(key: str, message: str) -> CampaignSpecError:
        return CampaignSpecError(f"{source}: {key}: {message}")

    if not isinstance(data, dict):
        raise CampaignSpecError(f"{source}: a campaign spec is a table of tables, got {type(data).__name__}")
    _known(data, TOP_LEVEL, "", fail)
    if data.get("schema", SPEC_SCHEMA) != SPEC_SCHEMA:
        raise fail("schema", f"must be {SPEC_SCHEMA!r} (or left out), got {data['schema']!r}")
    camp = _table(data, "campaign", fail, required=True)
    _known(camp, TABLES["campaign"], "campaign.", fail)
    name = camp.get("name")
    if not isinstance(name, str) or not name.strip():
        raise fail("campaign.name", f"must be a non-empty string, got {name!r}")
    seed = _integer(camp.get("seed", 0), "campaign.seed", 0, fail)
    samples = _integer(camp.get("samples", 1), "campaign.samples", 1, fail)
    steps = None if camp.get("steps") is None else _integer(camp["steps"], "campaign.steps", 1, fail)
    if steps is not None and "steps" in data.get("grid", {}) | data.get("random", {}):
        raise fail("campaign.steps", "is also a [grid] or [random] parameter; give it in one place")
    save = camp.get("save_trajectories", False)
    if not isinstance(save, bool):
        raise fail("campaign.save_trajectories", f"must be true or false, got {save!r}")
    description = camp.get("description", "")
    if not isinstance(description, str):
        raise fail("campaign.description", f"must be a string, got {description!r}")

    base = _table(data, "base", fail, required=True)
    _known(base, TABLES["base"], "base.", fail)
    if ("scenario" in base) == ("scenarios" in base):
        raise fail("base", "give exactly one of scenario = NAME or scenarios = [NAMES]")
    names = [base["scenario"]] if "scenario" in base else base["scenarios"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise fail("base.scenarios", f"must be a non-empty list of scenario names, got {names!r}")
    for n in names:
        if n not in scenario_names():
            raise fail("base.scenario", f"unknown scenario {n!r}; known: {', '.join(scenario_names())}")

    entries = data.get("controllers")
    if not isinstance(entries, list) or not entries:
        raise fail("controllers", "must be a non-empty array of tables ([[controllers]])")
    controllers = [_controller(entry, i, fail, controller_names()) for i, entry in enumerate(entries)]
    labels = [c.label for c in controllers]
    if len(set(labels)) != len(labels):
        raise fail("controllers", f"labels must be unique (set label = ...), got {labels}")

    grid: dict[str, list[Any]] = {}
    for key, values in _table(data, "grid", fail).items():
        where = f"grid.{key}"
        _parameter(key, where, fail)
        if not isinstance(values, list) or not values:
            raise fail(where, f"must be a non-empty list of values, got {values!r}")
        grid[key] = [_value(key, v, where, fail) for v in values]
        if len({json.dumps(v) for v in grid[key]}) != len(values):
            raise fail(where, f"has repeated values {values!r}")
    random: dict[str, Distribution] = {}
    for key, dist in _table(data, "random", fail).items():
        where = f"random.{key}"
        _parameter(key, where, fail)
        if key in grid:
            raise fail(where, "is also in [grid]; a parameter is either a grid or a random one")
        random[key] = _distribution(key, dist, where, fail)

    raw = {
        "schema": SPEC_SCHEMA,
        "campaign": {
            "name": name,
            "seed": seed,
            "samples": samples,
            "steps": steps,
            "save_trajectories": save,
            "description": description,
        },
        "base": {"scenarios": list(names)},
        "controllers": [
            {"controller": c.controller, "backend": c.backend, "label": c.label, "options": c.options}
            for c in controllers
        ],
        "grid": grid,
        "random": {k: {d.kind: list(d.args)} for k, d in random.items()},
    }
    spec = CampaignSpec(
        name, seed, samples, steps, tuple(names), tuple(controllers), grid, random, save, description, raw
    )
    _check_controllers(spec, fail)
    return spec


def _known(table: dict[str, Any], valid: tuple[str, ...], prefix: str, fail: Any) -> None:
    for key in table:
        if key not in valid:
            raise fail(f"{prefix}{key}", f"unknown key; valid keys: {', '.join(valid)}")


def _table(data: dict[str, Any], key: str, fail: Any, required: bool = False) -> dict[str, Any]:
    if key not in data:
        if required:
            raise fail(key, f"missing table [{key}]")
        return {}
    value = data[key]
    if not isinstance(value, dict):
        raise fail(key, f"must be a table, got {value!r:.80}")
    return value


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
        return _integer(value, where, int(lower or 0), fail)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(where, f"must be a finite number, got {value!r}")
    if lower is not None and (value < lower or (value == lower and not inclusive)):
        raise fail(where, f"must be {'>=' if inclusive else '>'} {lower:g}, got {value!r}")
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
        _value(key, a, f"{where}.uniform", fail)
        _value(key, b, f"{where}.uniform", fail)
    elif not b > 0.0:
        raise fail(f"{where}.normal", f"needs a standard deviation > 0, got {args!r}")
    elif PARAMETERS[key][1] is not None:
        raise fail(where, f"{key} is bounded below by {PARAMETERS[key][1]:g}: use uniform or choice, not normal")
    return Distribution(kind, (a, b))


def _controller(entry: Any, i: int, fail: Any, known: list[str]) -> ControllerSpec:
    where = f"controllers[{i}]"
    if not isinstance(entry, dict):
        raise fail(where, f"must be a table, got {entry!r:.80}")
    _known(entry, TABLES["controllers"], f"{where}.", fail)
    name = entry.get("controller")
    if name not in known:
        raise fail(f"{where}.controller", f"unknown controller {name!r}; known: {', '.join(known)}")
    backend = entry.get("backend")
    if backend is not None:
        if name != "lmpc":
            raise fail(f"{where}.backend", f"only the lmpc takes a QP backend, not {name!r}")
        _check_backend(backend, f"{where}.backend", fail)
    elif name == "lmpc":
        import solvers

        backend = solvers.available_backends()[0]
    options = entry.get("options", {})
    if not isinstance(options, dict):
        raise fail(f"{where}.options", f"must be a table, got {options!r:.80}")
    for key in options:
        if key in ("backend", "settings"):
            raise fail(f"{where}.options.{key}", "is not an option here (give backend = ... in the controller's table)")
        if key in PARAMETERS:
            raise fail(
                f"{where}.options.{key}",
                f"is a campaign parameter: vary it in [grid] or [random] (or give it once as grid.{key} = [value])",
            )
    try:
        plain = json.loads(json.dumps(options, allow_nan=False))
    except (TypeError, ValueError):
        plain = None
    if plain != options:
        raise fail(
            f"{where}.options",
            f"must hold plain TOML/JSON values (numbers, strings, booleans, lists, tables), got {options!r:.120}",
        )
    label = entry.get("label", f"{name} [{backend}]" if backend else name)
    if not isinstance(label, str) or not label:
        raise fail(f"{where}.label", f"must be a non-empty string, got {label!r}")
    return ControllerSpec(name, backend, label, dict(options))


def _check_backend(backend: Any, where: str, fail: Any) -> None:
    import solvers

    if not isinstance(backend, str):
        raise fail(where, f"must be a backend name, got {backend!r}")
    try:
        solvers.get_backend(backend)
    except Exception as exc:
        raise fail(where, str(exc)) from None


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
