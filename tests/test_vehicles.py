"""The general planar vehicle model: it is the Falcon's model for the Falcon, and exact for any vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from lmpc_cvx import (
    FalconModel,
    FalconParameters,
    InvalidArgumentError,
    UnknownNameError,
    VehicleModel,
    VehicleParameters,
    vehicle,
    vehicles,
)
from lmpc_cvx.vehicles import from_falcon


def random_vehicle(rng: np.random.Generator, n: int, coriolis: bool = True) -> VehicleParameters:
    """A vehicle with full (coupled) inertia and damping, ``n`` thrusters and asymmetric bounds."""
    scale = 10.0 ** rng.uniform(1, 4)
    A = rng.normal(size=(3, 3))
    M_rigid = scale * (A @ A.T + 3 * np.eye(3))
    C = rng.normal(size=(3, 3))
    M_added = 0.3 * scale * (C @ C.T)
    D_linear = scale * (np.eye(3) + 0.2 * rng.normal(size=(3, 3)))
    while np.linalg.matrix_rank(B := rng.normal(size=(3, n))) < 3:
        pass
    upper = scale * rng.uniform(1, 5, n)
    return VehicleParameters(
        name="random",
        M_rigid=M_rigid,
        M_added=M_added,
        D_linear=D_linear,
        D_quadratic=scale * rng.uniform(0, 2, 3),
        B=B,
        thrust_lower=-upper * rng.uniform(0.3, 1.0, n),
        thrust_upper=upper,
        coriolis=coriolis,
    )


def _states(rng: np.random.Generator, k: int) -> np.ndarray:
    x = rng.uniform(-1, 1, (k, 6)) * np.array([5, 5, np.pi, 1.5, 0.8, 0.6])
    x[:, 3:] = np.sign(x[:, 3:]) * (np.abs(x[:, 3:]) + 0.05)  # away from the kinks of |nu|
    return x


# --- the Falcon: the paper's eq. (1)-(6), written out here ---------------------------------------------
def papers_eq6(p: FalconParameters, x: np.ndarray, thrust: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``xdot`` of eq. (6) from the named coefficients: eq. (2) ``M``, eq. (3) ``D(v)``, eq. (4) ``C(v)``."""
    Mu, Mv, Mr = p.m - p.X_udot, p.m - p.Y_vdot, p.Iz - p.N_rdot
    tau = thrust @ np.array(p.B).T + d
    psi, u, v, r = x[:, 2], x[:, 3], x[:, 4], x[:, 5]
    return np.stack(
        (
            np.cos(psi) * u - np.sin(psi) * v,
            np.sin(psi) * u + np.cos(psi) * v,
            r,
            (tau[:, 0] + Mv * v * r - (p.Xu + p.Du * np.abs(u)) * u) / Mu,
            (tau[:, 1] - Mu * u * r - (p.Yv + p.Dv * np.abs(v)) * v) / Mv,
            (tau[:, 2] - (Mv - Mu) * u * v - (p.Nr + p.Dr * np.abs(r)) * r) / Mr,
        ),
        axis=-1,
    )


def papers_jacobian(p: FalconParameters, x: np.ndarray) -> np.ndarray:
    """``d f / d x`` of eq. (6), differentiated by hand (away from the kinks of ``|.|``)."""
    Mu, Mv, Mr = p.m - p.X_udot, p.m - p.Y_vdot, p.Iz - p.N_rdot
    psi, u, v, r = x[:, 2], x[:, 3], x[:, 4], x[:, 5]
    c, s = np.cos(psi), np.sin(psi)
    J = np.zeros((len(x), 6, 6))
    J[:, 0, 2], J[:, 0, 3], J[:, 0, 4] = -s * u - c * v, c, -s
    J[:, 1, 2], J[:, 1, 3], J[:, 1, 4] = c * u - s * v, s, c
    J[:, 2, 5] = 1.0
    J[:, 3, 3], J[:, 3, 4], J[:, 3, 5] = -(p.Xu + 2 * p.Du * np.abs(u)) / Mu, Mv * r / Mu, Mv * v / Mu
    J[:, 4, 3], J[:, 4, 4], J[:, 4, 5] = -Mu * r / Mv, -(p.Yv + 2 * p.Dv * np.abs(v)) / Mv, -Mu * u / Mv
    J[:, 5, 3], J[:, 5, 4] = -(Mv - Mu) * v / Mr, -(Mv - Mu) * u / Mr
    J[:, 5, 5] = -(p.Nr + 2 * p.Dr * np.abs(r)) / Mr
    return J


@pytest.mark.parametrize("hydro_error", [0.0, 0.3, -0.4])
def test_falcon_preset_is_the_papers_model(rng: np.random.Generator, hydro_error: float) -> None:
    """The one model with the Falcon's numbers is eq. (1)-(6) with the named coefficients, to rounding."""
    falcon = FalconModel(hydro_error=hydro_error)
    p = FalconParameters().scaled(hydro_error)
    x, u = _states(rng, 200), rng.uniform(-500, 500, (200, 4))
    d = rng.uniform(-100, 100, (200, 3))
    for model in (falcon, VehicleModel(vehicle("falcon"), hydro_error=hydro_error)):
        f = model.dynamics(x, u, d)
        np.testing.assert_allclose(f, papers_eq6(p, x, u, d), rtol=1e-12, atol=1e-12 * np.abs(f).max())
        J = model.jacobian_state(x)
        np.testing.assert_allclose(J, papers_jacobian(p, x), rtol=1e-12, atol=1e-12 * np.abs(J).max())
    # eq. (2)-(4) as matrices: M = diag(Mu, Mv, Mr), C(v) of eq. (4), D(v) diagonal
    Mu, Mv, Mr = p.m - p.X_udot, p.m - p.Y_vdot, p.Iz - p.N_rdot
    np.testing.assert_array_equal(falcon.M, np.diag([Mu, Mv, Mr]))
    nu = x[:, 3:]
    C = falcon.coriolis(nu)
    np.testing.assert_array_equal(C[:, 0, 2], -Mv * nu[:, 1])
    np.testing.assert_array_equal(C[:, 1, 2], Mu * nu[:, 0])
    np.testing.assert_array_equal(C[:, 2, :2], np.stack((Mv * nu[:, 1], -Mu * nu[:, 0]), axis=-1))
    D = falcon.damping(nu)
    np.testing.assert_array_equal(
        D, np.eye(3) * (falcon.linear_damping + falcon.quadratic_damping * np.abs(nu))[:, None]
    )
    assert falcon.n_thrusters == 4
    np.testing.assert_array_equal(falcon.thrust_upper, np.full(4, 500.0))
    np.testing.assert_array_equal(falcon.thrust_lower, np.full(4, -500.0))


@pytest.mark.parametrize("hydro_error", [0.0, 0.3, -0.25, 1.7])
def test_falcon_hydro_error_is_the_general_scaling(hydro_error: float) -> None:
    """FalconParameters.scaled (X_udot etc. times 1 + e) and VehicleParameters.scaled (M_added, D_linear,
    D_quadratic times 1 + e) give the same vehicle, bit for bit; so do the two ways of building the Falcon."""
    falcon = FalconModel(hydro_error=hydro_error)
    assert falcon.vehicle == from_falcon(FalconParameters().scaled(hydro_error))
    assert falcon.vehicle == vehicle("falcon").scaled(hydro_error)
    assert falcon.params == FalconParameters().scaled(hydro_error) and falcon.nominal_params == FalconParameters()
    general = VehicleModel(vehicle("falcon"), hydro_error=hydro_error)
    for name in ("M", "M_inv", "B", "B_pinv", "D_linear", "D_quadratic", "thrust_lower", "thrust_upper"):
        np.testing.assert_array_equal(getattr(falcon, name), getattr(general, name), err_msg=name)
    from lmpc_cvx.kernels import records

    for a, b in zip(records.vehicle(falcon), records.vehicle(general)):
        np.testing.assert_array_equal(a, b)
    assert isinstance(falcon.nominal, FalconModel) and falcon.nominal.hydro_error == 0.0
    assert isinstance(falcon.with_hydro_error(0.3), FalconModel) and repr(falcon.with_hydro_error(0.3)) == (
        "FalconModel(hydro_error=0.3)"
    )
    assert type(general.with_hydro_error(0.3)) is VehicleModel and general.nominal.name == "falcon"
    assert (falcon.Mu, falcon.Mv, falcon.Mr) == tuple(np.diagonal(falcon.M))
    assert falcon.u_max == 500.0 and falcon.name == "falcon"


# --- any vehicle: the analytic derivatives are exact ---------------------------------------------------
def _vehicles(rng: np.random.Generator) -> list[VehicleParameters]:
    return [vehicle(name) for name in vehicles()] + [
        random_vehicle(rng, n, coriolis) for n, coriolis in ((3, True), (5, True), (8, False))
    ]


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_jacobians_match_central_differences(rng: np.random.Generator, integrator: str) -> None:
    """Relative error under 1e-6: a central difference with step 1e-6 is accurate to ~1e-9 relative."""
    for params in _vehicles(rng):
        model = VehicleModel(params, hydro_error=0.2)
        n = model.n_thrusters
        x = _states(rng, 1)[0]
        u = rng.uniform(model.thrust_lower, model.thrust_upper)
        dt = 0.05
        _, A, B = model.step_jacobians(x, u, dt, integrator=integrator)
        h = 1e-6
        A_fd = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = h * max(1.0, abs(x[j]))
            A_fd[:, j] = (
                model.step(x + e, u, dt, integrator=integrator) - model.step(x - e, u, dt, integrator=integrator)
            ) / (2 * e[j])
        B_fd = np.empty((6, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h * max(1.0, abs(u[j]))
            B_fd[:, j] = (
                model.step(x, u + e, dt, integrator=integrator) - model.step(x, u - e, dt, integrator=integrator)
            ) / (2 * e[j])
        np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-6 * np.abs(A).max(), err_msg=params.name)
        np.testing.assert_allclose(B, B_fd, rtol=1e-6, atol=1e-6 * np.abs(B).max(), err_msg=params.name)


def test_coriolis_is_skew_and_does_no_work(rng: np.random.Generator) -> None:
    """Property P-2 for a full symmetric M: C(nu) = -C(nu)^T, so nu^T C(nu) nu = 0."""
    for params in _vehicles(rng):
        model = VehicleModel(params)
        nu = _states(rng, 20)[:, 3:]
        C = model.coriolis(nu)
        np.testing.assert_allclose(C, -np.swapaxes(C, -1, -2), atol=1e-12 * np.abs(C).max() + 1e-300)
        work = np.einsum("ki,kij,kj->k", nu, C, nu)
        np.testing.assert_allclose(work, 0.0, atol=1e-10 * max(1.0, np.abs(C).max()))
        if not params.coriolis:
            assert not C.any()


def test_hydro_error_scales_added_mass_and_damping_only() -> None:
    p = vehicle("falcon")
    q = p.scaled(0.3)
    np.testing.assert_array_equal(q.M_rigid, p.M_rigid)
    np.testing.assert_allclose(q.M_added, 1.3 * p.M_added)
    np.testing.assert_allclose(q.D_linear, 1.3 * p.D_linear)
    np.testing.assert_allclose(q.D_quadratic, 1.3 * p.D_quadratic)
    np.testing.assert_array_equal(q.B, p.B)
    np.testing.assert_array_equal(q.thrust_upper, p.thrust_upper)


# --- bad vehicles name the field and the value ------------------------------------------------------------
def _falcon_fields(**change: object) -> dict[str, object]:
    p = vehicle("falcon")
    base: dict[str, object] = {
        "name": "test",
        "M_rigid": p.M_rigid,
        "M_added": p.M_added,
        "D_linear": p.D_linear,
        "D_quadratic": p.D_quadratic,
        "B": p.B,
        "thrust_lower": p.thrust_lower,
        "thrust_upper": p.thrust_upper,
    }
    base.update(change)
    return base


@pytest.mark.parametrize(
    "change, match",
    [
        ({"name": ""}, "name must be a non-empty string"),
        ({"M_rigid": np.diag([1.0, 2.0])}, r"M_rigid must have shape \(3, 3\)"),
        ({"M_rigid": [[1, 2, 3], [4, 5, 6], [7, 8, 9]]}, "M_rigid must be symmetric"),
        ({"M_added": np.full((3, 3), np.nan)}, "M_added must be finite"),
        ({"M_rigid": -np.eye(3) * 1e3}, "must be positive definite"),
        ({"M_rigid": "heavy"}, "M_rigid must be real numbers"),
        ({"D_linear": np.eye(3) * 1j}, "D_linear must be real numbers"),
        ({"D_quadratic": [1.0, -1.0, 0.0]}, r"D_quadratic must be >= 0"),
        ({"D_quadratic": [1.0, 2.0]}, r"D_quadratic must have shape \(3,\)"),
        ({"B": np.ones((3, 4))}, "full row rank 3"),
        ({"B": np.eye(3)[:, :2]}, r"shape \(3, n\) with n >= 3"),
        ({"B": [[1, 0, 0], [0, 1]]}, "B must be a 3 x n matrix"),
        ({"thrust_lower": np.array([-1.0, -1.0, 0.0, -1.0])}, "thrust_lower must be < 0"),
        ({"thrust_upper": np.array([1.0, 1.0, 1.0, -1.0])}, "thrust_upper must be > 0"),
        ({"thrust_upper": np.array([1.0, 1.0, 1.0])}, r"thrust_upper must have shape \(4,\)"),
        ({"thrust_upper": np.array([1.0, 1.0, 1.0, np.inf])}, "thrust_upper must be finite"),
        ({"coriolis": "yes"}, "coriolis must be True or False"),
    ],
)
def test_bad_vehicle_names_the_field(change: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        VehicleParameters(**_falcon_fields(**change))


def test_scalar_bounds_apply_to_every_thruster_and_presets_are_listed() -> None:
    p = VehicleParameters(**_falcon_fields(thrust_lower=-300.0, thrust_upper=400.0))
    np.testing.assert_array_equal(p.thrust_lower, np.full(4, -300.0))
    np.testing.assert_array_equal(p.thrust_upper, np.full(4, 400.0))
    assert "falcon" in vehicles()
    with pytest.raises(UnknownNameError, match="unknown vehicle 'nope'; presets: falcon"):
        vehicle("nope")
    with pytest.raises(InvalidArgumentError, match="params must be a VehicleParameters"):
        VehicleModel("falcon")  # type: ignore[arg-type]
    model = VehicleModel(p)
    with pytest.raises(InvalidArgumentError, match="thrust"):
        model.dynamics(np.zeros(6), np.zeros(3))


def test_presets_carry_their_sources_numbers() -> None:
    """Transcription checks against docs/vehicles.md (the SI values its sources give)."""
    assert vehicles() == ["falcon", "bluerov2-heavy", "supply-vessel"]
    rov = vehicle("bluerov2-heavy")
    np.testing.assert_allclose(np.diag(rov.M), [19.86, 20.62, 0.592])
    np.testing.assert_allclose(rov.thrust_upper, 44.3653, rtol=1e-5)
    np.testing.assert_allclose(rov.thrust_lower, -34.4900, rtol=1e-5)
    # with the benchmark's +-30 N limits, B gives its Table 4 maxima: 85 N, 85 N, 22 N m
    np.testing.assert_allclose(np.abs(rov.B).sum(axis=1) * 30.0, [84.85, 84.85, 22.66], atol=0.01)
    ship = vehicle("supply-vessel")
    np.testing.assert_allclose(
        ship.M, [[6764400, 0, 0], [0, 11341200, -34015680], [0, -34015680, 4452378192]], rtol=1e-12
    )
    np.testing.assert_allclose(
        ship.D_linear,
        [[77071.05, 0, 0], [0, 254678.93, -2034159.1], [0, -672584.9, 385007267.6]],
        rtol=1e-7,  # the table's values are rounded to 0.1 N s
    )
    np.testing.assert_array_equal(ship.thrust_upper, [2e5, 2e5, 2e5, 2e5, 798720, 798720])
    assert ship.n_thrusters == 6 and not ship.coriolis


def test_tau_max_is_proposition_2_for_the_per_thruster_box(rng: np.random.Generator) -> None:
    """Equal to eq. (26) for the Falcon (318.1 N), and exactly the largest force box B^+ keeps feasible."""
    falcon = VehicleModel(vehicle("falcon"))
    assert falcon.tau_max == pytest.approx(FalconModel().tau_max, rel=1e-15)
    assert falcon.tau_max == pytest.approx(318.1, abs=0.05)
    for params in [vehicle(name) for name in vehicles()] + [random_vehicle(rng, n) for n in (3, 6)]:
        model = VehicleModel(params)
        t = model.tau_max
        corners = np.array(np.meshgrid(*[[-t, t]] * 3)).reshape(3, -1).T  # the worst cases of the box
        h = corners @ model.B_pinv.T
        assert np.all(h <= model.thrust_upper * (1 + 1e-12)) and np.all(h >= model.thrust_lower * (1 + 1e-12))
        # and it is the largest such box: 1 % more leaves the bounds at some corner
        h = 1.01 * h
        assert np.any(h > model.thrust_upper) or np.any(h < model.thrust_lower)


def test_falcon_model_speaks_the_general_models_names() -> None:
    falcon, general = FalconModel(hydro_error=0.3), VehicleModel(vehicle("falcon"), hydro_error=0.3)
    assert falcon.n_thrusters == general.n_thrusters == 4
    for name in ("thrust_lower", "thrust_upper", "D_linear", "D_quadratic", "M", "B", "B_pinv"):
        np.testing.assert_allclose(getattr(falcon, name), getattr(general, name), rtol=1e-15, err_msg=name)


# --- the backstepping law (23) in its general form -----------------------------------------------------
def _law_vehicles(rng: np.random.Generator) -> list[VehicleParameters]:
    """Every preset and random vehicles: full M, coupled D, with and without C(nu)."""
    presets = [vehicle(name) for name in vehicles()]
    return presets + [random_vehicle(rng, 3), random_vehicle(rng, 6), random_vehicle(rng, 5, coriolis=False)]


def test_general_law_is_the_falcon_law_for_the_falcon(rng: np.random.Generator) -> None:
    from lmpc_cvx import Backstepping, Trajectory

    traj = Trajectory.sine()
    falcon, general = Backstepping(FalconModel(), traj), Backstepping(VehicleModel(vehicle("falcon")), traj)
    x, t = _states(rng, 10), rng.uniform(0, 20, 10)
    for name in ("tau", "h", "h_sat", "V2", "V2_dot", "contraction_row"):
        np.testing.assert_allclose(getattr(general, name)(x, t), getattr(falcon, name)(x, t), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("which", range(6))
def test_general_law_rates_are_the_derivative_of_V2(rng: np.random.Generator, which: int) -> None:
    """(21): dV2/dt along the model for any thrust; (24) under the law itself; g = s^T R B its slope.

    Checked against a central difference of V2 along the continuous dynamics (step 1e-6 s:
    truncation ~1e-12 relative, rounding ~1e-10 relative of V2's scale).
    """
    from lmpc_cvx import Backstepping, Trajectory

    params = _law_vehicles(rng)[which]
    model = VehicleModel(params)
    law = Backstepping(model, Trajectory.sine())
    for _ in range(5):
        x, t = _states(rng, 1)[0], float(rng.uniform(1, 19))
        u = rng.uniform(model.thrust_lower, model.thrust_upper)
        h = 1e-6
        f = model.dynamics(x, u)
        fd = (law.V2(x + h * f, t + h) - law.V2(x - h * f, t - h)) / (2 * h)
        along = law.V2_dot_along(x, t, u)
        scale = abs(float(law.V2(x, t))) + 1.0
        assert along == pytest.approx(fd, abs=1e-5 * scale), params.name
        np.testing.assert_allclose(law.V2_dot(x, t), law.V2_dot_along(x, t, law.h(x, t)), rtol=1e-9, atol=1e-9 * scale)
        g = law.contraction_row(x, t)
        e = np.eye(model.n_thrusters)[0]
        slope = law.V2_dot_along(x, t, u + e) - law.V2_dot_along(x, t, u)
        assert slope == pytest.approx(g[0], rel=1e-7, abs=1e-9 * np.abs(g).max())
    h_sat = law.h_sat(_states(rng, 20), rng.uniform(0, 20, 20))
    assert np.all(h_sat <= model.thrust_upper) and np.all(h_sat >= model.thrust_lower)


def test_thruster_matrix_from_the_layout_is_the_bluerov2s_tam() -> None:
    """Positions and angles of Table A1 / TAM.mat give the preset's B (to the 6 printed digits)."""
    from lmpc_cvx import thruster_matrix

    lx, ly = 0.156, 0.111
    positions = [(lx, ly), (lx, -ly), (-lx, ly), (-lx, -ly)]
    angles = np.deg2rad([-45.0, 45.0, -135.0, 135.0])
    np.testing.assert_allclose(thruster_matrix(positions, angles), vehicle("bluerov2-heavy").B, atol=1e-6)
    with pytest.raises(InvalidArgumentError, match=r"angles must have shape \(4,\)"):
        thruster_matrix(positions, angles[:3])
