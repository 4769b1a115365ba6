"""The benchmark's tables under their historical module: the names of :mod:`lmpc_cvx.experiments.benchtable`."""

from __future__ import annotations

from .experiments.benchtable import (
    END,
    START,
    format_bench,
    speed_table,
    update_readme,
)

__all__ = [
    "END",
    "START",
    "format_bench",
    "speed_table",
    "update_readme",
]
