"""The address of a C function of a loaded library (``ctypes``; no compiler needed).

The compiled callers of :mod:`solvers.native` take a solver's C functions by address.
"""

from __future__ import annotations

import ctypes

__all__ = ["address"]


def address(library: ctypes.CDLL, name: str) -> int:
    """The address of the C function ``name`` of a loaded library.

    Parameters
    ----------
    library : ctypes.CDLL
        The library (for an extension module: ``ctypes.CDLL(module.__file__)``, the module
        already loaded).
    name : str
        The exported symbol.

    Returns
    -------
    int
        The function's address (0 for a symbol without one).

    Raises
    ------
    AttributeError
        If the library does not export ``name``.
    """
    return int(ctypes.cast(getattr(library, name), ctypes.c_void_p).value or 0)
