"""The Falcon model: properties P-1 to P-6, eq. (22), and the discrete Jacobians."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from lmpc_cvx import FalconModel, FalconParameters, InvalidArgumentError, rotation, wrap_angle
from lmpc_cvx.model import NU, NX

Sampler = Callable[..., np.ndarray]  #: the random_state fixture: (rng, n=None) -> states


def test_inertia_matches_protocol(model: FalconModel) -> None:
    np.testing.assert_allclose(model.M.diagonal(), [283.6, 593.2, 29.0])


def test_p1_inertia_symmetric_positive_definite_and_bounded(model: FalconModel) -> None:
    M = model.M
    assert np.array_equal(M, M.T)
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 0 and np.isfinite(eig.max())


def test_p2_coriolis_is_skew_symmetric(model: FalconModel, rng: np.random.Generator) -> None:
    for v in rng.normal(size=(20, 3)):
        C = model.coriolis(v)
        np.testing.assert_array_equal(C, -C.T)


def test_p3_rotation_is_orthogonal_and_preserves_length(rng: np.random.Generator) -> None:
    for psi in rng.uniform(-10, 10, 20):
        R = rotation(psi)
        np.testing.assert_allclose(np.linalg.inv(R), R.T, atol=1e-14)
        w = rng.normal(size=3)
        assert np.linalg.norm(R.T @ w) == pytest.approx(np.linalg.norm(w), rel=1e-14)


def test_p4_damping_positive_definite(model: FalconModel, rng: np.random.Generator) -> None:
    for v in rng.normal(scale=3.0, size=(20, 3)):
        assert np.linalg.eigvalsh(model.damping(v)).min() > 0


def test_p5_allocation_matrix_full_rank_and_pseudoinverse(model: FalconModel) -> None:
    # The paper writes (B^T B)^-1 B^T, but B is 3x4: B^T B (4x4) has rank 3. The
    # property that matters is full row rank, so B B^T is nonsingular and
    # B^+ = B^T (B B^T)^-1 is a right inverse: B B^+ = I.
    B = model.B
    assert np.linalg.matrix_rank(B) == 3
    assert abs(np.linalg.det(B @ B.T)) > 1e-3
    np.testing.assert_allclose(model.B_pinv, B.T @ np.linalg.inv(B @ B.T), atol=1e-12)
    np.testing.assert_allclose(B @ model.B_pinv, np.eye(3), atol=1e-12)


def test_p6_no_restoring_force_in_the_plane(model: FalconModel) -> None:
    # g(eta) = 0: at rest with zero thrust nothing moves, wherever the vehicle is.
    x = np.array([3.0, -2.0, 1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(model.dynamics(x, np.zeros(NU)), np.zeros(NX))


def test_eq22_skew_symmetry_of_rotated_inertia(model: FalconModel, rng: np.random.Generator) -> None:
    """s^T (dM*/dt - 2 C*) s = 0 with M* = R M R^T, C* = R (C - M R^T R') R^T."""
    for _ in range(20):
        psi, s = rng.uniform(-4, 4), rng.normal(size=3)
        v = rng.normal(size=3)
        r = v[2]
        R = rotation(psi)
        dR = r * np.array([[-np.sin(psi), -np.cos(psi), 0], [np.cos(psi), -np.sin(psi), 0], [0, 0, 0]])
        M = model.M
        M_star_dot = dR @ M @ R.T + R @ M @ dR.T
        C_star = R @ (model.coriolis(v) - M @ R.T @ dR) @ R.T
        value = s @ (M_star_dot - 2 * C_star) @ s
        assert abs(value) <= 1e-10 * (np.linalg.norm(M) * np.linalg.norm(s) ** 2 * (1 + np.linalg.norm(v)))


def test_hydro_error_scales_hydrodynamic_coefficients_only() -> None:
    nominal, plant = FalconModel(), FalconModel(hydro_error=0.3)
    p0, p1 = nominal.params, plant.params
    for name in FalconParameters.HYDRO:
        assert getattr(p1, name) == pytest.approx(1.3 * getattr(p0, name))
    assert (p1.m, p1.Iz, p1.B) == (p0.m, p0.Iz, p0.B)
    np.testing.assert_allclose(plant.M.diagonal(), [116 + 1.3 * 167.6, 116 + 1.3 * 477.2, 13.1 + 1.3 * 15.9])


def test_generalized_force_limit_of_proposition_2(model: FalconModel) -> None:
    tau_max = model.tau_max
    assert tau_max == pytest.approx(500.0 / np.abs(model.B_pinv).sum(axis=1).max())
    # any tau with ||tau||_inf <= tau_max is allocated within the bounds (eq. 27-28)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * tau_max
    assert np.abs(corners @ model.B_pinv.T).max() <= 500.0 * (1 + 1e-12)


def test_disturbance_adds_to_allocated_force(
    model: FalconModel, rng: np.random.Generator, random_state: Sampler
) -> None:
    x, thrust, d = random_state(rng), rng.normal(scale=100, size=4), np.array([100.0, 100.0, 0.0])
    tau = model.B @ thrust
    pseudo_thrust = model.B_pinv @ (tau + d)
    np.testing.assert_allclose(model.dynamics(x, thrust, d), model.dynamics(x, pseudo_thrust), atol=1e-12)


def test_batched_dynamics_match_single(model: FalconModel, rng: np.random.Generator, random_state: Sampler) -> None:
    xs, us = random_state(rng, 7), rng.normal(scale=100, size=(7, 4))
    batch = model.dynamics(xs, us)
    for k in range(7):
        np.testing.assert_allclose(batch[k], model.dynamics(xs[k], us[k]), rtol=1e-13, atol=1e-15)


def _central_difference(fun, z: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = h
        cols.append((fun(z + e) - fun(z - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_step_jacobians_match_central_differences(
    model: FalconModel, rng: np.random.Generator, integrator: str, random_state: Sampler
) -> None:
    """Relative error under 1e-6 (central differences with h = 1e-6 are accurate to ~1e-9 here)."""
    dt = 0.1
    d = np.array([100.0, -50.0, 5.0])
    for _ in range(10):
        x, thrust = random_state(rng), rng.uniform(-500, 500, 4)
        x_next, A, Bd = model.step_jacobians(x, thrust, dt, d, integrator)
        np.testing.assert_allclose(x_next, model.step(x, thrust, dt, d, integrator), rtol=1e-14)
        A_fd = _central_difference(lambda z: model.step(z, thrust, dt, d, integrator), x, 1e-6)
        B_fd = _central_difference(lambda w: model.step(x, w, dt, d, integrator), thrust, 1e-3)
        assert np.linalg.norm(A - A_fd) <= 1e-6 * np.linalg.norm(A)
        assert np.linalg.norm(Bd - B_fd) <= 1e-6 * np.linalg.norm(Bd)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_batched_step_jacobians_match_single(
    model: FalconModel, rng: np.random.Generator, integrator: str, random_state: Sampler
) -> None:
    xs, us = random_state(rng, 5), rng.uniform(-500, 500, (5, 4))
    xb, Ab, Bb = model.step_jacobians(xs, us, 0.1, integrator=integrator)
    for k in range(5):
        xk, Ak, Bk = model.step_jacobians(xs[k], us[k], 0.1, integrator=integrator)
        np.testing.assert_allclose(xb[k], xk, rtol=1e-14)
        np.testing.assert_allclose(Ab[k], Ak, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(Bb[k], Bk, rtol=1e-13, atol=1e-18)


def test_rk4_is_fourth_order(model: FalconModel) -> None:
    x0, thrust = np.array([0.0, 0.0, 0.3, 0.5, 0.1, 0.2]), np.array([200.0, -100.0, 50.0, 300.0])

    def integrate(dt: float) -> np.ndarray:
        x = x0
        for _ in range(round(1.0 / dt)):
            x = model.step(x, thrust, dt, integrator="rk4")
        return x

    exact = integrate(1e-3)
    e1, e2 = np.linalg.norm(integrate(0.1) - exact), np.linalg.norm(integrate(0.05) - exact)
    assert 12 < e1 / e2 < 20  # 2^4 = 16 for a fourth-order method


def test_wrap_angle_range() -> None:
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert wrap_angle(np.pi) == pytest.approx(np.pi) and wrap_angle(-np.pi) == pytest.approx(np.pi)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"hydro_error": float("nan")}, "hydro_error must be finite"),
        ({"hydro_error": -1.0}, "hydro_error must be finite and > -1"),
        ({"params": "falcon"}, "params must be a FalconParameters"),
    ],
)
def test_model_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        FalconModel(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"m": -1.0}, r"FalconParameters.m must be finite and > 0"),
        ({"u_max": 0.0}, r"FalconParameters.u_max must be finite and > 0"),
        ({"Xu": float("inf")}, r"FalconParameters.Xu must be finite"),
        ({"B": ((1.0, 0.0), (0.0, 1.0))}, r"FalconParameters.B must be a finite 3x4 matrix"),
        ({"B": ((1.0, 1.0, 1.0, 1.0),) * 3}, r"full row rank"),
    ],
)
def test_parameters_reject_bad_values(kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        FalconParameters(**kwargs)


def test_unknown_integrator_names_the_known_ones(model: FalconModel) -> None:
    with pytest.raises(InvalidArgumentError, match=r"integrator must be one of \('euler', 'rk4'\), got 'midpoint'"):
        model.step(np.zeros(6), np.zeros(4), 0.1, integrator="midpoint")


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_horizon_jacobians_match_the_vectorized_model(
    model: FalconModel, rng: np.random.Generator, random_state: Sampler, integrator: str
) -> None:
    """``discrete_jacobians`` along a horizon (one batch) is ``step_jacobians`` (NumPy) state by state."""
    xs, us = random_state(rng, 8), rng.uniform(-500, 500, (8, 4))
    A_fast, B_fast = model.discrete_jacobians(xs, us, 0.1, integrator=integrator)
    _, A, B = model.step_jacobians(xs, us, 0.1, integrator=integrator)
    np.testing.assert_allclose(A_fast, A, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(B_fast, B, rtol=1e-13, atol=1e-15)
    A_one, B_one = model.discrete_jacobians(xs[0], us[0], 0.1, integrator=integrator)
    np.testing.assert_allclose(A_one, A[0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(B_one, B[0], rtol=1e-13, atol=1e-15)
