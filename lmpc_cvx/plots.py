"""Figures like the paper's Figs. 2-11: the plane, the states over time, the thrusts.

Needs matplotlib (``pip install "lmpc-cvx[plots]"``); the Agg backend is used, so no
screen is required.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import LmpcError
from .sim import SimulationResult
from .thrust import ThrustBox

#: line style per controller: the paper draws BSC blue, LMPC red, the reference black
STYLES = {
    "backstepping": {"color": "tab:blue", "label": "BSC"},
    "lmpc": {"color": "tab:red", "label": "LMPC"},
    "nmpc": {"color": "tab:green", "label": "NMPC (IPOPT)", "linestyle": "--"},
}


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - exercised without matplotlib only
        raise LmpcError('figures need matplotlib: pip install "lmpc-cvx[plots]"') from exc
    return plt


def _style(name: str) -> dict[str, str]:
    return dict(STYLES.get(name, {"label": name}))


def plot_plane(results: Mapping[str, SimulationResult], path: str | Path, title: str) -> Path:
    """AUV trajectory in the xoy plane with the desired path (Figs. 2, 5, 8, 10).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Controller name -> its run (same scenario).
    path : str or Path
        The PNG file, written atomically.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    first = next(iter(results.values()))
    ax.plot(first.reference[:, 0], first.reference[:, 1], color="black", lw=1.2, label="desired")
    for name, res in results.items():
        ax.plot(res.x[:, 0], res.x[:, 1], lw=1.2, **_style(name))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(_wrapped(title), fontsize=10)
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_states(results: Mapping[str, SimulationResult], path: str | Path, title: str) -> Path:
    """The six states over time with the reference (Figs. 3, 6, 9, 11).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Controller name -> its run (same scenario).
    path : str or Path
        The PNG file, written atomically.
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(9.6, 7.2), sharex=True)
    first = next(iter(results.values()))
    labels = ["x [m]", "y [m]", "psi [rad]", "u [m/s]", "v [m/s]", "r [rad/s]"]
    from .reference import augmented_reference
    from .scenarios import scenario

    ref_state = None
    if first.scenario is not None:
        sc = scenario(first.scenario)
        ref_state = augmented_reference(sc.model, sc.trajectory, first.t).state
    for i, ax in enumerate(axes.T.ravel()):
        if ref_state is not None:
            ax.plot(first.t, ref_state[:, i], color="black", lw=1.0, label="desired")
        for name, res in results.items():
            ax.plot(res.t, res.x[:, i], lw=1.1, **_style(name))
        ax.set_ylabel(labels[i])
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(_wrapped(title), fontsize=10)
    return _save(fig, path)


def plot_thrusts(
    results: Mapping[str, SimulationResult], path: str | Path, title: str, u_max: float | ThrustBox
) -> Path:
    """Each thruster's force with its bounds (Figs. 4, 7), one panel per thruster.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Controller name -> its run (same scenario).
    path : str or Path
        The PNG file, written atomically.
    title : str
        The figure's title.
    u_max : float or ThrustBox
        The thrust bound drawn [N]: ``+-u_max``, or a box's per-thruster bounds.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _pyplot()
    n = next(iter(results.values())).thrust.shape[1] if results else 4
    if isinstance(u_max, ThrustBox):
        lower, upper = u_max.lower.tolist(), u_max.upper.tolist()
    else:
        lower, upper = [-float(u_max)] * n, [float(u_max)] * n
    fig, axes = plt.subplots(n, 1, figsize=(7.2, 1.8 * n), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        for name, res in results.items():
            ax.step(res.t[:-1], res.thrust[:, i], where="post", lw=1.0, **_style(name))
        for bound in (lower[i], upper[i]):
            ax.axhline(bound, color="gray", lw=0.8, linestyle=":")
        ax.set_ylabel(f"u{i + 1} [N]")
        ax.set_ylim(1.15 * lower[i], 1.15 * upper[i])
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8, ncol=3)
    fig.suptitle(_wrapped(title), fontsize=10)
    return _save(fig, path)


def _save(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically (:func:`lmpc_cvx.io.write_atomic`) and close it."""
    import io

    import matplotlib.pyplot as plt

    from .io import write_atomic

    buffer = io.BytesIO()
    try:
        fig.tight_layout()
        fig.savefig(buffer, format="png", dpi=110)
    finally:
        plt.close(fig)
    write_atomic(path, buffer.getvalue())
    return Path(path)


def errors_over_time(result: SimulationResult) -> np.ndarray:
    """``eta - eta_d`` with the heading wrapped, shape ``(steps + 1, 3)``.

    Parameters
    ----------
    result : SimulationResult
        The run.

    Returns
    -------
    ndarray
        The tracking error at each time.
    """
    from .model import wrap_angle

    err = result.x[:, :3] - result.reference
    err[:, 2] = wrap_angle(err[:, 2])
    return err


def _wrapped(title: str, width: int = 70) -> str:
    """A long title on several lines, so that it fits the figure's width."""
    import textwrap

    return "\n".join(textwrap.wrap(title, width)) or title
