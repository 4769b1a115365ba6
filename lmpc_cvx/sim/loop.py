"""The closed loop: a controller and a plant, the thrust held over each sampling period.

The plant is integrated with the thrust held over each sampling period, by explicit
Euler (the paper's protocol) or RK4, by the compiled step of its model
(:func:`lmpc_cvx.kernels.dynamics.step`). The tracking error is measured as docs/protocol.md
defines it: the MSE per axis over the steps ``k = 0 .. steps-1``, sampled before the
input of step ``k`` is applied, with the heading error wrapped to ``(-pi, pi]``
(:func:`~lmpc_cvx.sim.result.tracking_mse`). A run that cannot continue keeps the steps
before the failure (:class:`~lmpc_cvx.errors.SimulationError`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    FloatArray,
    all_finite,
    as_count,
    as_dt,
    as_vector,
    float_array,
)
from ..control.base import Controller, StepRecord
from ..errors import (
    AssumptionViolationError,
    InvalidArgumentError,
    SimulationError,
    TrajectorySpanError,
    UnknownNameError,
)
from ..kernels import dynamics
from ..kernels import records as kernel_records
from ..model import INTEGRATORS, NX, FalconModel
from ..reference import augmented_reference
from ..trajectory import MAX_SPEED_SAMPLES, Trajectory, as_trajectory
from ..vehicles.model import VehicleModel, as_vehicle_model
from .result import SimulationResult, tracking_mse

#: the largest number of steps :func:`simulate` accepts (a run keeps every state and record in memory)
MAX_STEPS = 10_000_000
#: the density of the speed check before a run: at most this many samples per step (and
#: 50 per second), so that its work grows with ``steps``, not with ``steps * dt``
SPEED_SAMPLES_PER_STEP = 50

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
        Anything implementing :class:`~lmpc_cvx.Controller`.
    trajectory : Trajectory
        The reference, used for the recorded ``[x_d, y_d, psi_d]`` and the MSE.
    x0 : ArrayLike
        Initial state, shape ``(6,)``.
    steps : int
        Number of control steps, from 1 to :data:`MAX_STEPS`.
    dt : float
        Sampling period [s], in ``(0, MAX_DT]`` (60 s).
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
    dt = as_dt("dt", dt)
    if integrator not in INTEGRATORS:
        raise UnknownNameError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    dist = _disturbance_function(disturbance)
    _check_span(trajectory, steps * dt + float(controller.lookahead), dt)
    t_grid, xs, thrusts = _allocate(steps, dt, n_thrusters)
    controller.reset()
    run = _Loop(plant, controller, trajectory, dist, dt, integrator, t_grid, xs, thrusts)
    xs[0] = x
    iterator: Iterable[int] = range(steps)
    if progress is not None:
        iterator = progress(iterator)
    failure, cause = run.run(iterator)
    n, failure, cause = run.finish(failure, cause)
    result = run.result(scenario, n)
    if failure is not None:
        raise SimulationError(failure, result) from cause
    return result


def _check_span(trajectory: Trajectory, end: float, dt: float) -> None:
    """Assumption 1 over ``[0, end]``, the whole span a run uses, the controller's look-ahead included.

    A stop between two sampling times is invisible to the check at each evaluation time. The
    grid has 50 samples a second, or :data:`SPEED_SAMPLES_PER_STEP` a step if ``dt`` is
    longer than a second, and at most :data:`~lmpc_cvx.trajectory.MAX_SPEED_SAMPLES` in all
    (about 10 s of work for the longest runs). A trajectory that cannot be evaluated is left to the step loop,
    which keeps the steps before the failure.
    """
    try:
        density = min(50.0, SPEED_SAMPLES_PER_STEP / dt, 0.5 * MAX_SPEED_SAMPLES / end)
        trajectory.check_speed(0.0, end, samples_per_second=density)
    except (AssumptionViolationError, TrajectorySpanError):
        raise
    except Exception:
        pass


def _allocate(steps: int, dt: float, n_thrusters: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The times, the states and the thrusts of a run of ``steps`` steps (a refusal if they do not fit)."""
    try:
        t_grid: FloatArray = np.arange(steps + 1, dtype=float) * dt
        xs = np.empty((steps + 1, NX))
        thrusts = np.empty((steps, n_thrusters))
    except MemoryError as exc:
        raise InvalidArgumentError(f"steps = {steps} is too large: the arrays of the run do not fit in memory") from exc
    return t_grid, xs, thrusts


class _Stop(Exception):
    """The run cannot continue: the message of the :class:`SimulationError`, and its cause."""

    def __init__(self, message: str, cause: BaseException | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.cause = cause


class _Loop:
    """One closed-loop run: its arrays, the controller's records and the steps done."""

    def __init__(
        self,
        plant: VehicleModel,
        controller: Controller,
        trajectory: Trajectory,
        dist: DisturbanceFunction | None,
        dt: float,
        integrator: str,
        t_grid: FloatArray,
        xs: FloatArray,
        thrusts: FloatArray,
    ) -> None:
        self.plant, self.controller, self.trajectory, self.dist = plant, controller, trajectory, dist
        self.dt, self.integrator = dt, integrator
        self.t_grid, self.xs, self.thrusts = t_grid, xs, thrusts
        self.n_thrusters = thrusts.shape[1]
        reference = _reference_grid(plant, trajectory, t_grid)
        self.lazy = reference is None  # evaluate step by step, so that a failure keeps the steps before it
        self.reference = np.full((len(t_grid), 3), np.nan) if reference is None else reference
        self.kernel = kernel_records.vehicle(plant)
        self.no_force = np.zeros(3)
        self.records: list[StepRecord] = []
        self.done = 0

    def run(self, steps: Iterable[int]) -> tuple[str | None, BaseException | None]:
        """Take the steps; the failure that stopped them (message and cause), or ``(None, None)``."""
        for k in steps:
            try:
                self.step(k)
            except _Stop as stop:
                return stop.message, stop.cause
        return None, None

    def step(self, k: int) -> None:
        """Step ``k``: the reference if evaluated step by step, the controller, the disturbance, the plant."""
        t = float(self.t_grid[k])
        if self.lazy:
            self.reference[k] = self._reference(t)
        thrust, record = self._control(k, t)
        d = self._disturbance(k, t)
        x_next = self._plant_step(k, t, thrust, d)
        self.thrusts[k] = thrust
        self.records.append(record)
        self.done = k + 1
        self.xs[k + 1] = x_next
        if not all_finite(x_next):
            raise _Stop(f"plant state became non-finite at t = {self.t_grid[k + 1]:g} s: {x_next}")

    def _reference(self, t: float) -> FloatArray:
        try:
            return _reference_at(self.plant, self.trajectory, t)
        except Exception as exc:
            message = f"trajectory {self.trajectory.name!r} could not be evaluated at t = {t:g} s"
            raise _Stop(f"{message}: {type(exc).__name__}: {exc}", exc) from None

    def _control(self, k: int, t: float) -> tuple[FloatArray, StepRecord]:
        controller = self.controller
        try:
            thrust, record = controller.control(t, self.xs[k].copy())
            thrust = float_array(thrust)
        except Exception as exc:  # keep the steps done so far with the error
            message = f"controller {controller.name!r} raised at t = {t:g} s: {type(exc).__name__}: {exc}"
            raise _Stop(message, exc) from None
        if thrust.shape != (self.n_thrusters,) or not all_finite(thrust):
            raise _Stop(f"controller {controller.name!r} returned an invalid thrust {thrust!r} at t = {t:g} s")
        if not isinstance(record, StepRecord):
            raise _Stop(
                f"controller {controller.name!r} returned a {type(record).__name__} instead of a StepRecord "
                f"at t = {t:g} s"
            )
        return thrust, record

    def _disturbance(self, k: int, t: float) -> FloatArray | None:
        if self.dist is None:
            return None
        try:
            return as_vector("disturbance(t, x)", self.dist(t, self.xs[k].copy()), 3)
        except Exception as exc:
            raise _Stop(f"the disturbance failed at t = {t:g} s: {type(exc).__name__}: {exc}", exc) from None

    def _plant_step(self, k: int, t: float, thrust: FloatArray, d: FloatArray | None) -> FloatArray:
        x = self.xs[k]
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging plant is reported by the step
                if self.kernel is not None:  # the compiled step of the same model
                    force = self.no_force if d is None else d
                    rk4 = True if self.integrator == "rk4" else dynamics.EULER  # Euler: no RK4 code compiled
                    return dynamics.step(self.kernel, x, thrust, force, self.dt, rk4)
                return self.plant.step(x, thrust, self.dt, disturbance=d, integrator=self.integrator)
        except Exception as exc:
            raise _Stop(f"the plant step failed at t = {t:g} s: {type(exc).__name__}: {exc}", exc) from None

    def finish(self, failure: str | None, cause: BaseException | None) -> tuple[int, str | None, BaseException | None]:
        """The steps kept (a non-finite last state left out), the last reference if evaluated step by step."""
        done = self.done
        n = done if failure is None or all_finite(self.xs[done]) else done - 1
        n = max(n, 0)
        if self.lazy and failure is None:
            try:
                self.reference[n] = self._reference(float(self.t_grid[n]))
            except _Stop as stop:
                failure, cause = stop.message, stop.cause
        return n, failure, cause

    def result(self, scenario: str | None, n: int) -> SimulationResult:
        """The result of the first ``n`` steps (arrays copied when the run stopped early)."""
        full = n == len(self.thrusts)

        def head(a: FloatArray, rows: int) -> FloatArray:
            return a if full else a[:rows].copy()

        t, x, ref = head(self.t_grid, n + 1), head(self.xs, n + 1), head(self.reference, n + 1)
        thrust = head(self.thrusts, n)
        return SimulationResult(
            scenario=scenario,
            controller=self.controller.name,
            backend=self.controller.backend,
            dt=self.dt,
            integrator=self.integrator,
            t=t,
            x=x,
            thrust=thrust,
            reference=ref,
            records=self.records[:n],
            mse=tracking_mse(t[:n], x[:n], ref[:n]),
            max_abs_thrust=float(np.max(np.abs(thrust))) if n else 0.0,
        )
