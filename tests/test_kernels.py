"""The compiled kernels (lmpc_cvx.kernels) against the NumPy model, law and formulation they are tested against.

Tolerance: 1e-12 relative to the size of each quantity. The kernels evaluate the same formulas
in another order of summation, so they differ from NumPy by rounding only (measured: below
1e-14); 1e-12 leaves room for the growth of rounding over a horizon of steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from lmpc_cvx import LMPC, Backstepping, Trajectory, VehicleModel, vehicle
from lmpc_cvx.control.lmpc import PREDICTION_SPEED_LIMIT
from lmpc_cvx.formulation import _rollout_numpy, rollout
from lmpc_cvx.kernels import dynamics, records
from lmpc_cvx.kernels import law as law_kernels
from lmpc_cvx.kernels.records import Gains
from lmpc_cvx.model import integrate_with_jacobians
from lmpc_cvx.scenarios import falcon_equivalent_R
from lmpc_cvx.step import compiled as step_compiled
from tests.test_presets import wide_random_vehicle

RTOL = 1e-12


def _close(a: np.ndarray, b: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(b))))
    np.testing.assert_allclose(a, b, rtol=0.0, atol=RTOL * scale)


def _models(seed: int) -> list[VehicleModel]:
    rng = np.random.default_rng(seed)
    return [VehicleModel(vehicle("bluerov2-heavy")), VehicleModel(vehicle("supply-vessel"))] + [
        VehicleModel(wide_random_vehicle(rng), hydro_error=float(rng.uniform(0, 0.5))) for _ in range(6)
    ]


def _state(rng: np.random.Generator, t: float, trajectory: Trajectory) -> np.ndarray:
    return np.concatenate((trajectory.p(t) + rng.normal(0, 0.5, 2), [rng.normal(0, 1.0)], rng.normal(0, 0.5, 3)))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_step_and_jacobians_are_the_numpy_models(integrator: str) -> None:
    rng = np.random.default_rng(1)
    for model in _models(2):
        v = records.vehicle(model)
        r = (model.thrust_upper - model.thrust_lower) / 2
        xs = rng.normal(0, 1, (7, 6))
        us = rng.uniform(-1, 1, (7, model.n_thrusters)) * r
        dt = float(rng.uniform(0.01, 0.5))
        for x, u in zip(xs, us):
            _close(
                dynamics.step(v, x, u, np.zeros(3), dt, integrator == "rk4"),
                model.step(x, u, dt, integrator=integrator),
            )
        A, Bd = model.discrete_jacobians(xs, us, dt, integrator=integrator)  # the compiled path (a batch)
        _, A_ref, B_ref = integrate_with_jacobians(model, xs, us, dt, None, integrator)
        _close(A, A_ref)
        _close(Bd, B_ref)


def test_law_is_the_general_backstepping_law() -> None:
    rng = np.random.default_rng(3)
    trajectory = Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5)
    for model in _models(4):
        Kp, Kd = np.diag(rng.uniform(0.5, 2, 3)), np.diag(rng.uniform(0.5, 2, 3))
        law = Backstepping(model, trajectory, Kp=Kp, Kd=Kd)
        v, gains = records.vehicle(model), Gains(np.array(law.Kp), np.array(law.Kd))
        for _ in range(10):
            t = float(rng.uniform(0, 20))
            x = _state(rng, t, trajectory)
            ref = law.reference(t)
            h_ref, g_ref = law.h(x, t, ref), law.contraction_row(x, t, ref)  # the NumPy formulas
            h, g = law_kernels.law(v, gains, x, ref.eta, ref.eta_dot, ref.eta_ddot)
            _close(h, h_ref)
            _close(g, g_ref)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_rollout_is_the_numpy_rollout_on_random_vehicles_and_horizons(integrator: str) -> None:
    rng = np.random.default_rng(5)
    trajectory = Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5)
    compared = 0
    for model in _models(6):
        ctrl = LMPC(model, trajectory, "daqp", R=falcon_equivalent_R(model), horizon=int(rng.integers(1, 15)))
        for case in ("law", "first", "guess"):
            t = float(rng.uniform(0, 20))
            x = _state(rng, t, trajectory)
            ref = ctrl.reference(t)
            _, h_sat = ctrl.contraction_at(x, t, ref)
            guess = rng.uniform(-2, 2, (ctrl.horizon, model.n_thrusters)) * ctrl.box.radius if case == "guess" else None
            first = h_sat if case == "first" else None
            xs, us = rollout(ctrl.law, x, ref, ctrl.dt, ctrl.box, integrator, guess, first)
            with np.errstate(all="ignore"):
                xs_ref, us_ref = _rollout_numpy(ctrl.law, x, ref, ctrl.dt, ctrl.box, integrator, guess, first)
            speed = float(np.max(np.abs(xs_ref[:, 3:])))
            if not speed <= PREDICTION_SPEED_LIMIT:  # a diverging prediction: rounding grows without bound,
                assert not float(np.max(np.abs(xs[:, 3:]))) <= PREDICTION_SPEED_LIMIT  # both are rejected alike
                continue
            _close(us, us_ref)
            for k in range(xs.shape[1]):  # each state component on its own scale
                _close(xs[:, k], xs_ref[:, k])
            assert ctrl.box.contains(us)
            compared += 1
    assert compared >= 16, compared  # of 24 cases, most predictions stay bounded


def _falcon_and_models(seed: int) -> list:
    from lmpc_cvx import FalconModel

    return [FalconModel(), FalconModel(hydro_error=0.3), *_models(seed)]


@pytest.mark.parametrize("form", ["condensed", "sparse"])
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_the_pipeline_is_the_numpy_route(form: str, integrator: str) -> None:
    """The pipeline's kernels build the QP the NumPy route builds, on random vehicles, states and horizons.

    Each quantity on the way is compared: the reference, ``h``, ``g``, ``h_sat``, the warm start,
    the Jacobians and errors (against the NumPy formulas, not the compiled batch), and every array
    of the QP, each relative to its own size.
    """
    from lmpc_cvx.formulation import CondensedQP, Linearization, SparseQP, tracking_error
    from lmpc_cvx.reference import augmented_reference

    rng = np.random.default_rng(11)
    trajectories = [Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5), Trajectory.figure_eight(1.5, 0.4)]
    compared = 0
    for i, model in enumerate(_falcon_and_models(12)):
        trajectory = trajectories[i % 2]
        R = 1e-4 if i < 2 else falcon_equivalent_R(model)
        horizon = int(rng.integers(1, 15))
        backend = "daqp" if form == "condensed" else "osqp"  # DAQP takes the condensed form only
        ctrl = LMPC(model, trajectory, backend, R=R, horizon=horizon, integrator=integrator, form=form)
        p = ctrl.pipeline
        b = p.buffers
        for case in ("law", "plan", "no-contraction"):
            t = float(rng.uniform(0, 20))
            x = _state(rng, t, trajectory)
            on = case != "no-contraction"
            plan = rng.uniform(-2, 2, (horizon, ctrl.box.n)) * ctrl.box.radius if case == "plan" else None
            code = p.prepare(t, x, plan, p.settings(1.0, on, True))
            ref = augmented_reference(model, trajectory, t + np.arange(horizon + 1) * ctrl.dt)
            for a, c in ((b.ref.eta, ref.eta), (b.ref.eta_dot, ref.eta_dot), (b.ref.eta_ddot, ref.eta_ddot)):
                _close(a, c)
            _close(b.ref.state, ref.state)
            assert code != step_compiled.LAW_NOT_FINITE
            h, g = ctrl.law.h(x, t, ref.at(0)), ctrl.law.contraction_row(x, t, ref.at(0))  # the NumPy formulas
            _close(b.ws.h, h)
            _close(b.ws.g, g)
            _close(b.ws.h_sat, ctrl.box.clip(h))
            with np.errstate(all="ignore"):
                xs_ref, us_ref = _rollout_numpy(ctrl.law, x, ref, ctrl.dt, ctrl.box, integrator, plan, ctrl.box.clip(h))
            speed = float(np.max(np.abs(xs_ref[:, 3:])))
            if not speed <= PREDICTION_SPEED_LIMIT:  # diverging: both routes reject it
                assert code == step_compiled.DIVERGED
                continue
            assert code == step_compiled.READY
            _close(b.ws.u_bar, us_ref)
            for k in range(6):
                _close(b.ws.x_bar[:, k], xs_ref[:, k])
            from lmpc_cvx.formulation import Contraction

            contraction = Contraction(g=g, h_aux=ctrl.box.clip(h)) if on else None
            ctrl.builder.reset_scale()  # chosen below, as a run's first QP chooses it
            scale = ctrl.builder.fix_scale(*p.unscaled())
            if scale != 1.0:
                p.rescale(scale)
            x_bar, u_bar = b.ws.x_bar.copy(), b.ws.u_bar.copy()
            _, A_ref, B_ref = integrate_with_jacobians(model, x_bar[:-1], u_bar, ctrl.dt, None, integrator)
            _close(b.lin.A, A_ref)
            _close(b.lin.B, B_ref)
            _close(b.lin.error, tracking_error(x_bar[1:], ref.state[1:]))
            builder = (CondensedQP if form == "condensed" else SparseQP)(horizon, ctrl.weights, ctrl.box)
            lin = Linearization(x_bar, u_bar, A_ref, B_ref, b.lin.error.copy())
            expected = builder.build(lin, contraction)
            got = p.qp(on)
            assert ctrl.builder.scale == builder.scale
            dense = (lambda m: m.toarray()) if form == "sparse" else (lambda m: m)
            _close(dense(got.P), dense(expected.P))
            _close(got.q, expected.q)
            _close(dense(got.A), dense(expected.A))
            for a, c in ((got.l, expected.l), (got.u, expected.u)):
                finite_c = np.isfinite(c)
                assert np.array_equal(np.isfinite(a), finite_c)
                if finite_c.any():
                    _close(a[finite_c], c[finite_c])
            np.testing.assert_array_equal(got.lb, expected.lb)
            np.testing.assert_array_equal(got.ub, expected.ub)
            _close(p.initial_point(), builder.initial_point(lin))
            z = rng.uniform(-1, 1, got.n)
            finished = p.finish(z, p.settings(scale, on, True))
            _close(finished[5], builder.states(lin, z))
            _close(finished[4], builder.thrusts(z))
            _close(np.array(finished[3]), np.array(expected.objective(z)))
            compared += 1
    assert compared >= 20, compared  # of 30 cases, most predictions stay bounded


def test_built_in_trajectories_compiled_derivatives_are_the_numpy_ones() -> None:
    """The kernels of the sine and the figure-eight (the per-step reference) evaluate ``derivatives``."""
    rng = np.random.default_rng(13)
    for trajectory in (
        Trajectory.sine(speed=float(rng.uniform(0.1, 2)), amplitude=float(rng.uniform(0.1, 5)), omega=0.7),
        Trajectory.figure_eight(amplitude=float(rng.uniform(0.1, 5)), omega=float(rng.uniform(0.05, 2))),
    ):
        assert trajectory._kernel is not None
        t = np.sort(rng.uniform(0, 200, 57))
        D = np.empty((4, t.size, 2))
        trajectory._kernel[0](t, trajectory._kernel[1], D)
        _close(D, trajectory.derivatives(t))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_plant_step_with_disturbance_is_the_numpy_step(integrator: str) -> None:
    """The compiled plant step of ``simulate`` (thrust and disturbance held) is the model's ``step``."""
    from lmpc_cvx import FalconModel

    rng = np.random.default_rng(17)
    for model in [FalconModel(hydro_error=0.3), *_models(18)]:
        v = records.vehicle(model)
        r = (model.thrust_upper - model.thrust_lower) / 2
        for _ in range(5):
            x, u, d = rng.normal(0, 1, 6), rng.uniform(-1, 1, model.n_thrusters) * r, rng.normal(0, 50, 3)
            dt = float(rng.uniform(0.01, 0.5))
            _close(
                dynamics.step(v, x, u, d, dt, integrator == "rk4"),
                model.step(x, u, dt, disturbance=d, integrator=integrator),
            )


def _nrt_allocations(call) -> int:
    """The allocations of Numba's runtime during ``call()`` (its statistics switched on for it)."""
    from numba.core.runtime import _nrt_python, rtsys

    if not hasattr(_nrt_python, "memsys_enable_stats"):
        pytest.skip("this Numba cannot switch its runtime's allocation statistics on")
    _nrt_python.memsys_enable_stats()
    try:
        before = rtsys.get_allocation_stats().alloc
        call()
        return rtsys.get_allocation_stats().alloc - before
    finally:
        _nrt_python.memsys_disable_stats()


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize(("form", "backend"), [("condensed", "daqp"), ("sparse", "osqp")])
def test_compiled_step_allocates_nothing_per_horizon_step(form: str, backend: str, integrator: str) -> None:
    """The kernels of a step use scratch allocated once per call: their allocations do not grow with N.

    DAQP's backend takes the least-distance form from 32 variables (N = 6 here), whose kernels
    allocate scratch of their own: each form is compared with itself.
    """
    pytest.importorskip(backend)
    model = VehicleModel(vehicle("supply-vessel"))
    trajectory = Trajectory.sine(speed=0.5, amplitude=1.0, omega=0.5)
    for horizons in [(2, 5), (6, 16)] if backend == "daqp" else [(4, 16)]:
        _same_allocations(model, trajectory, backend, form, integrator, horizons)


def _same_allocations(
    model: VehicleModel, trajectory: Trajectory, backend: str, form: str, integrator: str, horizons: tuple[int, int]
) -> None:
    counts = []
    for horizon in horizons:
        ctrl = LMPC(
            model, trajectory, backend, R=falcon_equivalent_R(model), horizon=horizon, form=form, integrator=integrator
        )
        x = np.concatenate((trajectory.p(0.0), [0.1], [0.4, 0.0, 0.0]))
        for k in range(3):  # the first step sets the run up
            ctrl.control(0.1 * k, x)
        records = []
        counts.append(_nrt_allocations(lambda: records.append(ctrl.control(0.3, x)[1])))
        assert records[0].status == "ok", records[0]
    assert counts[0] > 0 and counts[1] == counts[0], counts  # (none at all: the kernels did not run)
