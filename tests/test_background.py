"""The kernels compiled in a second process at a cold start (:mod:`lmpc_cvx.kernels.background`)."""

from __future__ import annotations

import os
import sys
from typing import Any

import numba
import pytest

from lmpc_cvx.kernels import background

two_cpus = pytest.mark.skipif(background._cpus() < 2, reason="the background compilation needs two CPUs")


@pytest.fixture
def twice(tmp_path: Any, monkeypatch: Any) -> Any:
    """A cached kernel of a module of its own, which calls another (cached next to it, or in ``NUMBA_CACHE_DIR``
    under its own path)."""
    (tmp_path / "only_here.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef half(x):\n    return 0.5 * x\n\n\n"
        "@njit(cache=True)\ndef twice(x):\n    return 4.0 * half(x)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "only_here", raising=False)
    monkeypatch.setenv(background.SWITCH, "1")  # whatever the environment of the tests says
    import only_here  # type: ignore[import-not-found]

    return only_here.twice


def test_nothing_starts_for_a_compiled_kernel_or_with_the_switch_off(twice: Any, monkeypatch: Any) -> None:
    """A kernel compiled in this process is not compiled again elsewhere; ``LMPC_CVX_BACKGROUND_COMPILE=0`` starts
    nothing."""
    monkeypatch.setenv(background.SWITCH, "0")
    job = (twice, (numba.float64,))
    assert background.start([job]).names == () and background.start([job]).wait()
    monkeypatch.setenv(background.SWITCH, "1")
    assert twice(1.5) == 3.0
    assert background.start([job]).names == ()


@two_cpus
def test_a_failed_second_process_leaves_the_kernel_to_this_one(twice: Any, monkeypatch: Any) -> None:
    """A second process that fails says so in :meth:`~background.Compilation.wait`, and this process compiles the
    kernel when it is called."""
    monkeypatch.setattr(background, "_BOOTSTRAP", "import sys; sys.stdin.buffer.read(); sys.exit(1)")
    compilation = background.start([(twice, (numba.float64,))])
    assert compilation.names == ("only_here.twice",)
    with pytest.warns(RuntimeWarning, match=r"background compilation of only_here.twice failed \(exit code 1\)"):
        assert compilation.wait() is False
    assert twice.signatures == [] and twice(1.5) == 3.0


@two_cpus
def test_a_second_process_leaves_the_kernel_and_only_it_in_the_cache(twice: Any) -> None:
    """The second process's compilation is loaded from the cache here (the kernel is not compiled in this process);
    the kernel it calls was compiled there without the cache (no entry of it), so that the two processes never
    write or read one entry at once."""
    compilation = background.start([(twice, (numba.float64,))])
    assert compilation.names == ("only_here.twice",) and compilation.wait() is True
    twice.compile((numba.float64,))
    assert twice.stats.cache_hits and not twice.stats.cache_misses
    assert twice(1.5) == 3.0
    entries = os.listdir(twice.stats.cache_path)
    assert any(e.startswith("only_here.twice-") for e in entries), entries
    assert not any(e.startswith("only_here.half-") for e in entries), entries


@two_cpus
def test_the_second_process_reads_no_cache_entry_of_a_helper(twice: Any) -> None:
    """The helper's entry in the cache, made unreadable here, is not read by the second process (reading it would
    fail the process): it compiles the helper afresh."""
    half = sys.modules["only_here"].half
    assert half(3.0) == 1.5  # compiled and cached here
    index = [e for e in os.listdir(half.stats.cache_path) if e.startswith("only_here.half-") and e.endswith(".nbi")]
    assert len(index) == 1
    with open(os.path.join(half.stats.cache_path, index[0]), "wb") as f:
        f.write(b"not an index")
    assert background.start([(twice, (numba.float64,))]).wait() is True
    assert twice(1.5) == 3.0 and twice.stats.cache_hits


def test_a_containers_cpu_quota_counts(tmp_path: Any) -> None:
    """A control group's quota (v2's ``cpu.max``, v1's quota and period) limits the CPUs counted: one CPU's quota
    is one CPU whatever the affinity; no quota (``max``, ``-1``) or no file, no limit."""
    v2, v1, period = tmp_path / "cpu.max", tmp_path / "quota", tmp_path / "period"
    v2.write_text("100000 100000\n")
    assert background._quota([(str(v2), None)]) == 1.0
    v2.write_text("max 100000\n")
    assert background._quota([(str(v2), None)]) == float("inf")
    v1.write_text("150000\n")
    period.write_text("100000\n")
    assert background._quota([(str(tmp_path / "none"), None), (str(v1), str(period))]) == 1.5
    v1.write_text("-1\n")
    assert background._quota([(str(v1), str(period))]) == float("inf")
    assert background._quota([(str(tmp_path / "none"), None)]) == float("inf")
    v2.write_text("abc 100000\n")  # unreadable: as no quota
    assert background._quota([(str(v2), None)]) == float("inf")
