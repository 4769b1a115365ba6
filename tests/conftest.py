"""Shared fixtures; and the installed packages under test, not the source tree beside the tests."""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent


def _test_the_installed_packages() -> None:
    """Take the repository's root off ``sys.path`` when ``lmpc_cvx`` and ``solvers`` are installed.

    ``python -m pytest`` puts the working directory first on ``sys.path`` (and pytest the root of
    the ``tests`` package), so the source tree would shadow what ``pip install`` installed: the
    tests would not test the installation, and Numba would build a second cache for the tree.
    Without an installation (a bare checkout), or with the tree on ``PYTHONPATH``, the tree is
    the one under test.
    """
    given = {Path(p).resolve() for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p}
    if "lmpc_cvx" in sys.modules or _ROOT in given:  # a tree asked for by PYTHONPATH is the one under test
        return
    saved = sys.path[:]
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT]
    importlib.invalidate_caches()
    if importlib.util.find_spec("lmpc_cvx") is None or importlib.util.find_spec("solvers") is None:
        sys.path[:] = saved


_test_the_installed_packages()
# The suite tests CasADi's HPIPM library unless a run names another (LMPC_CVX_HPIPM_DIR): a faster
# BLASFEO installed in the user's cache (`lmpc-cvx hpipm-library install`) is tested by its own
# tests (tests/solvers/test_hpipm_blasfeo.py), so that the rest of the suite gives the same answers
# on every machine.
if not os.environ.get("LMPC_CVX_HPIPM_DIR"):  # unset or empty: the installed folder would be used
    os.environ["LMPC_CVX_HPIPM_DIR"] = "casadi"

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lmpc_cvx import FalconModel, Trajectory  # noqa: E402


@pytest.fixture
def model() -> FalconModel:
    return FalconModel()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20180701)


def sample_state(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """States away from the kinks of |surge|, |sway|, |r| at zero (D(v) is not smooth there)."""
    shape = (6,) if n is None else (n, 6)
    x = rng.uniform(-1.0, 1.0, shape) * np.array([3.0, 3.0, np.pi, 1.0, 0.5, 0.5])
    vel = x[..., 3:]
    x[..., 3:] = np.sign(vel) * (np.abs(vel) + 0.05)
    return x


@pytest.fixture
def random_state() -> Callable[..., np.ndarray]:
    """The state sampler ``sample_state(rng, n=None)``: one state ``(6,)`` or a batch ``(n, 6)``."""
    return sample_state


TRAJECTORIES = {
    "sine": Trajectory.sine,
    "figure-eight": Trajectory.figure_eight,
}


def make_circle(radius: float = 2.0, rate: float = 0.3) -> Trajectory:
    """A user-defined circle given by scalar-only callables; its heading turns through +-pi."""
    a, w = radius, rate
    return Trajectory.from_callables(
        lambda t: np.array([a * np.cos(w * t), a * np.sin(w * t)]),
        lambda t: np.array([-a * w * np.sin(w * t), a * w * np.cos(w * t)]),
        lambda t: np.array([-a * w**2 * np.cos(w * t), -a * w**2 * np.sin(w * t)]),
        lambda t: np.array([a * w**3 * np.sin(w * t), -a * w**3 * np.cos(w * t)]),
        name="circle",
    )


@pytest.fixture
def circle() -> Callable[..., Trajectory]:
    """The circle factory ``make_circle(radius=2.0, rate=0.3)``."""
    return make_circle
