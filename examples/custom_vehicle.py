"""
A custom vehicle
================

Define your own vehicle from its numbers, then track a trajectory with the saturated
backstepping law and the LMPC.

The vehicle is an illustrative 120 kg work-class ROV (not a preset): coupled sway-yaw
inertia and damping, five horizontal thrusters (four vectored at +-35 deg and one
lateral tunnel thruster) whose propellers push harder forward (150 N) than in reverse
(-110 N). The QPs are written in the normalized thrusts ``w = (u - c) / r`` of each
thruster's box, so the asymmetric bounds need nothing special.

Run: ``python examples/custom_vehicle.py [--steps N] [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import solvers
from lmpc_cvx import (
    LMPC,
    Backstepping,
    Trajectory,
    VehicleModel,
    VehicleParameters,
    simulate,
    thruster_matrix,
)
from lmpc_cvx.scenarios import falcon_equivalent_R

parser = argparse.ArgumentParser(description="A custom vehicle.")
parser.add_argument("--steps", type=int, default=300, help="control steps of 0.1 s")
parser.add_argument(
    "--out",
    default="custom_vehicle-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# The vehicle
# -----------
# :func:`~lmpc_cvx.thruster_matrix` builds the ``3 x n`` matrix ``B`` from the
# thrusters' positions and directions; :class:`~lmpc_cvx.VehicleParameters` checks every
# number (``M`` symmetric positive definite, ``B`` of rank 3, ``lower < 0 < upper``,
# ...).
angle = np.deg2rad(35.0)
B = thruster_matrix(
    positions=[(0.6, 0.35), (0.6, -0.35), (-0.6, 0.35), (-0.6, -0.35), (0.0, 0.0)],
    angles=[-angle, angle, angle + np.pi, -angle - np.pi, np.pi / 2],
)
params = VehicleParameters(
    name="work-rov",
    M_rigid=np.diag([120.0, 120.0, 25.0]),  # m, m, Iz [kg, kg, kg m^2]
    M_added=[[60.0, 0.0, 0.0], [0.0, 95.0, 4.0], [0.0, 4.0, 12.0]],  # sway-yaw coupled
    D_linear=[[40.0, 0.0, 0.0], [0.0, 65.0, 3.0], [0.0, 2.0, 15.0]],
    D_quadratic=[160.0, 260.0, 35.0],
    B=B,
    thrust_lower=-110.0,  # every thruster [N]
    thrust_upper=150.0,
)
model = VehicleModel(params)  # the controllers' model
# the "real" vehicle: 20 % off in its hydrodynamics
plant = VehicleModel(params, hydro_error=0.2)
print(model, f"tau_max (Proposition 2) = {model.tau_max:.1f} N")

# %%
# The task
# --------
# A 0.4 m/s sinusoid, starting 0.5 m off, against a 20 N current force.
# :func:`~lmpc_cvx.scenarios.falcon_equivalent_R` gives the thrust weight ``R`` that
# weighs the normalized thrusts as the paper weighs the Falcon's
# (``diag(r) R diag(r) = 25 I``).
trajectory = Trajectory.sine(speed=0.4, amplitude=1.5, omega=0.3)
x0 = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
disturbance = np.array([20.0, -20.0, 0.0])
R = falcon_equivalent_R(model)

backend = solvers.available_backends()[0]
controllers = {
    "backstepping-sat": Backstepping(model, trajectory, saturate=True),
    f"LMPC [{backend}]": LMPC(model, trajectory, backend, R=R),
}
results = {}
print(
    f"{'controller':18s} {'MSE x':>8s} {'MSE y':>8s} {'MSE psi':>8s}"
    f" {'fallbacks':>9s}  thrust range [N]"
)
for label, controller in controllers.items():
    result = simulate(
        plant,
        controller,
        trajectory,
        x0,
        steps=args.steps,
        dt=0.1,
        disturbance=disturbance,
    )
    results[label] = result
    m = result.mse
    inside = np.all(
        (result.thrust >= plant.thrust_lower) & (result.thrust <= plant.thrust_upper)
    )
    assert inside, "every applied thrust is inside its thruster's bounds"
    span = f"{result.thrust.min():.1f} .. {result.thrust.max():.1f}"
    print(
        f"{label:18s} {m['x']:8.4f} {m['y']:8.4f} {m['psi']:8.4f}"
        f" {sum(result.fallbacks.values()):9d}  {span}"
    )

# every LMPC step satisfied the contraction constraint (12e)
assert all(
    r.solver is not None and r.solver.contraction_satisfied for r in result.records
)

# %%
# The thrusts against their asymmetric bounds
# -------------------------------------------
# The LMPC uses the whole box, the larger forward side included; the saturated law,
# which allocates by the pseudoinverse, stays well inside it.
fig, axes = plt.subplots(params.n_thrusters, 1, figsize=(7.0, 7.0), sharex=True)
for i, ax in enumerate(axes):
    for label, res in results.items():
        ax.step(res.t[:-1], res.thrust[:, i], where="post", lw=1.0, label=label)
    for bound in (plant.thrust_lower[i], plant.thrust_upper[i]):
        ax.axhline(bound, color="gray", lw=0.8, linestyle=":")
    ax.set_ylabel(f"u{i + 1} [N]")
    ax.grid(True, alpha=0.3)
axes[0].legend(fontsize=8, ncol=2)
axes[-1].set_xlabel("t [s]")
fig.tight_layout()
path = out / "thrusts.png"
fig.savefig(path)
print(f"wrote {path}")
