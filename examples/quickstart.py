"""
Quick start
===========

Backstepping against the LMPC on the paper's disturbed Case I, by import.

The controllers use the nominal Falcon; the plant has 30 % hydrodynamic error and a
constant body-frame force of [100 N, 100 N, 0] (the paper's Section V-C, Table I).

Run: ``python examples/quickstart.py [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import solvers
from lmpc_cvx import LMPC, Backstepping, FalconModel, Trajectory, simulate
from lmpc_cvx.plots import errors_over_time

parser = argparse.ArgumentParser(description="Backstepping against the LMPC.")
parser.add_argument(
    "--out",
    default="quickstart-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# The vehicle, the reference and the two controllers
# ---------------------------------------------------
# ``Trajectory.sine()`` is Case I, ``x_d = 0.5 t``, ``y_d = sin(0.5 t)``; the heading
# and the body-frame velocities of the reference follow from eq. (7).
model = FalconModel()
plant = FalconModel(hydro_error=0.3)
disturbance = np.array([100.0, 100.0, 0.0])
trajectory = Trajectory.sine()
x0 = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])

backend = solvers.available_backends()[0]  # the fastest installed QP backend
controllers = {
    "backstepping": Backstepping(model, trajectory),
    f"LMPC [{backend}]": LMPC(model, trajectory, backend=backend, horizon=5, dt=0.1),
}

# %%
# The closed loop
# ---------------
# :func:`~lmpc_cvx.simulate` runs 195 steps of 0.1 s (t = 0 .. 19.4 s) and returns a
# :class:`~lmpc_cvx.SimulationResult` with the states, the thrusts and a record of
# each step.
results = {}
print(
    f"{'controller':22s} {'MSE x':>8s} {'MSE y':>8s} {'MSE psi':>8s}"
    f" {'max|u| [N]':>10s} {'ms/step':>8s}"
)
for label, controller in controllers.items():
    result = simulate(
        plant, controller, trajectory, x0, steps=195, dt=0.1, disturbance=disturbance
    )
    results[label] = result
    m = result.mse
    ms = 1e3 * float(np.median(result.step_times()))
    print(
        f"{label:22s} {m['x']:8.4f} {m['y']:8.4f} {m['psi']:8.4f}"
        f" {result.max_abs_thrust:10.1f} {ms:8.2f}"
    )

# %%
# What one step did
# -----------------
# Each step's :class:`~lmpc_cvx.StepRecord` tells the solver's status, the time of each
# phase of Algorithm 1 and the margin of the contraction constraint (12e).
record = result.records[10]
print(
    "step 10 of the LMPC:",
    record.status,
    {k: f"{v * 1e6:.0f} us" for k, v in record.phases_s.items()},
)
print(
    "contraction margin g(u - h_sat) / scale =",
    f"{record.solver.contraction_margin:.3g}",
    "(<= 0 is certified)",
)
print("fallbacks by reason:", result.fallbacks or "none")

# %%
# The position error over time
# ----------------------------
fig, ax = plt.subplots(figsize=(7.0, 3.2))
for label, res in results.items():
    err = errors_over_time(res)
    ax.plot(res.t, np.hypot(err[:, 0], err[:, 1]), label=label)
ax.set(
    xlabel="t [s]", ylabel="position error [m]", yscale="log", title="Disturbed Case I"
)
ax.grid(True, alpha=0.3)
ax.legend()
fig.tight_layout()
path = out / "position_error.png"
fig.savefig(path)
print(f"wrote {path}")
