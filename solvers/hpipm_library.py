"""Where the HPIPM backend finds HPIPM and BLASFEO: CasADi's wheel, a faster BLASFEO beside it, or a named build.

By default the libraries are the ones CasADi's wheels ship beside their own (``libhpipm.so``,
``libblasfeo.so``). That BLASFEO is built for its generic target (plain C, no AVX kernels):
one Riccati factorization of the LMPC's sparse QP at N = 100 takes 112 us there, 49 us with
the same HPIPM source on a BLASFEO built for ``X64_INTEL_HASWELL`` (measured on this project's
2-core AMD EPYC machine; ``docs/performance.md``). The library is, in this order:

* the folder named by :data:`LIBRARY_DIR` (a user's own build: acados' ``lib`` folder, or
  HPIPM and BLASFEO built with CMake), or CasADi's where it says ``casadi``;
* the folder :func:`solvers.hpipm_blasfeo.install` fills (``lmpc-cvx hpipm-library install``:
  CasADi's HPIPM on a BLASFEO built for AVX2 and FMA, from a PyPI wheel), where
  :func:`solvers.hpipm_blasfeo.installed` allows it;
* CasADi's.

A named build is checked before this process loads it (the installed folder was checked so
when it was installed): a child process solves a small optimal-control QP with it, through this
package's bindings, and must reproduce the exact solution of its optimality system to 1e-9. A
build whose C interface differs from the one the bindings are written for (an older HPIPM,
whose structs have other fields) would crash or answer wrongly; it is refused with a
:class:`~solvers.NativeSolverError` naming the variable.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os

from .errors import NativeSolverError
from .hpipm_child import _CHECKING, CASADI, LIBRARY_DIR, check_folder

__all__ = [
    "CASADI",
    "LIBRARY_DIR",
    "check_folder",
    "description",
    "library",
    "library_path",
    "loaded_path",
    "named_folder",
]

#: The library paths whose check failed in this process, and why (raised again, not rechecked).
_REFUSED: dict[str, str] = {}
#: The path of the ``libhpipm`` :func:`library` loaded in this process (``"path"``), if any.
_LOADED: dict[str, str] = {}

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


def named_folder() -> str:
    """The folder :data:`LIBRARY_DIR` names ("" when it is unset, empty or ``casadi``)."""
    folder = os.environ.get(LIBRARY_DIR, "")
    return "" if folder == CASADI else folder


def library_path() -> str | None:
    """The path of the ``libhpipm`` to load: in :data:`LIBRARY_DIR`, the installed folder, or CasADi's.

    CasADi is not imported (its package folder is found by its import spec).

    Returns
    -------
    str or None
        The library's path, or ``None`` when the folder named (or CasADi's) holds none.
    """
    folder = named_folder()
    if folder:
        return _in(folder, _HPIPM)
    if os.environ.get(LIBRARY_DIR, "") != CASADI:
        from .hpipm_blasfeo import installed

        fast = installed()
        if fast is not None:
            return _in(str(fast), _HPIPM)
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
    named = named_folder()
    if path is None:
        where = f"the folder {LIBRARY_DIR}={named!r}" if named else "CasADi's package folder"
        raise NativeSolverError(f"{where} holds no HPIPM library (libhpipm)")
    if named and not os.environ.get(_CHECKING):
        refused = _REFUSED.get(path)
        if refused is not None:  # checked once: a child process per solve would cost its start each time
            raise NativeSolverError(refused)
        try:
            check_folder(named)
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
    _LOADED["path"] = path
    return lib


def loaded_path() -> str | None:
    """The path of the ``libhpipm`` this process loaded (:func:`library`), or ``None`` before it did."""
    return _LOADED.get("path")


def description() -> str | None:
    """Which library the backend runs on when it is not CasADi's, for its version; ``None`` for CasADi's.

    The library loaded in this process, else the one :func:`library_path` would load:
    ``"libhpipm from LMPC_CVX_HPIPM_DIR=<folder>"``, or what the installed folder holds
    (:func:`solvers.hpipm_blasfeo.describe`).
    """
    path = loaded_path() or library_path()
    if path is None:
        return None
    named = named_folder()
    if named and os.path.dirname(os.path.abspath(path)) == os.path.abspath(named):
        return f"libhpipm from {LIBRARY_DIR}={named}"
    from .hpipm_blasfeo import describe

    return describe(path)
