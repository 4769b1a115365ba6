"""Where the HPIPM backend finds HPIPM and BLASFEO: CasADi's wheel, or a build named by the environment.

By default the libraries are the ones CasADi's wheels ship beside their own (``libhpipm.so``,
``libblasfeo.so``). That BLASFEO is built for its generic target (plain C, no AVX kernels):
one Riccati factorization of the LMPC's sparse QP at N = 100 takes 112 us there, 49 us with
the same HPIPM source on a BLASFEO built for ``X64_INTEL_HASWELL`` (measured on this project's
2-core AMD EPYC machine; ``docs/performance.md``). No package registry ships a faster build,
so a user who has one (acados' ``lib`` folder, or HPIPM and BLASFEO built with CMake) names
its folder in :data:`LIBRARY_DIR`.

Such a library is checked before this process loads it: a child process solves a small
optimal-control QP with it, through this package's bindings, and must reproduce the exact
solution of its optimality system to 1e-9. A build whose C interface differs from the one the
bindings are written for (an older HPIPM, whose structs have other fields) would crash or
answer wrongly; it is refused with a :class:`~solvers.NativeSolverError` naming the variable.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
import subprocess
import sys

from .errors import NativeSolverError

__all__ = ["LIBRARY_DIR", "library", "library_path"]

#: The environment variable naming a folder with ``libhpipm`` and ``libblasfeo`` to use
#: instead of CasADi's (empty or unset: CasADi's).
LIBRARY_DIR = "LMPC_CVX_HPIPM_DIR"
#: Set in the checking child process: it loads the library without checking it again.
_CHECKING = "_LMPC_CVX_HPIPM_CHECKING"
#: The library paths whose check failed in this process, and why (raised again, not rechecked).
_REFUSED: dict[str, str] = {}

_HPIPM = ("libhpipm.so", "libhpipm.dylib", "hpipm.dll", "libhpipm.dll")
_BLASFEO = ("libblasfeo.so", "libblasfeo.dylib", "blasfeo.dll", "libblasfeo.dll")
_SIZES = (
    "d_ocp_qp_dim_strsize",
    "d_ocp_qp_dim_memsize",
    "d_ocp_qp_strsize",
    "d_ocp_qp_memsize",
    "d_ocp_qp_sol_strsize",
    "d_ocp_qp_sol_memsize",
    "d_ocp_qp_ipm_arg_strsize",
    "d_ocp_qp_ipm_arg_memsize",
    "d_ocp_qp_ipm_ws_strsize",
    "d_ocp_qp_ipm_ws_memsize",
)


def _in(folder: str, names: tuple[str, ...]) -> str | None:
    for name in names:
        path = os.path.join(folder, name)
        if os.path.exists(path):
            return path
    return None


def library_path() -> str | None:
    """The path of the ``libhpipm`` to load: in :data:`LIBRARY_DIR` when set, else CasADi's.

    CasADi is not imported (its package folder is found by its import spec).

    Returns
    -------
    str or None
        The library's path, or ``None`` when the folder named (or CasADi's) holds none.
    """
    folder = os.environ.get(LIBRARY_DIR, "")
    if folder:
        return _in(folder, _HPIPM)
    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.submodule_search_locations:
        return None
    for candidate in spec.submodule_search_locations:
        path = _in(candidate, _HPIPM)
        if path is not None:
            return path
    return None


@functools.cache
def library() -> ctypes.CDLL:
    """HPIPM's shared library, loaded once (BLASFEO first, globally, for its symbols).

    Returns
    -------
    ctypes.CDLL
        The library, with the result types of its size functions set.

    Raises
    ------
    NativeSolverError
        If there is no HPIPM library (in CasADi's folder, or in the folder of
        :data:`LIBRARY_DIR`), if it cannot be loaded, or if a library named by
        :data:`LIBRARY_DIR` fails :func:`~solvers.hpipm_check.check_build`.
    """
    path = library_path()
    named = os.environ.get(LIBRARY_DIR, "")
    if path is None:
        where = f"the folder {LIBRARY_DIR}={named!r}" if named else "CasADi's package folder"
        raise NativeSolverError(f"{where} holds no HPIPM library (libhpipm)")
    if named and not os.environ.get(_CHECKING):
        refused = _REFUSED.get(path)
        if refused is not None:  # checked once: a child process per solve would cost its start each time
            raise NativeSolverError(refused)
        try:
            _check_in_child(named)
        except NativeSolverError as exc:
            _REFUSED[path] = str(exc)
            raise
    blasfeo = _in(os.path.dirname(path), _BLASFEO)
    try:
        if blasfeo is not None:
            ctypes.CDLL(blasfeo, mode=ctypes.RTLD_GLOBAL)
        lib = ctypes.CDLL(path)
    except OSError as exc:
        raise NativeSolverError(f"HPIPM's library {path} cannot be loaded: {exc}") from None
    for name in _SIZES:
        getattr(lib, name).restype = ctypes.c_size_t
    return lib


def _check_in_child(folder: str) -> None:
    """:func:`~solvers.hpipm_check.check_build` in a child process; a crash or a wrong answer there raises here.

    The child runs isolated (``-I``: neither the working directory nor ``PYTHON*`` variables on
    its path) with this package's folder first on ``sys.path``, so that it checks these
    bindings; it must print ``OK`` (an interpreter that does not run ``-c``, a frozen
    application, does not).
    """
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if not sys.executable:
        raise NativeSolverError(f"the HPIPM in {LIBRARY_DIR}={folder!r} cannot be checked: no Python executable")
    code = (
        f"import sys; sys.path.insert(0, {package_root!r}); "
        "from solvers.hpipm_check import check_build; check_build(); print('OK')"
    )
    env = {**os.environ, _CHECKING: "1"}
    try:
        done = subprocess.run([sys.executable, "-I", "-c", code], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NativeSolverError(f"the check of the HPIPM in {LIBRARY_DIR}={folder!r} did not run: {exc}") from None
    if done.returncode != 0 or done.stdout.strip().splitlines()[-1:] != ["OK"]:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise NativeSolverError(
            f"the HPIPM in {LIBRARY_DIR}={folder!r} failed its check (exit code {done.returncode}: {last}); "
            "the bindings need the C interface of the HPIPM that CasADi 3.8 ships (for example HPIPM's "
            f"sources of 2026 built with CMake); or unset {LIBRARY_DIR} to use CasADi's"
        )
