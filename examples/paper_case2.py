"""
The paper's Case II: Figs. 5-7, 10-11 and Table II
==================================================

The figure-eight reference (44), ``x_d = -sin(0.5 t)``, ``y_d = sin(0.25 t)``, tracked
by the backstepping law (23), the LMPC (one QP per step) and the nonlinear MPC reference
(IPOPT on the same problem (12)): first on the nominal plant (Figs. 5-7), then on the
plant with 30 % hydrodynamic error and a [100 N, 100 N, 0] current (Figs. 10-11,
Table II).

:func:`lmpc_cvx.experiments.reproduce.reproduce` is what ``lmpc-cvx reproduce`` runs: it
writes every run as JSON, the figures as PNG files and the tables next to the values the
paper prints.
Here it runs the two Case II scenarios and writes all of it into ``--out``.

Run: ``python examples/paper_case2.py [--steps N] [--out DIR] [--no-figures]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt

from lmpc_cvx.experiments.reproduce import reproduce

parser = argparse.ArgumentParser(
    description="The paper's Case II: Figs. 5-7, 10-11 and Table II."
)
parser.add_argument(
    "--steps",
    type=int,
    default=None,
    help="steps of every run (default: the paper's 295)",
)
parser.add_argument(
    "--out",
    default="paper_case2-figures",
    help="write the runs, figures and tables here (default: %(default)s)",
)
parser.add_argument(
    "--no-figures", action="store_true", help="only the runs and the tables"
)
args = parser.parse_args()
out = Path(args.out)

# %%
# Run the scenarios, print the tables
# -----------------------------------
# The backstepping column of Table II is reproduced to every printed digit; the LMPC
# improves on the paper's LMPC (fmincon-SQP on the nonlinear model) and stays within a
# few percent of the nonlinear reference.
data = reproduce(
    out,
    scenarios=["paper-case2", "paper-case2-disturbed"],
    nmpc=True,
    figures=not args.no_figures,
    steps=args.steps,
    progress=False,
)
disturbed = data["scenarios"]["paper-case2-disturbed"]["controllers"]
print(
    "max |u| [N]:",
    {name: round(run["max_abs_thrust"], 1) for name, run in disturbed.items()},
)
print("fallbacks:", {name: run["fallbacks"] for name, run in disturbed.items()})


# %%
# The figures
# -----------
# The files ``reproduce`` wrote, shown as they are.
def show(path: Path) -> None:
    """Show a PNG file as a figure, one image pixel per figure pixel."""
    image = plt.imread(path)
    fig = plt.figure(figsize=(image.shape[1] / 100, image.shape[0] / 100), dpi=100)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(image)
    ax.set_axis_off()


# sphinx_gallery_multi_image = "single"
for name in data.get("figures", []):
    print(out / name)
    show(out / name)

# %%
# Fig. 5 is the path in the plane, Fig. 6 the six states over time, Fig. 7 each
# thruster's force against its bound of 500 N; Figs. 10 and 11 are the disturbed run.
# The figure eight turns at 0.125 rad/s and its speed varies, so the heading error (psi)
# is larger than in Case I for every controller.
