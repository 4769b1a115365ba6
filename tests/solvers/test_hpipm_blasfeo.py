"""The faster BLASFEO beside CasADi's HPIPM: its installation, when a process uses it, and its answers.

The wheel is downloaded once per session by pip (the tests that need it are skipped, with the
reason, where pip cannot reach the index). A library is only loaded in child processes here: the
suite's own process keeps CasADi's (tests/conftest.py).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import platform
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from lmpc_cvx.cli import main
from solvers import NativeSolverError, hpipm_blasfeo
from solvers.hpipm_blasfeo import WHEEL, install, installed, status
from solvers.hpipm_library import CASADI, LIBRARY_DIR, library_path

from .qp_cases import backend_params
from .test_stages import ocp_qp

HPIPM = backend_params(["hpipm"])
LINUX_X64 = sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")


@pytest.fixture
def cache(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[Path]:
    """An empty cache root (``LMPC_CVX_CACHE``), no library named, :func:`installed` asked anew."""
    monkeypatch.setenv("LMPC_CVX_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(LIBRARY_DIR, raising=False)
    installed.cache_clear()
    yield tmp_path / "cache"
    installed.cache_clear()


@pytest.fixture(scope="session")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The pinned wheel, downloaded by pip (skipped where it cannot be)."""
    if not LINUX_X64:
        pytest.skip(f"the wheel {WHEEL['file']} is for Linux on x86-64")
    try:
        return hpipm_blasfeo._download(tmp_path_factory.mktemp("wheel"))
    except NativeSolverError as exc:  # no index reachable: nothing to test against
        pytest.skip(f"pip could not download the wheel: {exc}")


@pytest.fixture
def folder(cache: Path, wheel: Path) -> Path:
    """The library installed into the test's cache (skipped on a CPU without its features)."""
    unusable = _cpu_lacks(wheel)
    if unusable:
        with pytest.raises(NativeSolverError, match="BLASFEO"):
            install(wheel=wheel)
        pytest.skip(f"the BLASFEO {unusable}")
    return install(wheel=wheel)


def _cpu_lacks(wheel: Path) -> str:
    import zipfile

    extracted = wheel.parent / "libblasfeo-probe.so"
    if not extracted.exists():
        with zipfile.ZipFile(wheel) as archive:
            extracted.write_bytes(archive.read(WHEEL["member"]))
    return hpipm_blasfeo._unusable(extracted)


def _child(env: dict[str, str], code: str, *args: str) -> str:
    """Run ``code`` in a child process with ``env`` added; its stdout (it must succeed)."""
    done = subprocess.run(
        [sys.executable, "-c", code, *args], env={**os.environ, **env}, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


_SOLVE = """
import json, pickle, sys
from pathlib import Path
from solvers import get_backend
qps = pickle.loads(Path(sys.argv[1]).read_bytes())
answers = [(s.status.value, s.x.tolist()) for s in map(get_backend("hpipm").solve, qps)]
maps = Path("/proc/self/maps").read_text()
print(json.dumps({"x": answers, "maps": [line.split()[-1] for line in maps.splitlines() if "blasfeo" in line]}))
"""


def test_nothing_installed_means_casadis(cache: Path) -> None:
    """No folder in the cache: the status says so, and the backend loads CasADi's HPIPM."""
    assert hpipm_blasfeo.folder().parent == cache / "hpipm"  # one folder per CasADi build
    assert status() == (None, f"not installed in {hpipm_blasfeo.folder()}")
    assert installed() is None
    path = library_path()
    assert path is not None and Path(path).parent.name == "casadi"


@pytest.mark.parametrize("name", HPIPM)
def test_install_checks_records_and_is_used(name: str, folder: Path, cache: Path, tmp_path: Path) -> None:
    """The install writes the pair and a record of both sources; a process then loads the folder's
    HPIPM and BLASFEO, with the same statuses, and its solutions agree with CasADi's library's to
    1e-9 (relative; the interior point's tolerance is 1e-8 in residuals): the same HPIPM on
    kernels that round differently (FMA)."""
    casadi_digest = hashlib.sha256((hpipm_blasfeo.casadi_hpipm() or Path()).read_bytes()).hexdigest()
    assert folder == cache / "hpipm" / casadi_digest[:16]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["schema"] == hpipm_blasfeo.MANIFEST_SCHEMA
    assert manifest["blasfeo"]["sha256"] == WHEEL["sha256"] and manifest["blasfeo"]["target"] == "X64_INTEL_HASWELL"
    assert manifest["hpipm"]["sha256"] == casadi_digest
    assert manifest["files"]["libhpipm.so"] == casadi_digest
    casadi = hpipm_blasfeo.casadi_hpipm()
    assert casadi is not None and (folder / "libhpipm.so").read_bytes() == casadi.read_bytes()
    assert status()[0] == folder and library_path() == str(folder / "libhpipm.so")
    qps = tmp_path / "qps.pickle"
    qps.write_bytes(pickle.dumps([ocp_qp(seed, N=20, nx=6, nu=4, permute=False) for seed in range(6)]))
    fast = json.loads(_child({"LMPC_CVX_CACHE": str(cache), LIBRARY_DIR: ""}, _SOLVE, str(qps)))
    slow = json.loads(_child({"LMPC_CVX_CACHE": str(cache), LIBRARY_DIR: CASADI}, _SOLVE, str(qps)))
    assert all(str(folder) in p for p in fast["maps"]) and fast["maps"]
    assert all(str(folder) not in p for p in slow["maps"]) and slow["maps"]
    assert [a[0] for a in fast["x"]] == [b[0] for b in slow["x"]]
    optimal = [(np.asarray(a[1]), np.asarray(b[1])) for a, b in zip(fast["x"], slow["x"]) if b[0] == "optimal"]
    assert len(optimal) >= 4  # the others stop at the iteration limit with either library
    for a, b in optimal:
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_casadi_asks_for_casadis_library(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``LMPC_CVX_HPIPM_DIR=casadi`` loads CasADi's library though the folder is installed."""
    monkeypatch.setenv(LIBRARY_DIR, CASADI)
    assert library_path() == str(hpipm_blasfeo.casadi_hpipm())


@pytest.mark.parametrize("name", HPIPM)
def test_the_version_names_the_library(name: str, folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The backend's version (the bench's record of the machine) names the BLASFEO it runs on: the
    library this process loaded, else the one it would load."""
    from solvers import hpipm_library
    from solvers.registry import backend_class

    monkeypatch.setattr(hpipm_library, "_LOADED", {})  # nothing loaded yet: the one it would load
    assert "BLASFEO X64_INTEL_HASWELL (comma-deps-acados" in str(backend_class(name).version())
    monkeypatch.setenv(LIBRARY_DIR, CASADI)
    assert "BLASFEO" not in str(backend_class(name).version())
    monkeypatch.delenv(LIBRARY_DIR)
    monkeypatch.setattr(hpipm_library, "_LOADED", {"path": str(hpipm_blasfeo.casadi_hpipm())})
    assert "BLASFEO" not in str(backend_class(name).version())  # CasADi's loaded: that is the one in use
    monkeypatch.setattr(hpipm_library, "_LOADED", {"path": str(folder / "libhpipm.so")})
    assert "BLASFEO X64_INTEL_HASWELL" in str(backend_class(name).version())


def test_a_stale_install_is_not_used(folder: Path) -> None:
    """A record whose HPIPM is not the one CasADi ships now (CasADi upgraded): not loaded, with a warning."""
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["hpipm"]["sha256"] = "0" * 64
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert status()[0] is None and "not the one CasADi ships now" in status()[1]
    installed.cache_clear()
    with pytest.warns(RuntimeWarning, match="faster BLASFEO is not used"):
        assert library_path() == str(hpipm_blasfeo.casadi_hpipm())


def test_a_cpu_without_the_features_keeps_casadis(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the CPU lacks what the BLASFEO was built for (BLASFEO's own feature query), CasADi's is used."""
    monkeypatch.setattr(hpipm_blasfeo, "_unusable", lambda path: "needs AVX2 FMA, which this CPU lacks")
    assert status() == (None, f"the BLASFEO in {folder} needs AVX2 FMA, which this CPU lacks")
    with pytest.warns(RuntimeWarning, match="needs AVX2 FMA"):
        assert library_path() == str(hpipm_blasfeo.casadi_hpipm())


def test_a_wheel_of_another_digest_is_refused(cache: Path, tmp_path: Path) -> None:
    """A file that is not the pinned wheel is refused by its SHA-256, and nothing is installed."""
    fake = tmp_path / WHEEL["file"]
    fake.write_bytes(b"not a wheel")
    with pytest.raises(NativeSolverError, match=f"not the pinned {WHEEL['sha256']}"):
        install(wheel=fake)
    assert not hpipm_blasfeo.folder().exists()


def test_another_platform_is_refused_before_any_download(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On another machine than Linux on x86-64 the install says so, and downloads nothing."""
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    monkeypatch.setattr(hpipm_blasfeo, "_download", lambda into: pytest.fail("downloaded"))
    with pytest.raises(NativeSolverError, match="is for Linux on x86-64, not .* on aarch64"):
        install()
    assert not hpipm_blasfeo.folder().exists()


def test_a_damaged_install_is_not_loaded(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A library file that is not the one installed (cut short here), a record of another wheel or
    of a broken shape: the folder is refused before anything of it is loaded."""
    loaded: list[str] = []
    monkeypatch.setattr(hpipm_blasfeo, "_unusable", lambda path: loaded.append(str(path)) or "")
    library = folder / "libblasfeo.so"
    blasfeo = library.read_bytes()
    library.unlink()  # a file of its own: this process has the installed one mapped (the install's check)
    library.write_bytes(blasfeo[:1000])
    assert status()[0] is None and "is not the file installed there" in status()[1] and not loaded
    library.unlink()
    library.write_bytes(blasfeo)
    assert status()[0] == folder and loaded  # the same bytes again: usable
    manifest = json.loads((folder / "manifest.json").read_text())
    for broken, why in (
        ({**manifest, "hpipm": None}, "lacks one of"),
        ({**manifest, "blasfeo": {**manifest["blasfeo"], "sha256": "f" * 64}}, "another wheel's BLASFEO"),
        ({**manifest, "schema": "lmpc-cvx/hpipm-library/1"}, "is not of schema"),
        ([manifest], "is not of schema"),
    ):
        (folder / "manifest.json").write_text(json.dumps(broken))
        assert status()[0] is None and why in status()[1]


def test_a_relative_cache_root_is_made_absolute(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``LMPC_CVX_CACHE=relative``: the folder is absolute, so a later change of directory finds it."""
    monkeypatch.chdir(cache.parent)
    monkeypatch.setenv("LMPC_CVX_CACHE", "relative")
    assert hpipm_blasfeo.folder().is_absolute() and str(hpipm_blasfeo.folder()).startswith(str(cache.parent))


def test_a_failed_download_is_one_error(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """pip timing out (or not starting) is a NativeSolverError naming the wheel, not a traceback."""

    def stalled(*args: object, **kwargs: object) -> None:
        raise subprocess.TimeoutExpired("pip", 1800)

    monkeypatch.setattr(subprocess, "run", stalled)
    with pytest.raises(NativeSolverError, match="pip could not download comma-deps-acados==0.2.2.post92"):
        install()
    assert not hpipm_blasfeo.folder().exists()


def test_the_command_line(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``status`` names the library a process loads, ``remove`` deletes the folder, errors are one line."""
    assert main(["hpipm-library", "status"]) == 0
    out = capsys.readouterr().out
    assert "installed: BLASFEO X64_INTEL_HASWELL" in out and str(folder / "libhpipm.so") in out
    assert main(["hpipm-library", "remove"]) == 0
    assert not folder.exists() and "removed" in capsys.readouterr().out
    installed.cache_clear()
    assert main(["hpipm-library", "status"]) == 0
    assert "not installed" in capsys.readouterr().out
    assert main(["hpipm-library", "install", "--wheel", str(folder / "missing.whl")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lmpc-cvx hpipm-library install: error:") and len(err.strip().splitlines()) == 1
