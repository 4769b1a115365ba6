"""The gallery's examples are complete programs: each runs in a fresh interpreter and exits 0.

``quickstart.py`` and ``custom_vehicle.py`` run at full length in ``test_presets.py``; the
others run here with short options. They are all started at once, when the first test of this
module needs them, so that the module takes about the time of the slowest one instead of the
sum; each test then waits for its own.
"""

from __future__ import annotations

import os
import subprocess
import sys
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
}
#: the examples that test_presets.py runs
ELSEWHERE = {"quickstart.py", "custom_vehicle.py"}

Launched = dict[str, tuple[subprocess.Popen[bytes], IO[str], IO[str]]]


@pytest.fixture(scope="module")
def launched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Launched]:
    """Every example of :data:`RUNS`, started in its own interpreter (working directory: a temporary one)."""
    work = tmp_path_factory.mktemp("examples")
    env = dict(os.environ, MPLBACKEND="Agg")
    for name in THREAD_VARIABLES:  # tiny matrices, several processes at once: one BLAS thread each
        env.setdefault(name, "1")
    procs: Launched = {}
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
    proc, out, err = launched[script]
    code = proc.wait(timeout=600)
    out.seek(0)
    err.seek(0)
    stdout, stderr = out.read(), err.read()
    assert code == 0, stderr[-3000:]
    assert RUNS[script][1] in stdout, stdout[-3000:]


def test_every_example_is_run_by_a_test() -> None:
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(RUNS) | ELSEWHERE
