"""
The theory as numbers
=====================

:mod:`lmpc_cvx.theory` evaluates the chain of bounds of the paper's Section IV for a
given vehicle, reference and pair of gains: Proposition 1 (the bounds (11) of the
augmented reference), Proposition 2 (``tau_max``), Lemma 1 and Theorem 1 (condition (36)
and the guaranteed region (42)). Two steps of the printed derivation are corrected (see
:doc:`/theory`); ``printed=True`` gives the formulas as printed, for comparison. This
example shows both corrections at work.

Run: ``python examples/theory_tools.py [--out DIR]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from lmpc_cvx import Backstepping, FalconModel, Trajectory, run_scenario, simulate
from lmpc_cvx.theory import (
    force_limit,
    format_region,
    reference_bounds,
    region_of_attraction,
    transient_factor,
)

parser = argparse.ArgumentParser(description="The theory as numbers.")
parser.add_argument(
    "--out",
    default="theory_tools-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

model = FalconModel()

# %%
# Proposition 1: the bound of ``psi_d''``
# ---------------------------------------
# On the parabola ``p(t) = (0.1 t, 0.05 t^2)``, ``||p'||_inf = 0.1`` on ``[0, 1]``,
# ``p'' = (0, 0.1)`` and ``p''' = 0``. The bound (11c) as printed is
# ``max(p2, 2 p1^2 p2^2 / p1_lo^2) = 0.1``, but ``|psi_d''|`` reaches 0.65: as printed,
# (11c) is not an upper bound. The corrected bound holds.
parabola = Trajectory.from_callables(  # each callable takes a time or an array of times
    lambda t: np.stack([0.1 * np.asarray(t), 0.05 * np.asarray(t) ** 2], axis=-1),
    lambda t: np.stack(
        [np.full_like(t, 0.1, dtype=float), 0.1 * np.asarray(t)], axis=-1
    ),
    lambda t: np.stack(
        [np.zeros_like(t, dtype=float), np.full_like(t, 0.1, dtype=float)], axis=-1
    ),
    lambda t: np.stack([np.zeros_like(t, dtype=float)] * 2, axis=-1),
    name="parabola",
)
for printed in (True, False):
    b = reference_bounds(parabola, 0.0, 1.0, printed=printed)
    label = "as printed" if printed else "corrected "
    bound, peak = b.eta_d2_bar, b.eta_d2_max
    print(
        f"{label}: eta_d2_bar = {bound:.4f},"
        f" sampled max ||eta_d''||_inf = {peak:.4f}, bound holds: {b.dominates}"
    )

# %%
# Proposition 2 and Theorem 1 on the paper's Case I
# -------------------------------------------------
# ``tau_max = u_max / ||B^+||_inf`` is the largest generalized force that the
# pseudoinverse allocates inside the box. With the paper's gains ``Kp = Kd = I`` the
# bound (39) exceeds it already at ``||gamma(0)|| = 0``: the guaranteed region is empty,
# although the unsaturated law (23) tracks Case I from the paper's initial state with
# less than half of ``u_max``. The region is sufficient, not necessary.
print(f"tau_max = {force_limit(model):.1f} N")
case1 = region_of_attraction(model, Trajectory.sine(), 1.0, 1.0, span=(0.0, 19.5))
print(
    f"Case I: lhs of (36) at gamma(0) = 0 is {case1.at_zero.lhs:.1f} N,"
    f" empty region: {case1.empty}"
)
bsc = run_scenario("paper-case1", "backstepping")
print(
    f"backstepping on Case I: largest thrust {bsc.max_abs_thrust:.1f} N"
    f" of u_max = {model.u_max:.0f} N"
)

# %%
# On a reference ten times slower the region is not empty. Corrected and as printed:
slow = Trajectory.sine(speed=0.05, amplitude=1.0, omega=0.05)
span = (0.0, 40.0)
roa = region_of_attraction(model, slow, 1.0, 1.0, span=span)
roa_printed = region_of_attraction(model, slow, 1.0, 1.0, span=span, printed=True)
print(format_region(roa, printed=roa_printed))

# %%
# Eq. (31): ``||gamma(t)||`` does not stay below ``||gamma(0)||``
# ----------------------------------------------------------------
# The paper concludes ``||gamma(t)||_2 <= ||gamma(0)||_2`` from ``V2`` non-increasing,
# which holds only if ``diag(Kp, M)`` is a multiple of the identity. Start on the
# reference with a sway-speed error only (``eta~(0) = 0``, ``s(0) != 0``) at the radius
# (42) as printed, and close the loop with the unsaturated law (23) on the nominal
# model: ``||gamma(t)||`` more than doubles. It stays below ``kappa ||gamma(0)||``
# (``kappa = sqrt(m_max / m_min)`` here), the corrected bound.
law = Backstepping(model, slow)
sway = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
x0 = law.reference(0.0).state + roa_printed.radius * sway
run = simulate(model, law, slow, x0, steps=1000, dt=0.02, integrator="rk4")  # 20 s
terms = law.terms(run.x, run.t)
gamma = np.linalg.norm(np.concatenate((terms.eta_tilde, terms.s), axis=1), axis=1)
kappa = transient_factor(model, 1.0)
ratio = gamma / gamma[0]
print(
    f"max ||gamma(t)|| / ||gamma(0)|| = {ratio.max():.2f}"
    f" at t = {run.t[ratio.argmax()]:.2f} s; kappa = {kappa:.2f}"
)

fig, ax = plt.subplots(figsize=(7.0, 3.4))
ax.plot(run.t, ratio, label="||gamma(t)|| / ||gamma(0)||")
ax.axhline(1.0, color="tab:red", ls="--", label="(31) as printed")
ax.axhline(kappa, color="tab:green", ls="--", label="kappa, corrected")
ax.set(xlabel="t [s]", ylabel="ratio", xlim=(0.0, 20.0), ylim=(0.0, 1.1 * kappa))
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
fig.tight_layout()
path = out / "gamma_ratio.png"
fig.savefig(path)
print(f"wrote {path}")
