"""The paper's reproduction under its historical module: the names of :mod:`lmpc_cvx.experiments.reproduce`."""

from __future__ import annotations

from .experiments.reproduce import (
    AXES,
    TABLE_NUMBER,
    TABLES_SCHEMA,
    UNITS,
    default_backend,
    format_tables,
    improvement,
    progress_factory,
    reproduce,
    run_all,
    tables,
    write_figures,
)

__all__ = [
    "AXES",
    "TABLES_SCHEMA",
    "TABLE_NUMBER",
    "UNITS",
    "default_backend",
    "format_tables",
    "improvement",
    "progress_factory",
    "reproduce",
    "run_all",
    "tables",
    "write_figures",
]
