"""
The paper's Case I: Figs. 2-4, 8-9 and Table I
==============================================

The sinusoidal reference (43), ``x_d = 0.5 t``, ``y_d = sin(0.5 t)``, tracked by the
backstepping law (23), the LMPC (one QP per step) and the nonlinear MPC reference (IPOPT
on the same problem (12)): first on the nominal plant (Figs. 2-4), then on the plant
with 30 % hydrodynamic error and a [100 N, 100 N, 0] current (Figs. 8-9, Table I).

:func:`lmpc_cvx.experiments.reproduce.reproduce` is what ``lmpc-cvx reproduce`` runs: it
writes every run as JSON, the figures as PNG files and the tables next to the values the
paper prints.
Here it runs the two Case I scenarios and writes all of it into ``--out``.

Run: ``python examples/paper_case1.py [--steps N] [--out DIR] [--no-figures]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt

from lmpc_cvx.experiments.reproduce import reproduce

parser = argparse.ArgumentParser(
    description="The paper's Case I: Figs. 2-4, 8-9 and Table I."
)
parser.add_argument(
    "--steps",
    type=int,
    default=None,
    help="steps of every run (default: the paper's 195)",
)
parser.add_argument(
    "--out",
    default="paper_case1-figures",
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
# The backstepping column of Table I is reproduced to every printed digit; the LMPC
# improves on the paper's LMPC (fmincon-SQP on the nonlinear model) and stays within a
# few percent of the nonlinear reference.
data = reproduce(
    out,
    scenarios=["paper-case1", "paper-case1-disturbed"],
    nmpc=True,
    figures=not args.no_figures,
    steps=args.steps,
    progress=False,
)
disturbed = data["scenarios"]["paper-case1-disturbed"]["controllers"]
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
# Fig. 2 is the path in the plane, Fig. 3 the six states over time, Fig. 4 each
# thruster's force against its bound of 500 N; Figs. 8 and 9 are the disturbed run.
