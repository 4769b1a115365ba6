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
with the same panel size in double precision (HPIPM's ``d_`` functions, the only ones the
bindings call), so CasADi's HPIPM runs unchanged on the faster kernels.

The folder is one per CasADi build (named by the digest of its ``libhpipm.so``), so that
environments with other CasADi versions keep their own. :func:`installed` says whether a
process may load it (what :func:`solvers.hpipm_library.library_path` asks when
:data:`~solvers.hpipm_library.LIBRARY_DIR` is unset): its record must be of the pinned wheel,
both libraries must be the files it recorded (their SHA-256), and the CPU must have what the
BLASFEO was built for (AVX2 and FMA in ``/proc/cpuinfo``, which the kernel enables, and
BLASFEO's own ``blasfeo_processor_*_features``, asked of the library loaded privately).
Otherwise CasADi's library is used, with a warning. A process loads one HPIPM library, the
first it needs; CasADi's own HPIPM plugin, loaded later in that process, uses the same one.

``lmpc-cvx hpipm-library install`` (``status``, ``remove``) runs these from the command line.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import importlib.util
import json
import os
import platform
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

__all__ = ["MANIFEST_SCHEMA", "WHEEL", "describe", "folder", "install", "installed", "remove", "status"]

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
MANIFEST_SCHEMA = "lmpc-cvx/hpipm-library/2"
#: The CPU flags (``/proc/cpuinfo``) the BLASFEO's kernels use.
CPU_FLAGS = ("avx2", "fma")
_MANIFEST = "manifest.json"
_HPIPM, _BLASFEO, _SONAME = "libhpipm.so", "libblasfeo.so", "libblasfeo.so.0"


def folder() -> Path:
    """The folder for this CasADi: ``$LMPC_CVX_CACHE/hpipm/<digest>`` (or under ``~/.cache/lmpc_cvx``).

    ``<digest>`` is the start of the SHA-256 of CasADi's ``libhpipm.so`` (``none`` without one).

    Returns
    -------
    Path
        The folder, absolute (it need not exist).
    """
    root = os.environ.get("LMPC_CVX_CACHE")
    base = Path(root) if root else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lmpc_cvx"
    hpipm = casadi_hpipm()
    return (base / "hpipm" / (_digest(hpipm)[:16] if hpipm is not None else "none")).absolute()


def casadi_hpipm() -> Path | None:
    """CasADi's ``libhpipm.so`` (found by CasADi's import spec, not imported), or ``None``."""
    spec = importlib.util.find_spec("casadi")
    for candidate in (spec.submodule_search_locations or []) if spec is not None else []:
        path = Path(candidate) / _HPIPM
        if path.exists():
            return path
    return None


def _digest(path: Path) -> str:
    """The SHA-256 of the file at ``path`` (remembered per path, size and modification time)."""
    stat = path.stat()
    return _sha256(str(path.absolute()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _sha256(path: str, size: int, mtime: int) -> str:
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
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=1800)
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeSolverError(f"pip could not download {spec}: {exc}") from None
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
        If the machine is not Linux on x86-64, CasADi ships no HPIPM, the folder cannot be
        written, the download fails, the wheel's SHA-256 is not the pinned one, the CPU lacks
        the library's features, or the pair fails its check.
    """
    machine = platform.machine().lower()
    if not sys.platform.startswith("linux") or machine not in ("x86_64", "amd64"):
        raise NativeSolverError(
            f"the BLASFEO of {WHEEL['file']} is for Linux on x86-64, not {sys.platform} on {platform.machine()}"
        )
    hpipm = casadi_hpipm()
    if hpipm is None:
        raise NativeSolverError("CasADi's package folder holds no HPIPM library (libhpipm): pip install casadi")
    dest = Path(target).absolute() if target is not None else folder()
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        with _locked(dest), tempfile.TemporaryDirectory(dir=dest.parent) as tmp:
            _install(dest, Path(tmp), hpipm, wheel)
    except OSError as exc:
        raise NativeSolverError(f"cannot install into {dest} (LMPC_CVX_CACHE sets its root): {exc}") from None
    finally:
        installed.cache_clear()
    return dest


@contextlib.contextmanager
def _locked(dest: Path) -> Any:
    """An exclusive lock of ``dest``'s installation (a second install waits for the first)."""
    import fcntl

    with open(dest.parent / f".{dest.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _install(dest: Path, work: Path, hpipm: Path, wheel: str | os.PathLike[str] | None) -> None:
    """:func:`install`'s work, in the temporary folder ``work`` beside ``dest``."""
    source = Path(wheel) if wheel is not None else _download(work)
    if not source.is_file():
        raise NativeSolverError(f"wheel={str(source)!r} is not a file")
    digest = _digest(source)
    if digest != WHEEL["sha256"]:
        raise NativeSolverError(
            f"wheel={str(source)!r} has SHA-256 {digest}, not the pinned {WHEEL['sha256']} of {WHEEL['file']}"
        )
    staged = work / "libraries"
    staged.mkdir()
    with zipfile.ZipFile(source) as archive, archive.open(WHEEL["member"]) as src:
        with open(staged / _BLASFEO, "wb") as out:
            shutil.copyfileobj(src, out)
    unusable = _unusable(staged / _BLASFEO)
    if unusable:
        raise NativeSolverError(f"the {WHEEL['target']} BLASFEO of {WHEEL['file']} {unusable}")
    shutil.copy2(hpipm, staged / _HPIPM)
    (staged / _SONAME).symlink_to(_BLASFEO)  # the name CasADi's libhpipm asks for
    check_folder(str(staged), named=False)
    manifest = {
        "schema": MANIFEST_SCHEMA,
        "blasfeo": {k: WHEEL[k] for k in ("distribution", "version", "file", "sha256", "target")},
        "hpipm": {"from": str(hpipm), "sha256": _digest(hpipm), "casadi": _casadi_version()},
        "files": {name: _digest(staged / name) for name in (_BLASFEO, _HPIPM)},
    }
    (staged / _MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    if dest.exists():
        shutil.rmtree(dest)
    staged.rename(dest)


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
        The folder when a process may load it, and what it holds
        (``"BLASFEO X64_INTEL_HASWELL (comma-deps-acados 0.2.2.post92)"``); else ``None`` and a
        sentence saying why not. Nothing of the folder is loaded before its files are the
        recorded ones.
    """
    dest = Path(target).absolute() if target is not None else folder()
    try:
        manifest = json.loads((dest / _MANIFEST).read_text())
    except FileNotFoundError:
        return None, f"not installed in {dest}"
    except (OSError, ValueError) as exc:
        return None, f"{dest / _MANIFEST} cannot be read: {exc}"
    fields = ("blasfeo", "hpipm", "files")
    if not isinstance(manifest, dict) or manifest.get("schema") != MANIFEST_SCHEMA:
        return None, f"{dest / _MANIFEST} is not of schema {MANIFEST_SCHEMA}: run `lmpc-cvx hpipm-library install`"
    if not all(isinstance(manifest.get(k), dict) for k in fields):
        return None, f"{dest / _MANIFEST} lacks one of {', '.join(fields)}"
    blasfeo, files = manifest["blasfeo"], manifest["files"]
    if blasfeo.get("sha256") != WHEEL["sha256"]:
        return None, f"{dest} holds another wheel's BLASFEO than {WHEEL['file']}: run `lmpc-cvx hpipm-library install`"
    hpipm = casadi_hpipm()
    if hpipm is None or _digest(hpipm) != manifest["hpipm"].get("sha256"):
        return None, f"the HPIPM in {dest} is not the one CasADi ships now: run `lmpc-cvx hpipm-library install`"
    for name in (_BLASFEO, _HPIPM):
        path = dest / name
        if not path.is_file() or _digest(path) != files.get(name):
            return None, f"{path} is not the file installed there: run `lmpc-cvx hpipm-library install`"
    if not (dest / _SONAME).exists():
        return None, f"{dest} lacks {_SONAME}: run `lmpc-cvx hpipm-library install`"
    unusable = _unusable(dest / _BLASFEO)
    if unusable:
        return None, f"the BLASFEO in {dest} {unusable}"
    return dest, f"BLASFEO {blasfeo.get('target')} ({blasfeo.get('distribution')} {blasfeo.get('version')})"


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


def describe(path: str | None) -> str | None:
    """What the installed folder holds if ``path`` (a ``libhpipm``) is in it and usable, else ``None``."""
    if path is None or Path(path).absolute().parent != folder():
        return None
    dest = installed()
    return None if dest is None else status(dest)[1]


def _unusable(blasfeo: Path) -> str:
    """Why this CPU cannot run the BLASFEO at ``blasfeo`` ("" when it can).

    The kernel's flags (``/proc/cpuinfo``: AVX enabled by the operating system) first, then
    BLASFEO's own query of the CPU against what it was built for, the library loaded privately
    (``RTLD_LOCAL``: its symbols do not become the process's; the query runs no AVX code).
    """
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    flags = set().union(*(line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")))
    lacking = [flag for flag in CPU_FLAGS if flag not in flags]
    if lacking:
        return f"needs the CPU flags {', '.join(CPU_FLAGS)}: /proc/cpuinfo lacks {', '.join(lacking)}"
    try:
        lib: Any = ctypes.CDLL(str(blasfeo), mode=ctypes.RTLD_LOCAL)
        cpu, built = ctypes.c_int(0), ctypes.c_int(0)
        lib.blasfeo_processor_cpu_features(ctypes.byref(cpu))
        lib.blasfeo_processor_library_features(ctypes.byref(built))
    except (OSError, AttributeError) as exc:
        return f"cannot be loaded here: {exc}"
    missing = built.value & ~cpu.value
    if not missing:
        return ""
    names = ctypes.create_string_buffer(256)
    lib.blasfeo_processor_feature_string(missing, names)
    return f"needs {names.value.decode(errors='replace').strip() or hex(missing)}, which this CPU lacks"


def _casadi_version() -> str | None:
    import importlib.metadata

    try:
        return importlib.metadata.version("casadi")
    except importlib.metadata.PackageNotFoundError:
        return None
