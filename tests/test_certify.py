"""Certified application: bounds exactly, contraction to a relative 1e-9, else h_sat."""

from __future__ import annotations

import numpy as np
import pytest

from lmpc_cvx.control.certify import CONTRACTION_RTOL, FallbackReason, certify
from lmpc_cvx.formulation import Contraction

U_MAX = np.full(4, 500.0)


def _tol(c: Contraction) -> float:
    return CONTRACTION_RTOL * c.scale(U_MAX)


def test_admissible_thrust_is_applied_unchanged() -> None:
    c = Contraction(g=np.array([1.0, -2.0, 0.5, 0.3]), h_aux=np.array([100.0, 50.0, -20.0, 0.0]))
    u = np.array([0.0, 200.0, -100.0, 10.0])
    assert c.violation(u) < 0
    thrust, reason, repaired = certify(u, c, c.h_aux, U_MAX)
    np.testing.assert_array_equal(thrust, u)
    assert reason is None and not repaired


def test_tiny_excess_with_thrusts_at_bounds_is_projected() -> None:
    """Three thrusts on a bound and a (12e) excess of solver-tolerance size (seen in a run)."""
    g = np.array([0.8, -0.6, 0.4, 0.9])
    h = np.array([500.0, -500.0, 500.0, 120.0])
    u = h + np.array([0.0, 0.0, 0.0, 5e-6])  # g u - g h = 4.5e-6 > tol = 1.35e-6
    c = Contraction(g=g, h_aux=h)
    assert c.violation(u) > _tol(c)
    thrust, reason, repaired = certify(u + np.array([1e-6, -1e-6, 1e-6, 0.0]), c, h, U_MAX)
    assert reason is None and repaired
    assert np.all(np.abs(thrust) <= U_MAX)
    assert c.violation(thrust) <= _tol(c)
    assert np.linalg.norm(thrust - u) < 1e-5


@pytest.mark.parametrize(
    "u, reason",
    [
        (np.array([0.0, 0.0, np.nan, 0.0]), FallbackReason.NON_FINITE),
        (np.zeros(3), FallbackReason.WRONG_SIZE),
        (np.array([0.0, 0.0, 501.0, 0.0]), FallbackReason.BOUNDS),
        (np.array([500.0, 0.0, 0.0, 0.0]), FallbackReason.CONTRACTION),  # far into the forbidden side
    ],
)
def test_bad_candidates_fall_back_to_h_sat(u: np.ndarray, reason: str) -> None:
    c = Contraction(g=np.array([1.0, 0.0, 0.0, 0.0]), h_aux=np.zeros(4))
    thrust, got, repaired = certify(u, c, c.h_aux, U_MAX)
    assert got == reason and not repaired
    np.testing.assert_array_equal(thrust, c.h_aux)


def test_bound_excess_within_tolerance_is_clipped_exactly() -> None:
    thrust, reason, repaired = certify(np.array([500.000001, -500.000001, 0.0, 0.0]), None, np.zeros(4), U_MAX)
    assert reason is None and repaired
    assert np.all(np.abs(thrust) <= U_MAX)


def test_random_small_violations_are_repaired(rng: np.random.Generator) -> None:
    for _ in range(200):
        g = rng.normal(size=4)
        h = np.clip(rng.normal(scale=400, size=4), -500, 500)
        c = Contraction(g=g, h_aux=h)
        u = np.clip(h + rng.normal(scale=1e-4, size=4), -500, 500)
        thrust, reason, _ = certify(u, c, h, U_MAX)
        assert np.all(np.abs(thrust) <= U_MAX)
        assert c.violation(thrust) <= _tol(c)
        if reason is None:
            assert np.linalg.norm(thrust - u) <= np.linalg.norm(h - u) + 1e-9
