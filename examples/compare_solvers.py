"""
Comparing QP backends on the same QPs
=====================================

Every installed QP backend solves the same sequence of QPs, those met along a
closed-loop run of the paper's disturbed Case II: agreement of the first thrust with an
accurate reference (Clarabel at 1e-10), objective gap, constraint residual and solve
time. Then the gap between the LMPC's QP and the nonlinear problem (12) solved by IPOPT,
in cost and in closed-loop MSE.

:func:`lmpc_cvx.experiments.compare.compare` is what ``lmpc-cvx compare`` runs. Each
backend object solves the whole sequence, so the time measured is that of its update
path (the QPs share their structure and only the numbers change).

Run: ``python examples/compare_solvers.py [--scenario paper-case2-disturbed]
[--steps N] [--stride K] [--backends a,b] [--json out.json] [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from lmpc_cvx.experiments.compare import compare, format_compare
from lmpc_cvx.io import write_json_atomic

parser = argparse.ArgumentParser(
    description="Compare every installed QP backend on the same QPs."
)
parser.add_argument("--scenario", default="paper-case2-disturbed")
parser.add_argument(
    "--steps",
    type=int,
    default=None,
    help="steps of the closed loop (default: the scenario's)",
)
parser.add_argument(
    "--stride", type=int, default=3, help="use the QP of every stride-th step"
)
parser.add_argument(
    "--backends",
    default=None,
    help="comma-separated backends (default: every installed one)",
)
parser.add_argument(
    "--json", default=None, help="write the comparison (schema lmpc-cvx/compare/1) here"
)
parser.add_argument(
    "--out",
    default="compare_solvers-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

# %%
# The comparison
# --------------
backends = args.backends.split(",") if args.backends else None
data = compare(args.scenario, backends=backends, steps=args.steps, stride=args.stride)
print(format_compare(data))
if args.json:
    print(f"wrote {write_json_atomic(args.json, data)}")

# %%
# Every backend gives the same first thrust to a fraction of a newton, out of a 500 N
# box; what differs is the time. The ``cvxpy-*`` backends solve the same QPs through
# cvxpy's parameterized problem, whose per-solve overhead dominates at this size.
rows = data["backends"]
names = [r["backend"] for r in rows]
median_us = np.array([r["solve_time_s"]["median"] * 1e6 for r in rows])
worst = np.array(
    [r["u0_max_rel_diff"] if r["u0_max_rel_diff"] is not None else np.nan for r in rows]
)

fig, (ax_time, ax_err) = plt.subplots(1, 2, figsize=(10.0, 3.8))
ax_time.barh(names, median_us, color="tab:blue")
ax_time.set(
    xscale="log",
    xlabel="median solve time [us]",
    title=f"{rows[0]['qps']} QPs of {data['scenario']}",
)
ax_time.invert_yaxis()
ax_err.barh(names, np.maximum(worst, 1e-16), color="tab:red")
ax_err.set(
    xscale="log", xlabel="max |u0 - u0_ref| / r", title="first thrust vs the reference"
)
ax_err.invert_yaxis()
for ax in (ax_time, ax_err):
    ax.grid(True, axis="x", alpha=0.3)
fig.tight_layout()
path = out / "backends.png"
fig.savefig(path)
print(f"wrote {path}")
