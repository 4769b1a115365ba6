"""Closed loops run in turns, under its historical module: the names of :mod:`lmpc_cvx.experiments.turns`.

This module re-exports them so that ``from lmpc_cvx.turns import run_in_turns`` keeps working.
"""

from __future__ import annotations

from .experiments.turns import Loop, run_in_turns

__all__ = ["Loop", "run_in_turns"]
