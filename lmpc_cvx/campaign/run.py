"""One campaign run, executed where it is scheduled (a local process or a Dask worker).

:func:`execute` takes a :class:`~lmpc_cvx.campaign.spec.RunSpec` (plain data), builds the
scenario with the run's parameters, the controller (inside the worker: CasADi objects do not
pickle), simulates, and returns the run's record: a JSON-ready dict with its metrics. It never
raises for a failing run: the error is recorded and the campaign goes on.
"""

from __future__ import annotations

import dataclasses
import math
import time
import traceback
from typing import Any

import numpy as np

RUN_SCHEMA = "lmpc-cvx/campaign-run/1"

#: the metric columns every run record has (NaN when a run failed before producing them)
METRICS = (
    "mse_x",
    "mse_y",
    "mse_psi",
    "fallbacks",
    "steps_done",
    "max_box_excess",
    "max_contraction_margin",
    "violations",
    "step_time_median_s",
    "step_time_p95_s",
    "step_time_max_s",
)


def build(run: Any) -> tuple[Any, Any, dict[str, Any]]:
    """The scenario and the controller of a run, with its parameters applied.

    Parameters
    ----------
    run : RunSpec
        The run.

    Returns
    -------
    scenario : Scenario
        The base scenario with the plant parameters (hydrodynamic error, disturbance, start, dt,
        steps) of the run.
    controller : Controller
        The controller, built on the scenario's nominal model.
    options : dict
        The options the controller was built with.
    """
    from ..factory import make_controller
    from ..scenarios import scenario

    ident, p = run.identity, run.params
    sc = scenario(ident["scenario"])
    changes: dict[str, Any] = {}
    if "hydro_error" in p:
        changes["plant"] = sc.plant.with_hydro_error(p["hydro_error"])
    if "disturbance_magnitude" in p or "disturbance_direction" in p:
        d0 = np.zeros(3) if sc.disturbance is None else np.asarray(sc.disturbance, dtype=float)
        magnitude = p.get("disturbance_magnitude", float(np.hypot(d0[0], d0[1])))
        direction = p.get("disturbance_direction", float(np.arctan2(d0[1], d0[0])))
        changes["disturbance"] = np.array([magnitude * math.cos(direction), magnitude * math.sin(direction), 0.0])
    offsets = [p.get("offset_x", 0.0), p.get("offset_y", 0.0), p.get("offset_psi", 0.0)]
    if any(offsets):
        changes["x0"] = np.asarray(sc.x0, dtype=float) + np.array(offsets + [0.0, 0.0, 0.0])
    if "dt" in p:
        changes["dt"] = p["dt"]
    steps = p.get("steps", ident.get("steps"))
    if steps is not None:
        changes["steps"] = int(steps)
    sc = dataclasses.replace(sc, **changes)

    name = ident["controller"]
    options = dict(sc.controller_options(name))
    options.update(ident.get("options") or {})
    if ident.get("backend") is not None:
        options["backend"] = ident["backend"]
    receding = name in ("lmpc", "nmpc")
    for key in ("horizon", "Kp", "Kd", "R", "Q", "P"):
        if key in p and (receding or key in ("Kp", "Kd")):
            options[key] = p[key]
    if receding:
        options["dt"] = sc.dt
    controller = make_controller(name, sc.model, sc.trajectory, **options)
    return sc, controller, options


def execute(run: Any) -> dict[str, Any]:
    """Run one closed loop and return its record (never raises for a failing run).

    Parameters
    ----------
    run : RunSpec
        The run.

    Returns
    -------
    dict
        The record of schema :data:`RUN_SCHEMA`: ``run_key``, ``identity``, ``params``,
        ``status`` (``"ok"`` or ``"failed"``), ``error``, ``metrics`` (:data:`METRICS`),
        ``wall_s`` and, when the run keeps it, ``trajectory`` (a
        :meth:`~lmpc_cvx.SimulationResult.to_dict`).
    """
    from ..errors import SimulationError
    from ..sim import simulate

    tic = time.perf_counter()
    record: dict[str, Any] = {
        "schema": RUN_SCHEMA,
        "run_key": run.key,
        "identity": run.identity,
        "params": run.params,
        "status": "ok",
        "error": None,
        "metrics": dict.fromkeys(METRICS, math.nan),
    }
    result: Any = None
    controller: Any = None
    try:
        sc, controller, _ = build(run)
        try:
            with np.errstate(all="ignore"):  # a diverging run is recorded as failed, not warned about
                result = simulate(
                    sc.plant,
                    controller,
                    sc.trajectory,
                    sc.x0,
                    sc.steps,
                    dt=sc.dt,
                    disturbance=sc.disturbance,
                    integrator=sc.integrator,
                    scenario=sc.name,
                )
        except SimulationError as exc:
            result = exc.result
            raise
    except Exception as exc:
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc(limit=8)
    finally:
        close = getattr(controller, "close", None)
        if callable(close):
            close()
    if result is not None:
        try:
            record["metrics"] = metrics(result, sc.plant)
            if run.save_trajectory:
                record["trajectory"] = result.to_dict()
        except Exception as exc:  # a record is always returned: the campaign goes on
            record["status"] = "failed"
            record["error"] = record["error"] or f"{type(exc).__name__} in the metrics: {exc}"
    record["wall_s"] = time.perf_counter() - tic
    return record


def metrics(result: Any, plant: Any) -> dict[str, Any]:
    """The run's metrics: MSE, fallbacks, constraint checks and step times.

    The thrust box and (12e) are checked on the applied thrusts themselves: ``max_box_excess``
    is ``max(u - upper, lower - u)`` over every step and thruster [N] (``<= 0``: inside), and
    ``max_contraction_margin`` the largest recorded normalized (12e) margin (NaN for controllers
    without (12e)); ``violations`` counts the steps outside the box or with (12e) not satisfied.

    Parameters
    ----------
    result : SimulationResult
        The run (possibly partial).
    plant : VehicleModel
        The simulated vehicle (its thrust bounds).

    Returns
    -------
    dict
        :data:`METRICS`.
    """
    thrust = np.asarray(result.thrust, dtype=float)
    n = int(thrust.shape[0])
    if n:
        excess = np.maximum(thrust - plant.thrust_upper, plant.thrust_lower - thrust).max(axis=1)
    else:
        excess = np.zeros(0)
    margins = np.array(
        [
            r.solver.contraction_margin
            if r.solver is not None and r.solver.contraction_margin is not None
            else math.nan
            for r in result.records
        ],
        dtype=float,
    )
    unsatisfied = np.array(
        [r.solver is not None and not r.solver.contraction_satisfied for r in result.records], dtype=bool
    )
    bad = (excess > 0.0) | (unsatisfied if unsatisfied.size == n else np.zeros(n, dtype=bool))
    times = np.array([r.time_s for r in result.records], dtype=float)
    finite = margins[np.isfinite(margins)]
    return {
        "mse_x": float(result.mse["x"]),
        "mse_y": float(result.mse["y"]),
        "mse_psi": float(result.mse["psi"]),
        "fallbacks": int(sum(result.fallbacks.values())),
        "steps_done": n,
        "max_box_excess": float(excess.max()) if n else math.nan,
        "max_contraction_margin": float(finite.max()) if finite.size else math.nan,
        "violations": int(bad.sum()),
        "step_time_median_s": float(np.median(times)) if times.size else math.nan,
        "step_time_p95_s": float(np.percentile(times, 95)) if times.size else math.nan,
        "step_time_max_s": float(times.max()) if times.size else math.nan,
    }
