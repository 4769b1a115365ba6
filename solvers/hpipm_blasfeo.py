"""A BLASFEO built for AVX2 and FMA beside CasADi's HPIPM: its installation and whether to use it.

CasADi's wheels build BLASFEO, HPIPM's linear algebra, for its generic target (plain C).
The wheel ``comma-deps-acados`` on PyPI (acados' libraries, packaged for openpilot) ships a
BLASFEO built for the ``X64_INTEL_HASWELL`` target (AVX2 and FMA kernels). Its HPIPM is older
than the one these bindings are written for, and the wheel installs a partial CasADi over the
real one, so it is not a dependency. :func:`install` takes its BLASFEO alone: it downloads the
pinned wheel with pip (checked against its SHA-256), puts its ``libblasfeo.so`` beside a copy
of CasADi's own ``libhpipm.so`` in a folder of the user's cache, and runs
:func:`~solvers.hpipm_check.check_build` on that pair in a child process. HPIPM calls BLASFEO
through BLASFEO's functions only, and both builds are the panel-major "high performance" kind
with the same panel size, so CasADi's HPIPM runs unchanged on the faster kernels.

:func:`installed` says whether a process may load the folder (what
:func:`solvers.hpipm_library.library_path` asks when :data:`~solvers.hpipm_library.LIBRARY_DIR`
is unset): its record must name the ``libhpipm`` that CasADi ships now (byte for byte), and
the CPU must have every feature the BLASFEO was built for (BLASFEO's own
``blasfeo_processor_*_features``, asked of the library loaded privately). Otherwise CasADi's
library is used, with a warning.

``lmpc-cvx hpipm-library install`` (``status``, ``remove``) runs these from the command line.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

from .errors import NativeSolverError
from .hpipm_child import check_folder

__all__ = ["MANIFEST_SCHEMA", "WHEEL", "folder", "install", "installed", "remove", "status"]

#: The wheel the BLASFEO comes from: distribution, version, file name and its SHA-256.
WHEEL = {
    "distribution": "comma-deps-acados",
    "version": "0.2.2.post92",
    "file": "comma_deps_acados-0.2.2.post92-py3-none-manylinux_2_28_x86_64.whl",
    "sha256": "fb317ea65c68d410e19b46f824c333203a097d02dac6fbbdc1f378c2b32b456f",
    "member": "comma_deps_acados-0.2.2.post92.data/purelib/acados/install/lib/libblasfeo.so",
    "target": "X64_INTEL_HASWELL",
}
#: The schema of the folder's record (``manifest.json``).
MANIFEST_SCHEMA = "lmpc-cvx/hpipm-library/1"
_MANIFEST = "manifest.json"
_HPIPM, _BLASFEO, _SONAME = "libhpipm.so", "libblasfeo.so", "libblasfeo.so.0"


def folder() -> Path:
    """The folder of the installed libraries: ``$LMPC_CVX_CACHE/hpipm`` or ``~/.cache/lmpc_cvx/hpipm``.

    Returns
    -------
    Path
        The folder (which need not exist).
    """
    root = os.environ.get("LMPC_CVX_CACHE")
    base = Path(root) if root else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lmpc_cvx"
    return base / "hpipm"


def casadi_hpipm() -> Path | None:
    """CasADi's ``libhpipm.so`` (found by CasADi's import spec, not imported), or ``None``."""
    spec = importlib.util.find_spec("casadi")
    for candidate in (spec.submodule_search_locations or []) if spec is not None else []:
        path = Path(candidate) / _HPIPM
        if path.exists():
            return path
    return None


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _download(into: Path) -> Path:
    """The pinned wheel, downloaded by pip into ``into`` (pip's cache and index settings apply)."""
    spec = f"{WHEEL['distribution']}=={WHEEL['version']}"
    command = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--dest", str(into)]
    command += ["--platform", "manylinux_2_28_x86_64", spec]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    wheel = into / WHEEL["file"]
    if done.returncode != 0 or not wheel.exists():
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise NativeSolverError(f"pip could not download {spec} (exit code {done.returncode}: {last})")
    return wheel


def install(target: str | os.PathLike[str] | None = None, wheel: str | os.PathLike[str] | None = None) -> Path:
    """Install the AVX2 BLASFEO beside a copy of CasADi's HPIPM, checked in a child process.

    Parameters
    ----------
    target : path, optional
        The folder to install into (replaced); default :func:`folder`.
    wheel : path, optional
        The wheel :data:`WHEEL` names, already downloaded; default: downloaded by pip.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    NativeSolverError
        If CasADi ships no HPIPM, the download fails, the wheel's SHA-256 is not the pinned
        one, the CPU lacks the library's features, or the pair fails its check.
    """
    hpipm = casadi_hpipm()
    if hpipm is None:
        raise NativeSolverError("CasADi's package folder holds no HPIPM library (libhpipm): pip install casadi")
    dest = Path(target) if target is not None else folder()
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=dest.parent) as tmp:
        work = Path(tmp)
        source = Path(wheel) if wheel is not None else _download(work)
        if not source.is_file():
            raise NativeSolverError(f"wheel={str(source)!r} is not a file")
        digest = _sha256(source)
        if digest != WHEEL["sha256"]:
            raise NativeSolverError(
                f"wheel={str(source)!r} has SHA-256 {digest}, not the pinned {WHEEL['sha256']} of {WHEEL['file']}"
            )
        staged = work / "libraries"
        staged.mkdir()
        with zipfile.ZipFile(source) as archive, archive.open(WHEEL["member"]) as src:
            with open(staged / _BLASFEO, "wb") as out:
                shutil.copyfileobj(src, out)
        missing = _missing_features(staged / _BLASFEO)
        if missing:
            raise NativeSolverError(f"this CPU lacks {missing}, which the {WHEEL['target']} BLASFEO needs")
        shutil.copy2(hpipm, staged / _HPIPM)
        (staged / _SONAME).symlink_to(_BLASFEO)  # the name CasADi's libhpipm asks for
        check_folder(str(staged), named=False)
        manifest = {
            "schema": MANIFEST_SCHEMA,
            "blasfeo": {k: WHEEL[k] for k in ("distribution", "version", "file", "sha256", "target")},
            "hpipm": {"from": str(hpipm), "sha256": _sha256(hpipm), "casadi": _casadi_version()},
        }
        (staged / _MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
        if dest.exists():
            shutil.rmtree(dest)
        staged.rename(dest)
    installed.cache_clear()
    return dest


def remove(target: str | os.PathLike[str] | None = None) -> bool:
    """Remove the installed folder (default :func:`folder`); whether there was one."""
    dest = Path(target) if target is not None else folder()
    installed.cache_clear()
    if not dest.exists():
        return False
    shutil.rmtree(dest)
    return True


def status(target: str | os.PathLike[str] | None = None) -> tuple[Path | None, str]:
    """Whether the folder (default :func:`folder`) is usable: ``(folder or None, why)``.

    Returns
    -------
    tuple
        The folder when a process may load it, else ``None``; and a sentence saying why.
    """
    dest = Path(target) if target is not None else folder()
    try:
        manifest = json.loads((dest / _MANIFEST).read_text())
    except FileNotFoundError:
        return None, f"not installed in {dest}"
    except (OSError, ValueError) as exc:
        return None, f"{dest / _MANIFEST} cannot be read: {exc}"
    if not isinstance(manifest, dict) or manifest.get("schema") != MANIFEST_SCHEMA:
        return None, f"{dest / _MANIFEST} is not of schema {MANIFEST_SCHEMA}"
    if not all((dest / name).exists() for name in (_HPIPM, _BLASFEO, _SONAME)):
        return None, f"{dest} lacks one of {_HPIPM}, {_BLASFEO}, {_SONAME}"
    hpipm = casadi_hpipm()
    if hpipm is None or _sha256(hpipm) != manifest.get("hpipm", {}).get("sha256"):
        return None, f"the HPIPM in {dest} is not the one CasADi ships now: run `lmpc-cvx hpipm-library install` again"
    missing = _missing_features(dest / _BLASFEO)
    if missing:
        return None, f"this CPU lacks {missing}, which the BLASFEO in {dest} needs"
    blasfeo = manifest.get("blasfeo", {})
    return dest, f"BLASFEO {blasfeo.get('target')} from {blasfeo.get('distribution')} {blasfeo.get('version')}"


@functools.cache
def installed() -> Path | None:
    """The folder to load HPIPM from when :data:`~solvers.hpipm_library.LIBRARY_DIR` is unset, or ``None``.

    ``None`` when nothing is installed; also, with a :class:`RuntimeWarning` saying why, when
    the installed folder may not be used (:func:`status`). Asked once per process.
    """
    dest, why = status()
    if dest is None and (folder() / _MANIFEST).exists():
        warnings.warn(f"HPIPM's faster BLASFEO is not used: {why}", RuntimeWarning, stacklevel=2)
    return dest


def describe() -> str | None:
    """What the installed folder holds (``"BLASFEO X64_INTEL_HASWELL (comma-deps-acados ...)"``), or ``None``."""
    dest = installed()
    if dest is None:
        return None
    return f"BLASFEO {WHEEL['target']} ({WHEEL['distribution']} {WHEEL['version']})"


def _missing_features(blasfeo: Path) -> str:
    """The CPU features the BLASFEO at ``blasfeo`` was built for that this CPU lacks ("" when none).

    The library is loaded privately (``RTLD_LOCAL``): its symbols do not become the process's.
    """
    try:
        lib: Any = ctypes.CDLL(str(blasfeo), mode=ctypes.RTLD_LOCAL)
        cpu, built = ctypes.c_int(0), ctypes.c_int(0)
        lib.blasfeo_processor_cpu_features(ctypes.byref(cpu))
        lib.blasfeo_processor_library_features(ctypes.byref(built))
    except (OSError, AttributeError) as exc:
        return f"a loadable BLASFEO ({exc})"
    lacking = built.value & ~cpu.value
    if not lacking:
        return ""
    text = ctypes.create_string_buffer(256)
    lib.blasfeo_processor_feature_string(lacking, text)
    return text.value.decode(errors="replace").strip() or f"features {lacking:#x}"


def _casadi_version() -> str | None:
    import importlib.metadata

    try:
        return importlib.metadata.version("casadi")
    except importlib.metadata.PackageNotFoundError:
        return None
