"""Kept for compatibility: the names that ``solvers.base`` defined, now in the modules by job.

:class:`~solvers.Backend`, :class:`~solvers.BackendBase` and :class:`~solvers.LeanAnswer` are
defined in :mod:`solvers.backend`, :class:`~solvers.RawResult` in :mod:`solvers.answers`,
:func:`~solvers.scalar_fields` in :mod:`solvers.extras` (all five exported by :mod:`solvers`),
:func:`~solvers.options.is_integer` and :func:`~solvers.options.is_real` in :mod:`solvers.options`.
"""

from __future__ import annotations

from .answers import RawResult
from .backend import Backend, BackendBase, LeanAnswer
from .extras import scalar_fields
from .options import is_integer, is_real

__all__ = ["Backend", "BackendBase", "LeanAnswer", "RawResult", "is_integer", "is_real", "scalar_fields"]
