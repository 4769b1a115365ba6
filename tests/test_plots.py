"""The figures of ``lmpc_cvx.plots`` (Figs. 2-11): what a reader needs to see in them.

The controllers' lines are told apart where they overlap, the legends cover no data, the
path in the plane fills its axes, and drawing leaves the caller's matplotlib state alone.
The runs are synthetic (the shapes of Cases I and II), so no closed loop is run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lmpc_cvx import plots
from lmpc_cvx.sim import SimulationResult

pytest.importorskip("matplotlib", reason="figures need matplotlib: pip install 'lmpc-cvx[plots]'")


def _run(controller: str, path: np.ndarray, offset: float) -> SimulationResult:
    """A run of ``controller`` whose positions are ``path`` shifted by ``offset`` in y."""
    steps = len(path) - 1
    x = np.zeros((steps + 1, 6))
    x[:, :2] = path
    x[:, 1] += offset
    reference = np.zeros((steps + 1, 3))
    reference[:, :2] = path
    return SimulationResult(
        scenario=None,
        controller=controller,
        backend=None,
        dt=0.1,
        integrator="rk4",
        t=0.1 * np.arange(steps + 1),
        x=x,
        thrust=np.zeros((steps, 4)),
        reference=reference,
        records=[],
        mse={"x": 0.0, "y": 0.0, "psi": 0.0},
        max_abs_thrust=0.0,
    )


def _results(shape: str) -> dict[str, SimulationResult]:
    t = np.linspace(0.0, 19.5, 196)
    if shape == "sine":  # Case I: 9.75 m by 2 m
        path = np.c_[0.5 * t, np.sin(0.5 * t)]
    else:  # Case II: the figure eight, 2 m by 2 m
        path = np.c_[-np.sin(0.5 * t), np.sin(0.25 * t)]
    # the LMPC and the NMPC on the same line, as they are in the paper's cases
    return {
        "backstepping": _run("backstepping", path, 0.15),
        "lmpc": _run("lmpc", path, 0.0),
        "nmpc": _run("nmpc", path, 0.0),
    }


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The figures that the plot functions write, kept instead of written."""
    figures: list[Any] = []

    def keep(fig: Any, path: str | Path) -> Path:
        figures.append(fig)
        return Path(path)

    monkeypatch.setattr(plots, "_save", keep)
    return figures


def _draw_all(shape: str, figures: list[Any]) -> list[Any]:
    results = _results(shape)
    plots.plot_plane(results, "plane.png", "Fig. 2. Case I: sinusoidal trajectory (43), nominal plant")
    plots.plot_states(results, "states.png", "Fig. 3. Case I: sinusoidal trajectory (43), nominal plant")
    plots.plot_thrusts(results, "thrusts.png", "Fig. 4. Case I: sinusoidal trajectory (43), nominal plant", 500.0)
    for fig in figures:
        fig.draw_without_rendering()  # the layout and the aspect are applied when drawn
    return figures


@pytest.mark.parametrize("shape", ["sine", "eight"])
def test_the_path_in_the_plane_fills_its_axes_at_equal_scales(shape: str, drawn: list[Any]) -> None:
    results = _results(shape)
    plots.plot_plane(results, "plane.png", "Fig. 2. Case I: sinusoidal trajectory (43), nominal plant")
    (fig,) = drawn
    fig.draw_without_rendering()
    (ax,) = fig.axes
    assert ax.get_aspect() == 1.0  # one metre is as long on x as on y
    box = ax.get_window_extent()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert box.width / box.height == pytest.approx((x1 - x0) / (y1 - y0), rel=0.02)
    points = np.concatenate([res.x[:, :2] for res in results.values()])
    # the data's extent over the axes' range, in each direction: the frame is not mostly empty
    assert np.ptp(points[:, 0]) / (x1 - x0) >= 0.55
    assert np.ptp(points[:, 1]) / (y1 - y0) >= 0.55


@pytest.mark.parametrize("shape", ["sine", "eight"])
def test_no_legend_covers_an_axes(shape: str, drawn: list[Any]) -> None:
    """Every legend is outside every axes (Fig. 10's covered the trajectories)."""
    for fig in _draw_all(shape, drawn):
        legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
        assert legends, "a figure of several controllers has a legend"
        for legend in legends:
            assert {text.get_text() for text in legend.get_texts()} >= {"BSC", "LMPC", "NMPC (IPOPT)"}
            box = legend.get_window_extent()
            assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1  # inside the figure, not cut
            for ax in fig.axes:
                assert not box.overlaps(ax.get_window_extent()), ax.get_ylabel()


def test_the_lmpc_line_is_seen_where_it_lies_on_the_nmpc_line(drawn: list[Any]) -> None:
    """The NMPC underneath as a wider, paler line, the LMPC on top, in every figure."""
    for fig in _draw_all("sine", drawn):
        for ax in fig.axes:
            lines = {line.get_label(): line for line in ax.get_lines()}
            lmpc, nmpc = lines["LMPC"], lines["NMPC (IPOPT)"]
            assert lmpc.get_zorder() > nmpc.get_zorder()
            assert lmpc.get_linestyle() == "-"  # solid: a dashed line over it no longer hides it
            assert nmpc.get_linewidth() >= 2.5 * lmpc.get_linewidth()
            assert (nmpc.get_alpha() or 1.0) < 0.6
            if "desired" in lines:  # the plane (the states only with a scenario to draw it of)
                assert lines["desired"].get_zorder() > lmpc.get_zorder()  # the reference is seen too


def test_drawing_leaves_the_backend_and_the_open_figures_alone(tmp_path: Path) -> None:
    import matplotlib
    import matplotlib.pyplot as plt

    previous = matplotlib.get_backend()
    plt.switch_backend("svg")
    try:
        mine = plt.figure()
        plots.plot_plane(_results("eight"), tmp_path / "plane.png", "Fig. 5")
        plots.plot_states(_results("eight"), tmp_path / "states.png", "Fig. 6")
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == [mine.number]  # still open, and no figure of ours left over
        assert (tmp_path / "plane.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        plt.close("all")
        plt.switch_backend(previous)
