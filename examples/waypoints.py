"""
A custom trajectory from waypoints
==================================

A survey leg with a U-turn, given as twelve timed waypoints, tracked by the saturated
backstepping law and the LMPC on the disturbed Falcon.

:meth:`Trajectory.from_waypoints <lmpc_cvx.Trajectory.from_waypoints>` fits a quintic
interpolating spline (smooth up to the third derivative, as the reference (7)-(10)
needs) and defines it on the waypoints' time span only. The library checks Assumption 1
(the reference keeps moving, so that ``psi_d = atan2(y_d', x_d')`` exists) and the span
before the first step of a run.

Run: ``python examples/waypoints.py [--steps N] [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from lmpc_cvx import (
    LMPC,
    AssumptionViolationError,
    Backstepping,
    FalconModel,
    Trajectory,
    TrajectorySpanError,
    simulate,
)

parser = argparse.ArgumentParser(description="A custom trajectory from waypoints.")
parser.add_argument(
    "--steps", type=int, default=430, help="control steps of 0.1 s (at most 435)"
)
parser.add_argument(
    "--out",
    default="waypoints-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# The waypoints and the spline
# ----------------------------
# One waypoint every 4 s, about 0.5 m/s: east along y = 0, a U-turn of 2.2 m radius,
# back west along y = 4.4 m.
times = np.arange(0.0, 45.0, 4.0)
xy = np.array(
    [
        (0.0, 0.0),
        (2.0, 0.0),
        (4.0, 0.0),
        (6.0, 0.3),
        (7.3, 1.2),
        (7.6, 2.5),
        (7.0, 3.7),
        (5.5, 4.3),
        (3.5, 4.4),
        (1.5, 4.4),
        (-0.5, 4.4),
        (-2.5, 4.4),
    ]
)
trajectory = Trajectory.from_waypoints(times, xy, name="survey")
print(trajectory, "defined on", trajectory.span, "s")
print(
    f"smallest speed on the span: {trajectory.check_speed(*trajectory.span):.3f} m/s"
    " (Assumption 1)"
)

# %%
# Tracking it
# -----------
# The plant has 30 % hydrodynamic error and a [50 N, 50 N, 0] current; it starts 0.5 m
# to the side of the first waypoint. The run must end ``N dt`` before the span does,
# since the controller looks ``N dt = 0.5 s`` ahead.
model = FalconModel()
plant = FalconModel(hydro_error=0.3)
x0 = np.array([0.0, -0.5, 0.0, 0.0, 0.0, 0.0])
disturbance = np.array([50.0, 50.0, 0.0])
controllers = {
    "backstepping-sat": Backstepping(model, trajectory, saturate=True),
    "LMPC": LMPC(model, trajectory, "daqp"),
}
results = {}
for label, controller in controllers.items():
    results[label] = simulate(
        plant,
        controller,
        trajectory,
        x0,
        steps=args.steps,
        dt=0.1,
        disturbance=disturbance,
    )
    m, peak = results[label].mse, results[label].max_abs_thrust
    print(
        f"{label:17s} MSE x {m['x']:.4f}  y {m['y']:.4f}  psi {m['psi']:.4f}"
        f"  max|u| {peak:.0f} N"
    )

fig, (ax, ax_speed) = plt.subplots(
    1, 2, figsize=(10.0, 4.0), gridspec_kw={"width_ratios": [1.6, 1.0]}
)
t = np.linspace(*trajectory.span, 800)
path = trajectory.p(t)
ax.plot(path[:, 0], path[:, 1], color="black", lw=1.0, label="spline")
ax.plot(xy[:, 0], xy[:, 1], "ko", ms=4, label="waypoints")
for label, res in results.items():
    ax.plot(res.x[:, 0], res.x[:, 1], lw=1.2, label=label)
ax.set(xlabel="x [m]", ylabel="y [m]", title="Survey leg with a U-turn")
ax.axis("equal")
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
ax_speed.plot(t, np.linalg.norm(trajectory.dp(t), axis=1), color="black")
ax_speed.set(xlabel="t [s]", ylabel="reference speed ||p'(t)|| [m/s]", ylim=(0.0, 0.8))
ax_speed.grid(True, alpha=0.3)
fig.tight_layout()
path = out / "survey_leg.png"
fig.savefig(path)
print(f"wrote {path}")

# %%
# What is checked before the first step
# -------------------------------------
# A run whose look-ahead leaves the span is refused, naming the first time outside it:
try:
    simulate(plant, LMPC(model, trajectory, "daqp"), trajectory, x0, steps=440, dt=0.1)
except TrajectorySpanError as exc:
    print("TrajectorySpanError:", exc)

# %%
# and so is a reference that stops: a waypoint repeated (a pause at x = 3 m between
# t = 6 s and t = 8 s) makes the spline's speed vanish, where the heading reference of
# eq. (7) is undefined. The whole run is checked, between the sampling times too.
pause_x = [0.0, 1.0, 2.0, 3.0, 3.0, 4.0, 5.0, 6.0]
pause = Trajectory.from_waypoints(
    2.0 * np.arange(8), np.c_[pause_x, np.zeros(8)], name="pause"
)
try:
    simulate(plant, Backstepping(model, pause), pause, x0, steps=100, dt=0.1)
except AssumptionViolationError as exc:
    print("AssumptionViolationError:", exc)
