"""Closed-loop simulation, its result and the result's JSON form.

The plant is integrated with the thrust held over each sampling period, by explicit
Euler (the paper's protocol) or RK4. The tracking error is measured as docs/protocol.md
defines it: the MSE per axis over the steps ``k = 0 .. steps-1``, sampled before the
input of step ``k`` is applied, with the heading error wrapped to ``(-pi, pi]``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validation import (
    FloatArray,
    all_finite,
    as_count,
    as_positive,
    as_vector,
    float_array,
)
from .controller import STATUS_FALLBACK, Controller, StepRecord
from .errors import (
    AssumptionViolationError,
    InvalidArgumentError,
    ResultFileError,
    SimulationError,
    TrajectorySpanError,
    UnknownNameError,
)
from .io import (
    decode_array,
    decode_float,
    decode_value,
    encode_array,
    encode_float,
    encode_value,
    read_json,
    write_json_atomic,
)
from .kernels import dynamics
from .kernels import records as kernel_records
from .model import INTEGRATORS, NU, NX, FalconModel, wrap_angle
from .reference import Trajectory, as_trajectory, augmented_reference
from .vehicles.model import VehicleModel, as_vehicle_model

#: version of the JSON layout written by :meth:`SimulationResult.to_json`
RESULT_SCHEMA = "lmpc-cvx/simulation-result/3"
#: the previous schema (no ``n_thrusters``; the thrust width is read from the rows), still read
RESULT_SCHEMA_V2 = "lmpc-cvx/simulation-result/2"
#: the previous layout, still read: non-finite floats were written as ``null``
RESULT_SCHEMA_V1 = "lmpc-cvx/simulation-result/1"
#: the largest number of steps :func:`simulate` accepts (a run keeps every state and record in memory)
MAX_STEPS = 10_000_000

DisturbanceFunction = Callable[[float, FloatArray], ArrayLike]


class InertialForce:
    """A constant force given in the inertial frame (e.g. a current), seen in the body frame.

    Calling it with ``(t, x)`` returns ``R(psi)^T F``, the generalized body-frame
    force that :func:`simulate` adds to ``B thrust``.

    Parameters
    ----------
    force : ArrayLike
        ``[F_x, F_y, M_z]`` in the inertial frame [N, N, N m].
    """

    def __init__(self, force: ArrayLike) -> None:
        self.force = as_vector("force", force, 3)

    def __call__(self, t: float, x: FloatArray) -> FloatArray:
        c, s = np.cos(x[2]), np.sin(x[2])
        f = self.force
        return np.array([c * f[0] + s * f[1], -s * f[0] + c * f[1], f[2]])

    def __repr__(self) -> str:
        return f"InertialForce({self.force.tolist()})"


def _disturbance_function(disturbance: ArrayLike | DisturbanceFunction | None) -> DisturbanceFunction | None:
    if disturbance is None:
        return None
    if callable(disturbance):
        return disturbance
    constant = as_vector("disturbance", disturbance, 3)
    return lambda t, x: constant


def tracking_mse(t: FloatArray, x: FloatArray, reference: FloatArray) -> dict[str, float]:
    """MSE per axis of ``eta - eta_d`` over the rows given, heading error wrapped.

    Parameters
    ----------
    t : ndarray
        Sample times, shape ``(K,)`` (not used in the mean; kept for the call's symmetry).
    x : ndarray
        States, shape ``(K, 6)``.
    reference : ndarray
        ``[x_d, y_d, psi_d]``, shape ``(K, 3)``.

    Returns
    -------
    dict of str to float
        ``{"x", "y", "psi"}``; NaN for ``K = 0``.
    """
    err = x[:, :3] - reference[:, :3]
    err[:, 2] = wrap_angle(err[:, 2])
    mse = np.mean(err**2, axis=0) if len(err) else np.full(3, np.nan)
    return {"x": float(mse[0]), "y": float(mse[1]), "psi": float(mse[2])}


@dataclass
class SimulationResult:
    """A closed-loop run.

    Attributes
    ----------
    scenario : str or None
        The scenario's name, if the run is one.
    controller : str
        The controller's name.
    backend : str or None
        The controller's QP or NLP backend.
    dt : float
        Sampling period [s].
    integrator : str
        The plant's integrator.
    t : ndarray
        Sample times, shape ``(steps + 1,)``.
    x : ndarray
        States at those times, shape ``(steps + 1, 6)``.
    thrust : ndarray
        Applied thrusts, shape ``(steps, 4)``; row ``k`` is held over ``[t_k, t_k+1)``.
    reference : ndarray
        ``[x_d, y_d, psi_d]`` at each time, shape ``(steps + 1, 3)``. In the partial result
        of a run stopped because the trajectory could not be evaluated at ``t_steps``,
        the last row is NaN.
    records : list of StepRecord
        The controller's record of each step.
    mse : dict of str to float
        ``{"x", "y", "psi"}``: tracking MSE over steps ``0 .. steps-1`` (docs/protocol.md).
    max_abs_thrust : float
        Largest ``|thrust_i|`` applied.
    meta : dict
        Free-form data of the caller's (JSON-serializable).
    """

    scenario: str | None
    controller: str
    backend: str | None
    dt: float
    integrator: str
    t: FloatArray
    x: FloatArray
    thrust: FloatArray
    reference: FloatArray
    records: list[StepRecord]
    mse: dict[str, float]
    max_abs_thrust: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of control steps taken."""
        return len(self.thrust)

    @property
    def fallbacks(self) -> dict[str, int]:
        """Number of fallback steps by reason."""
        out: dict[str, int] = {}
        for r in self.records:
            if r.status == STATUS_FALLBACK:
                key = r.fallback_reason or "unknown"
                out[key] = out.get(key, 0) + 1
        return out

    def step_times(self) -> FloatArray:
        """Controller wall time of each step [s]."""
        return np.array([r.time_s for r in self.records])

    # --- JSON ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON object of schema :data:`RESULT_SCHEMA` (``lmpc-cvx/simulation-result/3``).

        Keys: ``schema``, ``scenario``, ``controller``, ``backend`` (strings or ``null``),
        ``dt``, ``integrator``, ``n_thrusters`` (the thrust columns, also for a run of no
        step), the arrays ``t``, ``x``, ``thrust``, ``reference`` (lists, of
        rows for the matrices), ``mse`` (``x``, ``y``, ``psi``), ``max_abs_thrust``,
        ``fallbacks`` (count by reason, derived from the records and not read back),
        ``steps`` (one :meth:`StepRecord.to_dict` object per step) and ``meta``.

        Every float that the schema expects is a JSON number when finite and one of the
        strings ``"NaN"``, ``"Infinity"``, ``"-Infinity"`` otherwise; in the free-form
        dictionaries ``meta`` and a step's ``info`` a non-finite float is
        ``{"$float": "NaN"}`` (``"Infinity"``, ``"-Infinity"``), so that a string stays a
        string (see :mod:`lmpc_cvx.io`). The round trip through :meth:`from_dict` is exact.

        Returns
        -------
        dict
            JSON-ready data; :func:`json.dumps` with ``allow_nan=False`` accepts it.
        """
        return {
            "schema": RESULT_SCHEMA,
            "scenario": self.scenario,
            "controller": self.controller,
            "backend": self.backend,
            "dt": encode_float(self.dt),
            "integrator": self.integrator,
            "n_thrusters": int(self.thrust.shape[1]) if self.thrust.ndim == 2 else NU,
            "t": encode_array(self.t),
            "x": encode_array(self.x),
            "thrust": encode_array(self.thrust),
            "reference": encode_array(self.reference),
            "mse": {str(k): encode_float(v) for k, v in self.mse.items()},
            "max_abs_thrust": encode_float(self.max_abs_thrust),
            "fallbacks": self.fallbacks,
            "steps": [r.to_dict() for r in self.records],
            "meta": encode_value(dict(self.meta)),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimulationResult:
        """Inverse of :meth:`to_dict`; every key is checked.

        Documents of the previous schemas are read too: ``lmpc-cvx/simulation-result/2`` (the
        thrust width is that of the rows, 4 for a run of no step) and ``/1`` (its ``null``
        where a float is expected is read as NaN).

        Parameters
        ----------
        data : dict
            The JSON object.

        Returns
        -------
        SimulationResult
            The run.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            If ``data`` is not a simulation result of a known schema, misses a key, has an
            unknown key, a value of the wrong type or arrays of inconsistent lengths; the
            message names the key (``steps[3].solver.objective``).
        """
        if not isinstance(data, dict):
            raise ResultFileError(f"expected a JSON object (a simulation result), got {type(data).__name__}")
        if "schema" not in data:
            raise ResultFileError(f"not a simulation result: no 'schema' key (expected {RESULT_SCHEMA!r})")
        schema = data["schema"]
        if schema not in (RESULT_SCHEMA, RESULT_SCHEMA_V2, RESULT_SCHEMA_V1):
            raise ResultFileError(
                f"unsupported schema {schema!r}: this version reads {RESULT_SCHEMA!r}, {RESULT_SCHEMA_V2!r} "
                f"and {RESULT_SCHEMA_V1!r}",
                "schema",
            )
        legacy = schema == RESULT_SCHEMA_V1
        unknown = set(data) - _RESULT_KEYS
        if unknown:
            raise ResultFileError(f"unknown keys {sorted(unknown)}")

        def need(key: str) -> Any:
            if key not in data:
                raise ResultFileError("missing key", key)
            return data[key]

        def text(key: str, optional: bool) -> Any:
            value = need(key)
            if isinstance(value, str) or (optional and value is None):
                return value
            raise ResultFileError(f"expected a string{' or null' if optional else ''}, got {value!r:.60}", key)

        def number(value: Any, where: str) -> float:
            return decode_float(value, where, null_is_nan=legacy)

        t = decode_array(need("t"), "t", null_is_nan=legacy)
        x = decode_array(need("x"), "x", width=NX, null_is_nan=legacy)
        if schema == RESULT_SCHEMA:
            width = need("n_thrusters")
            if isinstance(width, bool) or not isinstance(width, int) or width < 3:
                raise ResultFileError(f"expected an integer >= 3, got {width!r:.60}", "n_thrusters")
        elif "n_thrusters" in data:
            raise ResultFileError(f"unknown keys ['n_thrusters'] in a {schema} document")
        else:
            width = _thrust_width(need("thrust"))
        thrust = decode_array(need("thrust"), "thrust", width=width, null_is_nan=legacy)
        reference = decode_array(need("reference"), "reference", width=3, null_is_nan=legacy)
        steps = need("steps")
        if not isinstance(steps, list):
            raise ResultFileError(f"expected a list of step records, got {steps!r:.60}", "steps")
        records = []
        for i, item in enumerate(steps):
            try:
                records.append(StepRecord.from_dict(item, null_is_nan=legacy))
            except ResultFileError as exc:
                raise exc.located(f"steps[{i}]") from None
        n = len(thrust)
        for key, length in (("t", len(t)), ("x", len(x)), ("reference", len(reference)), ("steps", len(records) + 1)):
            if length != n + 1:
                what = f"{length - 1} records" if key == "steps" else f"{length} rows"
                raise ResultFileError(f"has {what} for {n} thrusts (expected {n if key == 'steps' else n + 1})", key)
        mse = need("mse")
        if not isinstance(mse, dict):
            raise ResultFileError(f"expected an object, got {mse!r:.60}", "mse")
        for axis in ("x", "y", "psi"):
            if axis not in mse:
                raise ResultFileError("missing key", f"mse.{axis}")
        extra = sorted(set(mse) - {"x", "y", "psi"})
        if extra:
            raise ResultFileError(f"unknown keys {extra}", "mse")
        meta = data.get("meta", {})
        if not isinstance(meta, dict):
            raise ResultFileError(f"expected an object, got {meta!r:.60}", "meta")
        dt = number(need("dt"), "dt")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ResultFileError(f"expected a finite number > 0, got {dt!r}", "dt")
        integrator = text("integrator", False)
        if integrator not in INTEGRATORS:
            raise ResultFileError(f"expected one of {INTEGRATORS}, got {integrator!r}", "integrator")
        result = cls(
            scenario=text("scenario", True),
            controller=text("controller", False),
            backend=text("backend", True),
            dt=dt,
            integrator=integrator,
            t=t,
            x=x,
            thrust=thrust,
            reference=reference,
            records=records,
            mse={str(k): number(v, f"mse.{k}") for k, v in mse.items()},
            max_abs_thrust=number(need("max_abs_thrust"), "max_abs_thrust"),
            meta=decode_value(meta, "meta"),
        )
        # the fallback counts are derived from the records; a file whose counts disagree is corrupt
        if "fallbacks" in data and data["fallbacks"] != result.fallbacks:
            raise ResultFileError(
                f"does not match the step records: {data['fallbacks']!r:.80} recorded, {result.fallbacks!r} counted",
                "fallbacks",
            )
        return result

    def to_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` atomically (see :func:`lmpc_cvx.io.write_atomic`).

        Parameters
        ----------
        path : str or os.PathLike
            The file; a symbolic link is followed.

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        lmpc_cvx.errors.OutputFileError
            If the file cannot be written; a previous file is left intact.
        """
        return write_json_atomic(path, self.to_dict())

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Load a result written by :meth:`to_json`.

        Parameters
        ----------
        path : str or os.PathLike
            The file.

        Returns
        -------
        SimulationResult
            The run, every float as it was written.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            If the file cannot be read, is not JSON or not a valid simulation result; the
            message names the file and what is wrong.
        """
        data = read_json(path)
        try:
            return cls.from_dict(data)
        except ResultFileError as exc:
            raise exc.located(path=os.fspath(path)) from None


_RESULT_KEYS = {
    "schema",
    "n_thrusters",
    "scenario",
    "controller",
    "backend",
    "dt",
    "integrator",
    "t",
    "x",
    "thrust",
    "reference",
    "mse",
    "max_abs_thrust",
    "fallbacks",
    "steps",
    "meta",
}


def _thrust_width(rows: Any) -> int:
    """The number of thrust columns of a result file: the first row's length (4 when empty)."""
    if isinstance(rows, list) and rows and isinstance(rows[0], list) and len(rows[0]) >= 3:
        return len(rows[0])
    return NU


def _reference_grid(plant: FalconModel | VehicleModel, trajectory: Trajectory, t: FloatArray) -> FloatArray | None:
    """``eta_d`` at every time in one vectorized evaluation, or ``None`` if that fails anywhere."""
    try:
        with np.errstate(all="ignore"):
            eta = np.asarray(augmented_reference(plant, trajectory, t).eta, dtype=float)
    except Exception:  # evaluated step by step instead, which locates the failure
        return None
    if eta.shape != (len(t), 3) or not all_finite(eta):
        return None
    return eta


def _reference_at(plant: FalconModel | VehicleModel, trajectory: Trajectory, t: float) -> FloatArray:
    """``eta_d(t)``, checked: shape ``(3,)`` and finite."""
    with np.errstate(all="ignore"):
        eta = np.asarray(augmented_reference(plant, trajectory, t).eta, dtype=float)
    if eta.shape != (3,):
        raise InvalidArgumentError(f"the reference eta_d(t) has shape {eta.shape}, expected (3,)")
    if not all_finite(eta):
        raise InvalidArgumentError(f"the reference eta_d(t) is not finite: {eta}")
    return eta


def simulate(
    plant: FalconModel | VehicleModel,
    controller: Controller,
    trajectory: Trajectory,
    x0: ArrayLike,
    steps: int,
    dt: float = 0.1,
    disturbance: ArrayLike | DisturbanceFunction | None = None,
    integrator: str = "euler",
    *,
    scenario: str | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> SimulationResult:
    """Run ``controller`` in closed loop with ``plant`` for ``steps`` sampling periods.

    Parameters
    ----------
    plant : FalconModel or VehicleModel
        The simulated vehicle, any vehicle (may differ from the controller's model, but it
        must have as many thrusters).
    controller : Controller
        Anything implementing :class:`~lmpc_cvx.controller.Controller`.
    trajectory : Trajectory
        The reference, used for the recorded ``[x_d, y_d, psi_d]`` and the MSE.
    x0 : ArrayLike
        Initial state, shape ``(6,)``.
    steps : int
        Number of control steps, from 1 to :data:`MAX_STEPS`.
    dt : float
        Sampling period [s].
    disturbance : ArrayLike or callable or None
        Generalized body-frame force added to ``B thrust``: a constant ``(3,)`` vector or a
        callable ``(t, x) -> (3,)`` (use :class:`InertialForce` for an inertial-frame force).
    integrator : str
        ``"euler"`` (docs/protocol.md) or ``"rk4"`` for the plant, input held over each step.
    scenario : str or None
        The scenario's name, recorded in the result.
    progress : callable or None
        Optional wrapper of the step iterator (e.g. ``tqdm.tqdm``) to show progress.

    Returns
    -------
    SimulationResult
        The run.

    Raises
    ------
    InvalidArgumentError
        If an argument is invalid (``trajectory`` not a :class:`Trajectory`, ``steps`` out
        of range or too large for the memory, ...), or the trajectory is not defined over
        ``[0, steps dt + controller.lookahead]``.
    AssumptionViolationError
        If the reference speed vanishes somewhere on that span (Assumption 1, checked
        before the first step by :meth:`Trajectory.check_speed`).
    SimulationError
        If the run cannot continue: the controller raises or returns an invalid thrust or
        record, the trajectory cannot be evaluated (raises, non-finite, wrong shape), the
        disturbance raises or returns something other than 3 finite numbers, or the plant
        state turns non-finite. ``exc.result`` holds the steps done before it and the
        original exception, if any, is chained as ``exc.__cause__``.
    """
    plant = as_vehicle_model("plant", plant)
    if not isinstance(controller, Controller):
        raise InvalidArgumentError(f"controller must implement lmpc_cvx.Controller, got {type(controller).__name__}")
    n_thrusters = int(plant.n_thrusters)
    own = getattr(getattr(controller, "model", None), "n_thrusters", n_thrusters)
    if own != n_thrusters:
        raise InvalidArgumentError(
            f"controller {controller.name!r} commands {own} thrusters but the plant {plant!r} has {n_thrusters}"
        )
    trajectory = as_trajectory("trajectory", trajectory)
    x = as_vector("x0", x0, NX)
    steps = as_count("steps", steps, minimum=1)
    if steps > MAX_STEPS:
        raise InvalidArgumentError(f"steps must be an integer from 1 to {MAX_STEPS}, got {steps}")
    dt = as_positive("dt", dt)
    if integrator not in INTEGRATORS:
        raise UnknownNameError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    dist = _disturbance_function(disturbance)
    # Assumption 1 over the whole span the run will use, the controller's look-ahead included:
    # a stop between two sampling times is invisible to the check at each evaluation time.
    # A trajectory that cannot be evaluated is left to the step loop, which keeps the steps
    # before the failure.
    try:
        trajectory.check_speed(0.0, steps * dt + float(controller.lookahead))
    except (AssumptionViolationError, TrajectorySpanError):
        raise
    except Exception:
        pass
    try:
        t_grid: FloatArray = np.arange(steps + 1, dtype=float) * dt
        xs = np.empty((steps + 1, NX))
        thrusts = np.empty((steps, n_thrusters))
    except MemoryError as exc:
        raise InvalidArgumentError(f"steps = {steps} is too large: the arrays of the run do not fit in memory") from exc
    controller.reset()

    reference = _reference_grid(plant, trajectory, t_grid)
    lazy = reference is None  # evaluate step by step, so that a failure keeps the steps before it
    if reference is None:
        reference = np.full((steps + 1, 3), np.nan)
    xs[0] = x
    kernel = kernel_records.vehicle(plant)
    no_force = np.zeros(3)
    records: list[StepRecord] = []
    iterator: Iterable[int] = range(steps)
    if progress is not None:
        iterator = progress(iterator)
    failure: str | None = None
    cause: BaseException | None = None
    done = 0

    def reference_failed(t: float, exc: Exception) -> str:
        return f"trajectory {trajectory.name!r} could not be evaluated at t = {t:g} s: {type(exc).__name__}: {exc}"

    for k in iterator:
        t = float(t_grid[k])
        if lazy:
            try:
                reference[k] = _reference_at(plant, trajectory, t)
            except Exception as exc:
                failure, cause = reference_failed(t, exc), exc
                break
        try:
            thrust, record = controller.control(t, xs[k].copy())
            thrust = float_array(thrust)
        except Exception as exc:  # keep the steps done so far with the error
            failure = f"controller {controller.name!r} raised at t = {t:g} s: {type(exc).__name__}: {exc}"
            cause = exc
            break
        if thrust.shape != (n_thrusters,) or not all_finite(thrust):
            failure = f"controller {controller.name!r} returned an invalid thrust {thrust!r} at t = {t:g} s"
            break
        if not isinstance(record, StepRecord):
            failure = (
                f"controller {controller.name!r} returned a {type(record).__name__} instead of a StepRecord "
                f"at t = {t:g} s"
            )
            break
        d = None
        if dist is not None:
            try:
                d = as_vector("disturbance(t, x)", dist(t, xs[k].copy()), 3)
            except Exception as exc:
                failure = f"the disturbance failed at t = {t:g} s: {type(exc).__name__}: {exc}"
                cause = exc
                break
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging plant is reported below
                if kernel is not None:  # the compiled step of the same model
                    x_next = dynamics.step(kernel, xs[k], thrust, no_force if d is None else d, dt, integrator == "rk4")
                else:
                    x_next = plant.step(xs[k], thrust, dt, disturbance=d, integrator=integrator)
        except Exception as exc:
            failure = f"the plant step failed at t = {t:g} s: {type(exc).__name__}: {exc}"
            cause = exc
            break
        thrusts[k] = thrust
        records.append(record)
        done = k + 1
        xs[k + 1] = x_next
        if not all_finite(x_next):
            failure = f"plant state became non-finite at t = {t_grid[k + 1]:g} s: {x_next}"
            break
    n = done if failure is None or all_finite(xs[done]) else done - 1
    n = max(n, 0)
    if lazy and failure is None:
        t = float(t_grid[n])
        try:
            reference[n] = _reference_at(plant, trajectory, t)
        except Exception as exc:
            failure, cause = reference_failed(t, exc), exc
    result = _assemble(scenario, controller, dt, integrator, t_grid, xs, thrusts, reference, records, n)
    if failure is not None:
        raise SimulationError(failure, result) from cause
    return result


def _assemble(
    scenario: str | None,
    controller: Controller,
    dt: float,
    integrator: str,
    t_grid: FloatArray,
    xs: FloatArray,
    thrusts: FloatArray,
    reference: FloatArray,
    records: list[StepRecord],
    n: int,
) -> SimulationResult:
    """The result of the first ``n`` steps (arrays copied when the run stopped early)."""
    full = n == len(thrusts)

    def head(a: FloatArray, rows: int) -> FloatArray:
        return a if full else a[:rows].copy()

    t, x, ref = head(t_grid, n + 1), head(xs, n + 1), head(reference, n + 1)
    thrust = head(thrusts, n)
    return SimulationResult(
        scenario=scenario,
        controller=controller.name,
        backend=controller.backend,
        dt=dt,
        integrator=integrator,
        t=t,
        x=x,
        thrust=thrust,
        reference=ref,
        records=records[:n],
        mse=tracking_mse(t[:n], x[:n], ref[:n]),
        max_abs_thrust=float(np.max(np.abs(thrust))) if n else 0.0,
    )
