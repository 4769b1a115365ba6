"""The check of an HPIPM build in a child process, and the environment variable that names a build.

:func:`check_folder` runs :func:`~solvers.hpipm_check.check_build` on a folder's ``libhpipm`` and
``libblasfeo`` in a child process, so that a build whose C interface differs from the bindings'
crashes there, not in the caller's process. :mod:`solvers.hpipm_library` checks a build named by
:data:`LIBRARY_DIR` so before loading it; :func:`solvers.hpipm_blasfeo.install` checks the
folder it installs.
"""

from __future__ import annotations

import os
import subprocess
import sys

from .errors import NativeSolverError

__all__ = ["CASADI", "LIBRARY_DIR", "check_folder"]

#: The environment variable naming a folder with ``libhpipm`` and ``libblasfeo`` to use
#: instead of CasADi's (``casadi``: CasADi's; empty or unset: the installed faster BLASFEO's
#: folder where there is one, else CasADi's).
LIBRARY_DIR = "LMPC_CVX_HPIPM_DIR"
#: The value of :data:`LIBRARY_DIR` that asks for CasADi's library.
CASADI = "casadi"
#: Set in the checking child process: it loads the library without checking it again.
_CHECKING = "_LMPC_CVX_HPIPM_CHECKING"


def check_folder(folder: str, named: bool = True) -> None:
    """:func:`~solvers.hpipm_check.check_build` on ``folder``'s libraries in a child process.

    A crash or a wrong answer there raises :class:`~solvers.NativeSolverError` here, naming
    :data:`LIBRARY_DIR` where it named the folder (``named``).

    The child runs isolated (``-I``: neither the working directory nor ``PYTHON*`` variables on
    its path) with this package's folder first on ``sys.path``, so that it checks these
    bindings; it must print ``OK`` (an interpreter that does not run ``-c``, a frozen
    application, does not).
    """
    where = f"{LIBRARY_DIR}={folder!r}" if named else repr(folder)
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if not sys.executable:
        raise NativeSolverError(f"the HPIPM in {where} cannot be checked: no Python executable")
    code = (
        f"import sys; sys.path.insert(0, {package_root!r}); "
        "from solvers.hpipm_check import check_build; check_build(); print('OK')"
    )
    env = {**os.environ, _CHECKING: "1", LIBRARY_DIR: folder}
    try:
        done = subprocess.run([sys.executable, "-I", "-c", code], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NativeSolverError(f"the check of the HPIPM in {where} did not run: {exc}") from None
    if done.returncode != 0 or done.stdout.strip().splitlines()[-1:] != ["OK"]:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        advice = f"; or unset {LIBRARY_DIR} to use CasADi's" if named else ""
        raise NativeSolverError(
            f"the HPIPM in {where} failed its check (exit code {done.returncode}: {last}); "
            "the bindings need the C interface of the HPIPM that CasADi 3.8 ships (for example HPIPM's "
            f"sources of 2026 built with CMake){advice}"
        )
