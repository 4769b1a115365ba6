"""The gallery's examples are complete programs: each runs in a fresh interpreter and exits 0.

``quickstart.py`` and ``custom_vehicle.py`` run at full length in ``test_presets.py``; the
others run here with short options, in a temporary working directory, where each writes
its figures into ``<name>-figures/`` and prints their paths. They are all started at once, when the first test of this
module needs them, so that the module takes about the time of the slowest one instead of the
sum; each test then waits for its own.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

from lmpc_cvx.campaign.executors import THREAD_VARIABLES

pytest.importorskip("matplotlib", reason="the examples draw figures (pip install 'lmpc-cvx[plots]')")
pytest.importorskip("casadi", reason="some examples run the NMPC (pip install 'lmpc-cvx[nmpc]')")
pytest.importorskip("pandas", reason="the campaign example needs pandas (pip install 'lmpc-cvx[campaign]')")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: script -> (short options, a text its output must contain)
RUNS: dict[str, tuple[list[str], str]] = {
    "paper_case1.py": (["--steps", "20"], "Table I: MSE with disturbances"),
    "paper_case2.py": (["--steps", "20", "--no-figures"], "Table II: MSE with disturbances"),  # case 1 draws them
    "waypoints.py": (["--steps", "40"], "TrajectorySpanError"),
    "compare_solvers.py": (["--steps", "6", "--stride", "3", "--backends", "daqp,osqp"], "solver comparison on"),
    "nmpc_reference.py": (["--steps", "20"], "NMPC (IPOPT)"),
    "theory_tools.py": ([], "max ||gamma(t)|| / ||gamma(0)||"),
    "campaign.py": (["--samples", "1", "--steps", "10"], "lmpc-cvx/campaign-report/1"),
    "custom_backend.py": (["--steps", "10"], "fallbacks by reason"),
    "custom_constraints.py": (["--steps", "30"], "held on the applied thrust"),
}
#: the examples that test_presets.py runs
ELSEWHERE = {"quickstart.py", "custom_vehicle.py"}
#: script -> the PNG files it writes into ``<script>-figures/`` with the options of RUNS
FIGURES: dict[str, set[str]] = {
    "paper_case1.py": {
        "fig02_case1_plane.png",
        "fig03_case1_states.png",
        "fig04_case1_thrusts.png",
        "fig08_case1_disturbed_plane.png",
        "fig09_case1_disturbed_states.png",
    },
    "paper_case2.py": set(),  # --no-figures
    "waypoints.py": {"survey_leg.png"},
    "compare_solvers.py": {"backends.png"},
    "nmpc_reference.py": {"plans.png"},
    "theory_tools.py": {"gamma_ratio.png"},
    "campaign.py": {
        "mse_vs_hydro_error_paper-case1-disturbed.png",
        "boxplots_paper-case1-disturbed.png",
        "success_rate.png",
    },
    "custom_backend.py": {"position_error.png"},
    "custom_constraints.py": {"paths.png"},
}


class Launched(dict[str, tuple[subprocess.Popen[bytes], IO[str], IO[str]]]):
    """Script -> (its process, its stdout file, its stderr file), all run in ``work``."""

    work: Path

    def finished(self, script: str) -> str:
        """The script's output, once it has exited 0."""
        proc, out, err = self[script]
        code = proc.wait(timeout=600)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
        assert code == 0, stderr[-3000:]
        return stdout


@pytest.fixture(scope="module")
def launched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Launched]:
    """Every example of :data:`RUNS`, started in its own interpreter (working directory: a temporary one)."""
    work = tmp_path_factory.mktemp("examples")
    env = dict(os.environ, MPLBACKEND="Agg")
    for name in THREAD_VARIABLES:  # tiny matrices, several processes at once: one BLAS thread each
        env.setdefault(name, "1")
    procs = Launched()
    procs.work = work
    for script, (options, _) in RUNS.items():
        out = open(work / f"{script}.out", "w+")  # closed below
        err = open(work / f"{script}.err", "w+")
        proc = subprocess.Popen(
            [sys.executable, str(EXAMPLES / script), *options], stdout=out, stderr=err, cwd=work, env=env
        )
        procs[script] = (proc, out, err)
    yield procs
    for proc, out, err in procs.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out.close()
        err.close()


@pytest.mark.parametrize("script", sorted(RUNS))
def test_example_runs_end_to_end(script: str, launched: Launched) -> None:
    stdout = launched.finished(script)
    assert RUNS[script][1] in stdout, stdout[-3000:]


@pytest.mark.parametrize("script", sorted(RUNS))
def test_example_writes_its_figures_and_prints_where(script: str, launched: Launched) -> None:
    """Into ``<name>-figures/`` of the working directory, each file named in the output by
    its path relative to it (as the gallery shows it), and no temporary directory named."""
    stdout = launched.finished(script)
    folder = Path(f"{Path(script).stem}-figures")
    assert (launched.work / folder).is_dir()
    written = {p.name for p in (launched.work / folder).glob("*.png")}
    assert written == FIGURES[script]
    for name in written:
        assert (launched.work / folder / name).stat().st_size > 10_000
        assert str(folder / name) in stdout, (name, stdout[-3000:])
    assert tempfile.gettempdir() not in stdout, stdout[-3000:]


def test_every_example_is_run_by_a_test() -> None:
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(RUNS) | ELSEWHERE
