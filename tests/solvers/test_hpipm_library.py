"""The HPIPM backend's library: CasADi's by default, a build named by LMPC_CVX_HPIPM_DIR checked first."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from solvers import NativeSolverError, get_backend, hpipm_library
from solvers.hpipm_check import check_build
from solvers.hpipm_library import CASADI, LIBRARY_DIR, library, library_path

from .qp_cases import backend_params
from .test_stages import ocp_qp

HPIPM = backend_params(["hpipm"])


@pytest.fixture
def fresh_library(monkeypatch: pytest.MonkeyPatch) -> Iterator[pytest.MonkeyPatch]:
    """A library loaded anew under the test's environment, and CasADi's again afterwards."""
    monkeypatch.setenv(LIBRARY_DIR, CASADI)
    casadi = library_path()
    library.cache_clear()
    yield monkeypatch
    monkeypatch.setenv(LIBRARY_DIR, CASADI)
    library.cache_clear()
    hpipm_library._REFUSED.clear()
    assert library_path() == casadi


def _folder(tmp_path: Path, hpipm: str, blasfeo: str, copy: bool = False) -> Path:
    """A folder whose libhpipm.so and libblasfeo.so are links to (or copies of) the given files."""
    tmp_path.mkdir(exist_ok=True)
    for name, source in (("libhpipm.so", hpipm), ("libblasfeo.so", blasfeo)):
        if copy:
            shutil.copy(source, tmp_path / name)
        else:
            (tmp_path / name).symlink_to(source)
    return tmp_path


def _mapped(path: Path) -> bool:
    """Whether this process has the file at ``path`` mapped (Linux's /proc/self/maps)."""
    return str(path) in Path("/proc/self/maps").read_text()


@pytest.mark.parametrize("name", HPIPM)
def test_the_check_passes_with_casadis_hpipm(name: str) -> None:
    """The check's QP and its exact solution agree on the HPIPM of CasADi's wheel (to 1e-9)."""
    check_build()


@pytest.mark.parametrize("name", HPIPM)
@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs Linux's /proc/self/maps")
def test_a_named_build_is_checked_and_used(name: str, fresh_library: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A folder named by the variable (here, copies of CasADi's own libraries) passes the check in
    a child process, its libhpipm is the one this process maps and calls (a copy is a file of
    its own: CasADi's stays loaded beside it), and it answers a QP as CasADi's does, bit for bit.
    The check runs isolated: a ``solvers.py`` in the working directory does not shadow the
    package it checks."""
    qp = ocp_qp(1, N=6, permute=False)
    default = get_backend(name).solve(qp)
    casadi = Path(library_path() or "")
    folder = _folder(tmp_path / "build", str(casadi), str(casadi.with_name("libblasfeo.so")), copy=True)
    library.cache_clear()  # the default solve loaded CasADi's
    fresh_library.setenv(LIBRARY_DIR, str(folder))
    work = tmp_path / "work"
    work.mkdir()
    (work / "solvers.py").write_text("raise ImportError('the working directory shadows the package')\n")
    fresh_library.chdir(work)
    assert library_path() == str(folder / "libhpipm.so")
    assert not _mapped(folder / "libhpipm.so")
    library()
    assert _mapped(folder / "libhpipm.so")
    named = get_backend(name).solve(qp)
    assert named.status is default.status and np.array_equal(named.x, default.x)


@pytest.mark.parametrize("name", HPIPM)
def test_a_folder_without_hpipm_names_the_variable(
    name: str, fresh_library: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """No libhpipm in the folder: the backend is not available, and the error says which variable named it."""
    fresh_library.setenv(LIBRARY_DIR, str(tmp_path))
    with pytest.raises(NativeSolverError, match=f"{LIBRARY_DIR}=.*holds no HPIPM library"):
        library()
    from solvers import BackendNotInstalledError

    with pytest.raises(BackendNotInstalledError, match=LIBRARY_DIR):
        get_backend(name)


@pytest.mark.parametrize("name", HPIPM)
def test_a_library_that_is_not_hpipm_fails_the_check(
    name: str, fresh_library: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A libhpipm.so without HPIPM's functions (here BLASFEO under HPIPM's name) fails in the child
    process, and this one refuses it with the exit code, without loading it."""
    casadi = Path(library_path() or "")
    blasfeo = str(casadi.with_name("libblasfeo.so"))
    fresh_library.setenv(LIBRARY_DIR, str(_folder(tmp_path, blasfeo, blasfeo)))
    with pytest.raises(NativeSolverError, match="failed its check \\(exit code 1"):
        library()
    assert os.environ[LIBRARY_DIR] == str(tmp_path)
    calls: list[object] = []
    fresh_library.setattr(subprocess, "run", lambda *a, **k: calls.append(a))
    with pytest.raises(NativeSolverError, match="failed its check"):
        library()  # refused once: raised again without a second child process
    assert calls == []
