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

The runs are the scenarios x controllers x grid points x samples. Parameters (in ``grid``
or ``random``, not both) are :data:`~lmpc_cvx.campaign.design.PLANT_PARAMETERS` (the plant,
the disturbance, the start) and :data:`~lmpc_cvx.campaign.design.CONTROLLER_PARAMETERS`
(options of the receding-horizon controllers; the backstepping law takes ``Kp`` and ``Kd``
only, and runs that differ only in parameters a controller does not take
are one run). Every error names the key and the value.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .design import CONTROLLER_PARAMETERS as CONTROLLER_PARAMETERS
from .design import DISTRIBUTIONS as DISTRIBUTIONS
from .design import LAW_PARAMETERS as LAW_PARAMETERS
from .design import (
    PARAMETERS,
    CampaignSpecError,
    ControllerSpec,
    Distribution,
    RunSpec,
    _check_controllers,
    _digest,
    _distribution,
    _integer,
    _parameter,
    _value,
)
from .design import PLANT_PARAMETERS as PLANT_PARAMETERS
from .design import scenario_fingerprint as scenario_fingerprint

SPEC_SCHEMA = "lmpc-cvx/campaign-spec/1"

#: the most runs a campaign may have: its run list is made and held first (about 1 kB and 0.4 ms a run)
MAX_RUNS = 100_000
TABLES = {
    "campaign": ("name", "seed", "samples", "steps", "save_trajectories", "description"),
    "base": ("scenario", "scenarios"),
    "controllers": ("controller", "backend", "label", "options"),
}
TOP_LEVEL = ("schema", "campaign", "base", "controllers", "grid", "random")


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
        Parameter -> :class:`~lmpc_cvx.campaign.design.Distribution`.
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
    if p.exists() and not p.is_file():  # a FIFO or a device would block or never end
        raise CampaignSpecError(f"cannot read the campaign spec {str(p)!r}: not a regular file")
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
    camp = _campaign(data, fail)
    names = _scenarios(data, fail, scenario_names())
    controllers = _controllers(data, fail, controller_names())
    grid = _grid(data, fail)
    random = _random(data, grid, fail)
    runs = len(names) * len(controllers) * camp["samples"] * math.prod(len(v) for v in grid.values())
    if runs > MAX_RUNS:
        raise fail(
            "campaign.samples" if camp["samples"] > 1 else "grid",
            f"the campaign would have {runs:,} runs (scenarios x controllers x grid points x samples), more "
            f"than MAX_RUNS = {MAX_RUNS:,}: split it into campaigns of fewer runs",
        )
    raw = {
        "schema": SPEC_SCHEMA,
        "campaign": camp,
        "base": {"scenarios": list(names)},
        "controllers": [
            {"controller": c.controller, "backend": c.backend, "label": c.label, "options": c.options}
            for c in controllers
        ],
        "grid": grid,
        "random": {k: {d.kind: list(d.args)} for k, d in random.items()},
    }
    spec = CampaignSpec(
        camp["name"],
        camp["seed"],
        camp["samples"],
        camp["steps"],
        tuple(names),
        tuple(controllers),
        grid,
        random,
        camp["save_trajectories"],
        camp["description"],
        raw,
    )
    _check_controllers(spec, fail)
    return spec


def _campaign(data: dict[str, Any], fail: Any) -> dict[str, Any]:
    """The ``[campaign]`` table, checked, with its defaults: the normalized table of the spec."""
    camp = _table(data, "campaign", fail, required=True)
    _known(camp, TABLES["campaign"], "campaign.", fail)
    name = camp.get("name")
    if not isinstance(name, str) or not name.strip():
        raise fail("campaign.name", f"must be a non-empty string, got {name!r}")
    seed = _integer(camp.get("seed", 0), "campaign.seed", 0, fail)
    samples = _integer(camp.get("samples", 1), "campaign.samples", 1, fail)
    steps = None if camp.get("steps") is None else _value("steps", camp["steps"], "campaign.steps", fail)
    if steps is not None and "steps" in data.get("grid", {}) | data.get("random", {}):
        raise fail("campaign.steps", "is also a [grid] or [random] parameter; give it in one place")
    save = camp.get("save_trajectories", False)
    if not isinstance(save, bool):
        raise fail("campaign.save_trajectories", f"must be true or false, got {save!r}")
    description = camp.get("description", "")
    if not isinstance(description, str):
        raise fail("campaign.description", f"must be a string, got {description!r}")
    return {
        "name": name,
        "seed": seed,
        "samples": samples,
        "steps": steps,
        "save_trajectories": save,
        "description": description,
    }


def _scenarios(data: dict[str, Any], fail: Any, known: list[str]) -> list[str]:
    """The base scenarios of ``[base]`` (``scenario = NAME`` or ``scenarios = [NAMES]``), each a known one."""
    base = _table(data, "base", fail, required=True)
    _known(base, TABLES["base"], "base.", fail)
    if ("scenario" in base) == ("scenarios" in base):
        raise fail("base", "give exactly one of scenario = NAME or scenarios = [NAMES]")
    names = [base["scenario"]] if "scenario" in base else base["scenarios"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise fail("base.scenarios", f"must be a non-empty list of scenario names, got {names!r}")
    for n in names:
        if n not in known:
            raise fail("base.scenario", f"unknown scenario {n!r}; known: {', '.join(known)}")
    return names


def _controllers(data: dict[str, Any], fail: Any, known: list[str]) -> list[ControllerSpec]:
    """The ``[[controllers]]``, each checked, their labels unique."""
    entries = data.get("controllers")
    if not isinstance(entries, list) or not entries:
        raise fail("controllers", "must be a non-empty array of tables ([[controllers]])")
    controllers = [_controller(entry, i, fail, known) for i, entry in enumerate(entries)]
    labels = [c.label for c in controllers]
    if len(set(labels)) != len(labels):
        raise fail("controllers", f"labels must be unique (set label = ...), got {labels}")
    return controllers


def _grid(data: dict[str, Any], fail: Any) -> dict[str, list[Any]]:
    """The ``[grid]``: each parameter's values, checked and without repetition."""
    grid: dict[str, list[Any]] = {}
    for key, values in _table(data, "grid", fail).items():
        where = f"grid.{key}"
        _parameter(key, where, fail)
        if not isinstance(values, list) or not values:
            raise fail(where, f"must be a non-empty list of values, got {values!r}")
        grid[key] = [_value(key, v, where, fail) for v in values]
        if len({json.dumps(v) for v in grid[key]}) != len(values):
            raise fail(where, f"has repeated values {values!r}")
    return grid


def _random(data: dict[str, Any], grid: dict[str, list[Any]], fail: Any) -> dict[str, Distribution]:
    """The ``[random]``: each parameter's distribution, checked, none of them also in the grid."""
    random: dict[str, Distribution] = {}
    for key, dist in _table(data, "random", fail).items():
        where = f"random.{key}"
        _parameter(key, where, fail)
        if key in grid:
            raise fail(where, "is also in [grid]; a parameter is either a grid or a random one")
        random[key] = _distribution(key, dist, where, fail)
    return random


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
