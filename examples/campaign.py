"""
A small campaign and its report
===============================

A campaign is many closed-loop runs: a Monte Carlo robustness study or a parameter
sweep, described by one spec file. This one is the ``demo`` campaign: backstepping and
the LMPC, two levels of model error, three random currents per level, 12 runs of 60
steps, run in this process. The runs are written one file each, so a second run of the
same campaign finds them and computes nothing; the report gives the MSE with bootstrap
confidence intervals per condition, and its figures.

The same spec runs on a process pool or a Dask cluster (:doc:`/campaigns`) with the same
results. Campaigns need pandas (``pip install "lmpc-cvx[campaign]"``).

Run: ``python examples/campaign.py [--samples K] [--steps N] [--out DIR]
[--campaign-dir DIR]``
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from lmpc_cvx.campaign import Campaign, status
from lmpc_cvx.campaign.report import format_report, summarize, write_figures

parser = argparse.ArgumentParser(description="A small campaign and its report.")
parser.add_argument(
    "--samples", type=int, default=3, help="random samples per condition"
)
parser.add_argument("--steps", type=int, default=60, help="steps of every run")
parser.add_argument(
    "--out",
    default="campaign-figures",
    help="write the figures here (default: %(default)s)",
)
parser.add_argument(
    "--campaign-dir",
    default=None,
    help="keep the spec, the runs and the table here (default: a temporary directory)",
)
args = parser.parse_args()
figures = Path(args.out)
figures.mkdir(parents=True, exist_ok=True)
campaign_dir = Path(args.campaign_dir or tempfile.mkdtemp(prefix="campaign-"))
campaign_dir.mkdir(parents=True, exist_ok=True)

# %%
# The spec
# --------
# TOML (or JSON). Every ``[grid]`` combination is a condition; every sample of a
# condition draws the ``[random]`` parameters, the same draws for every controller (a
# paired comparison). The spec is checked before any run.
spec = f"""
[campaign]
name = "demo"
seed = 7
samples = {args.samples}
steps = {args.steps}

[base]
scenario = "paper-case1-disturbed"

[[controllers]]
controller = "backstepping"

[[controllers]]
controller = "lmpc"
backend = "daqp"

[grid]
hydro_error = [0.0, 0.3]

[random]
disturbance_magnitude = {{ uniform = [0.0, 200.0] }}
disturbance_direction = {{ uniform = [0.0, 6.283185307179586] }}
"""
(campaign_dir / "demo.toml").write_text(spec)
campaign = Campaign.from_file(campaign_dir / "demo.toml")
print(campaign, "with parameters", campaign.parameters)

# %%
# Run it, then run it again
# -------------------------
# ``workers=1`` runs in this process; the default is one process per core, and
# ``scheduler="tcp://HOST:8786"`` sends the runs to a Dask cluster.
stats = campaign.run(campaign_dir / "runs", workers=1, progress=False)
print(
    f"first run: {stats.computed} computed, {stats.skipped} skipped,",
    f"{stats.failed} failed in {stats.wall_s:.1f} s",
)
stats = campaign.run(campaign_dir / "runs", workers=1, progress=False)
print(
    f"second run: {stats.computed} computed, {stats.skipped} skipped",
    "(resumed from the run files)",
)
print(status(campaign_dir / "runs"))

# %%
# The table and the report
# ------------------------
# One row per run (a pandas DataFrame, also written as ``table.parquet``); the report
# groups the runs by scenario, condition and controller.
table = campaign.table(campaign_dir / "runs")
columns = [
    "controller",
    "hydro_error",
    "sample",
    "disturbance_magnitude",
    "mse_x",
    "mse_y",
    "violations",
]
print(table[columns].round(4).to_string(index=False))
grid = list(campaign.spec.grid)
report = summarize(table, grid)
print(format_report(report))

# %%
# ``viol`` counts the steps whose thrust left the box or violated (12e): the paper's
# backstepping law is not saturated and may exceed the box (it does under 30 % model
# error); the LMPC's thrusts are certified and never do.


# %%
# The report's figures
# --------------------
# ``write_figures`` writes them as PNG files (``lmpc-cvx campaign report`` puts them in
# ``DIR/report/``, this example in ``--out``): the MSE versus the model error with the
# confidence band of the mean, box plots per condition and the success rate.
def show(path: Path) -> None:
    """Show a PNG file as a figure, one image pixel per figure pixel."""
    image = plt.imread(path)
    fig = plt.figure(figsize=(image.shape[1] / 100, image.shape[0] / 100), dpi=100)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(image)
    ax.set_axis_off()


# sphinx_gallery_multi_image = "single"
for path in write_figures(table, grid, figures):
    print(f"wrote {figures / path.name}")
    if not path.name.startswith("success_rate"):
        show(path)

if not args.campaign_dir:  # the runs were only the figures' input
    shutil.rmtree(campaign_dir)
