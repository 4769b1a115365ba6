"""
Your own constraints: a thrust-rate limit and a keep-out line
=============================================================

The paper's first case (the Falcon on the sine, disturbed) with two constraints of
the user's added to problem (12): every thruster may change its thrust by at most
100 N per 0.1 s step, and the vehicle must stay at ``x >= 0.35 m``, a line behind its
start that the free LMPC's path crosses when it backs up to meet the reference.

The constraints are cvxpy expressions in the variables of (12)
(:mod:`lmpc_cvx.constraints`), so the LMPC solves problem (12) through cvxpy (any
installed cvxpy solver, or the code cvxpygen generates with ``--backend cvxpygen``).
The certification is unchanged: the box (12d) and (12e) on the applied thrust, else
the auxiliary law. Each step's record says whether each constraint held on the plan and
on the applied thrust, and :func:`lmpc_cvx.testing.assert_constraints` checks that it
did at every step whose QP answer was applied.

Run: ``python examples/custom_constraints.py [--steps N] [--backend NAME] [--out DIR]``
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import lmpc_cvx.constraints as lc
from lmpc_cvx import LMPC, simulate
from lmpc_cvx.scenarios import scenario
from lmpc_cvx.testing import assert_constraints

parser = argparse.ArgumentParser(description="A thrust-rate limit and a keep-out line.")
parser.add_argument(
    "--steps", type=int, default=195, help="control steps of 0.1 s (at most 195)"
)
parser.add_argument(
    "--backend",
    default="cvxpy-clarabel",
    help="a cvxpy backend, 'cvxpy:<SOLVER>' or 'cvxpygen' (default: %(default)s)",
)
parser.add_argument(
    "--out",
    default="custom_constraints-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# The constraints
# ---------------
# ``thrust_rate`` is hard and includes the step from the last applied thrust;
# ``half_plane(normal, offset)`` keeps ``normal . (x, y) <= offset`` at stages 1..N
# (here hard too: soft ones, the default, add a slack with an exact L1 penalty instead).
sc = scenario("paper-case1-disturbed")
constraints = [
    lc.thrust_rate(100.0),
    lc.half_plane([-1.0, 0.0], -0.35, soft=False, name="keep_out"),
]
options = sc.controller_options("lmpc")
runs = {
    "free LMPC (DAQP)": LMPC(sc.model, sc.trajectory, "daqp", **options),
    f"constrained LMPC ({args.backend})": LMPC(
        sc.model, sc.trajectory, args.backend, constraints=constraints, **options
    ),
}
results = {}
for label, controller in runs.items():
    result = simulate(
        sc.plant,
        controller,
        sc.trajectory,
        sc.x0,
        args.steps,
        sc.dt,
        sc.disturbance,
        sc.integrator,
    )
    results[label] = result
    rate = np.abs(np.diff(result.thrust, axis=0)).max()
    reasons = Counter(r.fallback_reason for r in result.records if r.status != "ok")
    m = result.mse
    print(
        f"{label:32s} MSE x {m['x']:.4f}  y {m['y']:.4f}  psi {m['psi']:.4f}"
        f"  min x {result.x[:, 0].min():.3f} m  max |du| {rate:.0f} N"
        f"  fallbacks {dict(reasons) or 0}"
    )

# %%
# What the records say
# --------------------
# At every step whose QP answer was applied, both constraints held on the applied thrust
# (a fallback thrust is the auxiliary law's, which knows nothing of them).
constrained = results[f"constrained LMPC ({args.backend})"]
assert_constraints(constrained, constraints)
held = Counter(
    (c.name, c.held_applied)
    for r in constrained.records
    if r.solver is not None and r.solver.constraints
    for c in r.solver.constraints
)
print("steps where each constraint held on the applied thrust:", dict(held))

fig, (ax, ax_u) = plt.subplots(1, 2, figsize=(10.0, 4.0))
n = len(constrained.reference)
ax.plot(
    constrained.reference[:, 0],
    constrained.reference[:, 1],
    color="black",
    lw=0.8,
    label="reference",
)
for label, result in results.items():
    ax.plot(result.x[:, 0], result.x[:, 1], lw=1.2, label=label)
ax.axvspan(-0.2, 0.35, color="tab:red", alpha=0.12, label="keep out (x < 0.35 m)")
ax.set(
    xlabel="x [m]", ylabel="y [m]", title="Paths", xlim=(-0.2, 3.0), ylim=(-0.2, 1.2)
)
ax.grid(True, alpha=0.3)
ax.legend(fontsize=7, loc="lower right")
for label, result in results.items():
    ax_u.plot(result.t[: len(result.thrust)], result.thrust[:, 0], lw=1.0, label=label)
ax_u.set(
    xlabel="t [s]",
    ylabel="thruster 1 [N]",
    title="Thrust (rate-limited: 100 N per step)",
)
ax_u.set_xlim(0.0, 4.0)
ax_u.grid(True, alpha=0.3)
ax_u.legend(fontsize=7)
fig.tight_layout()
path = out / "paths.png"
fig.savefig(path)
print(f"wrote {path}")
