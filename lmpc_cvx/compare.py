"""The solver comparison under its historical module: the names of :mod:`lmpc_cvx.experiments.compare`."""

from __future__ import annotations

from .experiments.compare import (
    COMPARE_SCHEMA,
    REFERENCE_BACKEND,
    compare,
    format_compare,
)

__all__ = [
    "COMPARE_SCHEMA",
    "REFERENCE_BACKEND",
    "compare",
    "format_compare",
]
