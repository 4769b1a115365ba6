"""``lmpc-cvx hpipm-library status | install | remove``: the faster BLASFEO beside CasADi's HPIPM.

``install [--wheel FILE]`` puts a BLASFEO built for AVX2 and FMA (from the PyPI wheel that
:data:`solvers.hpipm_blasfeo.WHEEL` pins) beside a copy of CasADi's HPIPM in the user's cache,
checked in a child process; the HPIPM backend then loads it in every process
(:mod:`solvers.hpipm_blasfeo`). ``status`` says which library a process loads and why;
``remove`` deletes the folder.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any


def add_parser(sub: Any) -> None:
    """Add the ``hpipm-library`` command and its subcommands to the ``lmpc-cvx`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``lmpc-cvx``.
    """
    p = sub.add_parser("hpipm-library", help="HPIPM on a BLASFEO built for AVX2: status, install, remove")
    lsub = p.add_subparsers(dest="library_command", metavar="{status,install,remove}", required=True)
    lsub.add_parser("status", help="which HPIPM library the backend loads, and why")
    i = lsub.add_parser("install", help="download the BLASFEO wheel with pip, check it, install it in the cache")
    i.add_argument("--wheel", default=None, metavar="FILE", help="the pinned wheel, already downloaded")
    lsub.add_parser("remove", help="delete the installed folder (CasADi's library is used again)")


def command(args: argparse.Namespace) -> int:
    """Run ``lmpc-cvx hpipm-library``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``library_command``, and ``wheel`` for ``install``).

    Returns
    -------
    int
        The exit code: 0, or 2 with one line on stderr when the command failed.
    """
    from solvers import NativeSolverError, hpipm_blasfeo
    from solvers.hpipm_library import LIBRARY_DIR, library_path

    try:
        if args.library_command == "install":
            folder = hpipm_blasfeo.install(wheel=args.wheel)
            print(f"installed and checked in {folder}: {hpipm_blasfeo.status(folder)[1]}")
        elif args.library_command == "remove":
            folder = hpipm_blasfeo.folder()
            print(f"removed {folder}" if hpipm_blasfeo.remove() else f"nothing installed in {folder}")
        else:
            usable, why = hpipm_blasfeo.status()
            print(f"installed: {why}" if usable is not None else f"faster BLASFEO: {why}")
            value = os.environ.get(LIBRARY_DIR, "")
            where = f" (as {LIBRARY_DIR}={value} asks)" if value else ""
            print(f"the backend loads: {library_path() or 'no HPIPM library'}{where}")
    except NativeSolverError as exc:
        print(f"lmpc-cvx hpipm-library {args.library_command}: error: {exc}", file=sys.stderr)
        return 2
    return 0
