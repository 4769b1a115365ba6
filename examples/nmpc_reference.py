"""
The nonlinear MPC reference
===========================

The LMPC solves problem (12) as one QP per step, linearized along the backstepping warm
start. :class:`~lmpc_cvx.control.nmpc.NMPC` solves the same problem (12), the same cost
(12a), bounds (12d) and contraction constraint (12e), on the nonlinear model, as an NLP
with CasADi (IPOPT, or CasADi's ``sqpmethod`` as a cross-check). It is the yardstick of
the linearization: how much the LMPC gives up, and how much faster it is.

Both take their options of (12) from one :class:`~lmpc_cvx.HorizonSettings`. The NMPC
needs CasADi (``pip install "lmpc-cvx[nmpc]"``).

Run: ``python examples/nmpc_reference.py [--steps N] [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from lmpc_cvx import LMPC, HorizonSettings, run_scenario, scenario
from lmpc_cvx.control.nmpc import NMPC
from lmpc_cvx.formulation import horizon_cost

parser = argparse.ArgumentParser(description="The nonlinear MPC reference.")
parser.add_argument(
    "--steps",
    type=int,
    default=None,
    help="steps of the closed loops (default: the scenario's)",
)
parser.add_argument(
    "--out",
    default="nmpc_reference-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# Three controllers on the disturbed Case I
# -----------------------------------------
# The scenario carries the plant, the reference, the initial state, the disturbance and
# the controllers' settings (the paper's ``N = 5``, ``dt = 0.1 s``).
sc = scenario("paper-case1-disturbed")
runs = {
    "LMPC (DAQP)": run_scenario(sc, "lmpc", backend="daqp", steps=args.steps),
    "NMPC (IPOPT)": run_scenario(sc, "nmpc", steps=args.steps),
    "NMPC (sqpmethod)": run_scenario(sc, "nmpc", method="sqpmethod", steps=args.steps),
}
print(
    f"{'controller':17s} {'MSE x':>8s} {'MSE y':>8s} {'MSE psi':>8s}"
    f" {'median step':>12s} {'iterations':>10s}"
)
for label, run in runs.items():
    m = run.mse
    step_us = 1e6 * float(np.median(run.step_times()[1:]))
    iterations = np.median(
        [
            r.solver.iterations
            for r in run.records
            if r.solver and r.solver.iterations is not None
        ]
    )
    print(
        f"{label:17s} {m['x']:8.4f} {m['y']:8.4f} {m['psi']:8.4f}"
        f" {step_us:9.0f} us {iterations:10.1f}"
    )

# %%
# One step, seen from inside
# --------------------------
# From the same measured state, a longer horizon (``N = 20``, 2 s) makes the plans
# visible. The LMPC's plan is the linearized prediction along its QP solution; rolled
# out on the nonlinear model, its thrusts give the path the vehicle would follow; the
# NMPC's plan is the nonlinear optimum.
settings = HorizonSettings(horizon=20, dt=0.1)
k = min(40, runs["NMPC (IPOPT)"].steps)  # 4 s into the run
t, x = float(runs["NMPC (IPOPT)"].t[k]), runs["NMPC (IPOPT)"].x[k]
lmpc = LMPC(sc.model, sc.trajectory, "daqp", settings=settings)
nmpc = NMPC(sc.model, sc.trajectory, settings=settings)
u_lmpc, record_lmpc = lmpc.control(t, x)
u_nmpc, record_nmpc = nmpc.control(t, x)
print("first thrust [N]  LMPC:", np.round(u_lmpc, 1), " NMPC:", np.round(u_nmpc, 1))
print(
    "contraction (12e) satisfied:",
    record_lmpc.solver.contraction_satisfied,
    record_nmpc.solver.contraction_satisfied,
)

rolled = [x]
for u in lmpc.plan.thrusts:
    rolled.append(sc.model.step(rolled[-1], u, settings.dt))
rolled = np.array(rolled)
x_ref = lmpc.reference(t).state
cost = {
    "LMPC plan": horizon_cost(
        sc.model,
        x,
        lmpc.plan.thrusts,
        x_ref,
        lmpc.weights,
        settings.dt,
        settings.integrator,
    ),
    "NMPC plan": horizon_cost(
        sc.model,
        x,
        nmpc.plan.thrusts,
        x_ref,
        nmpc.weights,
        settings.dt,
        settings.integrator,
    ),
}
gap = cost["LMPC plan"] / cost["NMPC plan"] - 1.0
print(
    f"nonlinear cost (12a) of the plans: LMPC {cost['LMPC plan']:.2f},"
    f" NMPC {cost['NMPC plan']:.2f} ({gap:+.2e})"
)

fig, (ax, ax_u) = plt.subplots(1, 2, figsize=(10.0, 4.0))
ax.plot(x_ref[:, 0], x_ref[:, 1], "k-", lw=1.0, label="reference")
ax.plot(
    lmpc.plan.states[:, 0],
    lmpc.plan.states[:, 1],
    "o-",
    ms=3,
    label="LMPC plan (linearized)",
)
ax.plot(rolled[:, 0], rolled[:, 1], "--", label="LMPC thrusts, nonlinear model")
ax.plot(
    nmpc.plan.states[:, 0],
    nmpc.plan.states[:, 1],
    "s-",
    ms=3,
    mfc="none",
    label="NMPC plan",
)
ax.set(xlabel="x [m]", ylabel="y [m]", title=f"Plans over 2 s from t = {t:.1f} s")
ax.axis("equal")
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
for i in range(lmpc.plan.thrusts.shape[1]):
    (line,) = ax_u.step(
        lmpc.plan.t[:-1],
        lmpc.plan.thrusts[:, i],
        where="post",
        lw=1.0,
        label=f"u{i + 1} LMPC",
    )
    ax_u.step(
        nmpc.plan.t[:-1],
        nmpc.plan.thrusts[:, i],
        where="post",
        lw=1.0,
        ls="--",
        color=line.get_color(),
    )
ax_u.set(xlabel="t [s]", ylabel="planned thrust [N] (dashed: NMPC)", ylim=(-550, 550))
ax_u.grid(True, alpha=0.3)
ax_u.legend(fontsize=8, ncol=2)
fig.tight_layout()
path = out / "plans.png"
fig.savefig(path)
print(f"wrote {path}")
