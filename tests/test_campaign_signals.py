"""A campaign's worker processes end with it: on SIGTERM of the campaign, and on its SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

#: how long the processes a campaign started may outlive it [s] (the workers poll their parent every 0.5 s)
GRACE_S = 10.0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_the_workers_end_with_the_campaign(tmp_path: Path, sig: signal.Signals) -> None:
    psutil = pytest.importorskip("psutil", reason="psutil lists the campaign's processes")
    command = [sys.executable, "-m", "lmpc_cvx.cli", "campaign", "run", "demo", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(
        [*command, "--workers", "2", "--quiet"],
        cwd=tmp_path,  # the installed package, not a source tree in the working directory
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", "")},
    )
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [p for p in parent.children(recursive=True) if "spawn_main" in " ".join(p.cmdline())]
            if len(workers) >= 2:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the campaign did not start its two workers")
        children = parent.children(recursive=True)
        time.sleep(1.0)  # the workers are at work
        proc.send_signal(sig)
        proc.wait(timeout=60)
        _, alive = psutil.wait_procs(children, timeout=GRACE_S)
        assert not alive, [p.cmdline() for p in alive]
    finally:
        if proc.poll() is None:
            proc.kill()
