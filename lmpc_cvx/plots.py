"""Figures like the paper's Figs. 2-11: the plane, the states over time, the thrusts.

Needs matplotlib (``pip install "lmpc-cvx[plots]"``). The figures are drawn off-screen,
written as PNG files and forgotten: no screen is needed, and the backend in use (pyplot's,
``MPLBACKEND``'s) and its open figures are left as they are.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import LmpcError
from .sim import SimulationResult
from .thrust import ThrustBox

#: how each controller is drawn (keyword arguments of ``Axes.plot``); the paper draws BSC
#: blue, LMPC red, the reference black. The LMPC and the NMPC reference often agree to a
#: line width, and a dashed line over a solid one hides it: so the NMPC is drawn underneath
#: as a wide pale band (``zorder`` 2) and the LMPC as a thin solid line on top of it
#: (``zorder`` 3). Where they agree the red line runs inside the green band, where they
#: part both are seen. A controller not named here is drawn as :data:`OTHER`.
STYLES: dict[str, dict[str, Any]] = {
    "backstepping": {"color": "tab:blue", "label": "BSC", "lw": 1.2, "zorder": 2.5},
    "lmpc": {"color": "tab:red", "label": "LMPC", "lw": 1.2, "zorder": 3},
    "nmpc": {
        "color": "tab:green",
        "label": "NMPC (IPOPT)",
        "lw": 4.5,
        "alpha": 0.35,
        "solid_capstyle": "butt",
        "zorder": 2,
    },
}
#: the style of a controller that :data:`STYLES` does not name (labelled by its name)
OTHER: dict[str, Any] = {"lw": 1.2, "zorder": 2.5}
#: the reference (the desired path or state): thin, dashed, over the controllers, so that
#: it is seen where a controller tracks it exactly
REFERENCE: dict[str, Any] = {
    "color": "black",
    "label": "desired",
    "lw": 0.9,
    "linestyle": (0, (4, 2)),
    "zorder": 4,
}
#: the plane's axes box [in]: its width by default, then the bounds of its height (a flat
#: path gets a wider y range than its own, a tall one a narrower box)
_PLANE_WIDTH, _PLANE_HEIGHT = 6.4, (2.0, 4.8)


def _figure(**kwargs: Any) -> Any:
    """A matplotlib ``Figure`` that no backend or pyplot knows of (``Figure(**kwargs)``)."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - exercised without matplotlib only
        raise LmpcError('figures need matplotlib: pip install "lmpc-cvx[plots]"') from exc
    return Figure(**kwargs)


class _Offscreen:
    """What the figure code uses of pyplot (``subplots``), making off-screen figures."""

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize: Any = None, **kwargs: Any) -> tuple[Any, Any]:
        fig = _figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, **kwargs)


def _pyplot() -> Any:
    """A stand-in for pyplot whose ``subplots`` makes off-screen figures (:func:`_figure`).

    No backend is chosen nor switched, so none of the caller's open figures is closed.
    """
    _figure()  # matplotlib is there, or LmpcError
    return _Offscreen


def _style(name: str) -> dict[str, Any]:
    return dict(STYLES.get(name) or {**OTHER, "label": name})


def _legend_below(fig: Any, ax: Any) -> Any:
    """The legend of ``ax``'s lines, under the axes of ``fig`` (constrained layout), in one
    row if the figure is wide enough."""
    handles, labels = ax.get_legend_handles_labels()
    # an entry at fontsize 9: its handle and the gaps (about 0.75 in) and 0.075 in a character
    row = sum(0.75 + 0.075 * len(label) for label in labels)
    columns = len(labels) if row <= fig.get_figwidth() - 0.2 else (len(labels) + 1) // 2
    return fig.legend(handles, labels, loc="outside lower center", ncol=max(columns, 1), fontsize=9)


def _plane_box(points: np.ndarray) -> tuple[tuple[float, float], np.ndarray, np.ndarray]:
    """The axes box ``(width, height)`` [in] of the plane and its data limits.

    The box has the aspect of the padded data (equal scales on x and y) within
    :data:`_PLANE_HEIGHT`; where a bound applies, the limits of the short side are widened
    to the box's aspect, so that the path fills the box along its long side.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-9 * max(1.0, float(np.abs(points).max())))
    pad = 0.04 * float(span.max())
    lo, hi = lo - pad, hi + pad
    dx, dy = hi - lo
    width, height = _PLANE_WIDTH, _PLANE_WIDTH * dy / dx
    low, high = _PLANE_HEIGHT
    if height > high:
        width, height = max(high * dx / dy, 0.5 * _PLANE_WIDTH), high
    height = max(height, low)
    grow = np.maximum(np.array([dy * width / height, dx * height / width]) - (hi - lo), 0.0)
    return (width, height), lo - grow / 2, hi + grow / 2


def _plane_figure(results: Mapping[str, SimulationResult], title: str) -> Any:
    """The figure of :func:`plot_plane`."""
    first = next(iter(results.values()))
    points = np.concatenate([first.reference[:, :2], *(res.x[:, :2] for res in results.values())])
    (width, height), lo, hi = _plane_box(points)
    title = _wrapped(title, max(40, int(11 * (width + 0.8))))  # about 11 characters an inch
    fig = _figure(figsize=(width + 0.8, height + 1.35 + 0.2 * title.count("\n")), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(first.reference[:, 0], first.reference[:, 1], **REFERENCE)
    for name, res in results.items():
        ax.plot(res.x[:, 0], res.x[:, 1], **_style(name))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")  # the limits have the box's aspect already
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend_below(fig, ax)
    # the box keeps the data's aspect inside the space that the layout gives it: the figure
    # gives back what the box leaves empty of that space
    fig.draw_without_rendering()
    used = fig.get_tightbbox()  # [in]
    w, h = fig.get_size_inches()
    fig.set_size_inches(min(w, used.width + 0.1), min(h, used.height + 0.1))
    return fig


def plot_plane(results: Mapping[str, SimulationResult], path: str | Path, title: str) -> Path:
    """AUV trajectory in the xoy plane with the desired path (Figs. 2, 5, 8, 10).

    Equal scales on x and y, the figure's size fitted to the path so that it fills the
    axes; the legend under the axes.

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
    return _save(_plane_figure(results, title), path)


def _states_figure(results: Mapping[str, SimulationResult], title: str) -> Any:
    """The figure of :func:`plot_states`."""
    fig = _figure(figsize=(9.6, 7.6), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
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
            ax.plot(first.t, ref_state[:, i], **REFERENCE)
        for name, res in results.items():
            ax.plot(res.t, res.x[:, i], **_style(name))
        ax.set_ylabel(labels[i])
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _legend_below(fig, axes[0, 0])
    fig.suptitle(_wrapped(title, 100), fontsize=10)
    return fig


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
    return _save(_states_figure(results, title), path)


def _thrusts_figure(results: Mapping[str, SimulationResult], title: str, u_max: float | ThrustBox) -> Any:
    """The figure of :func:`plot_thrusts`."""
    n = next(iter(results.values())).thrust.shape[1] if results else 4
    if isinstance(u_max, ThrustBox):
        lower, upper = u_max.lower.tolist(), u_max.upper.tolist()
    else:
        lower, upper = [-float(u_max)] * n, [float(u_max)] * n
    fig = _figure(figsize=(7.2, 1.8 * n + 0.9), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        for name, res in results.items():
            ax.step(res.t[:-1], res.thrust[:, i], where="post", **_style(name))
        for bound in (lower[i], upper[i]):
            ax.axhline(bound, color="gray", lw=0.8, linestyle=":")
        ax.set_ylabel(f"u{i + 1} [N]")
        ax.set_ylim(1.15 * lower[i], 1.15 * upper[i])
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    if results:
        _legend_below(fig, axes[0, 0])
    fig.suptitle(_wrapped(title), fontsize=10)
    return fig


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
    return _save(_thrusts_figure(results, title, u_max), path)


def _save(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically (:func:`lmpc_cvx.io.write_atomic`).

    A figure without a layout engine is laid out by ``tight_layout`` first.
    """
    import io

    from .io import write_atomic

    buffer = io.BytesIO()
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(buffer, format="png", dpi=110)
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
    """A long title on several lines, so that it fits the figure's width; a bracketed group
    (``[100 N, 100 N, 0]``) is not broken."""
    import re
    import textwrap

    kept = re.sub(r"\[[^\]]*\]", lambda m: m.group(0).replace(" ", "\u00a0"), title)
    return "\n".join(textwrap.wrap(kept, width)).replace("\u00a0", " ") or title
