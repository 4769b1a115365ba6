"""What the receding-horizon controllers share, under its historical module: :mod:`lmpc_cvx.control.horizon`.

This module re-exports its names so that ``from lmpc_cvx.horizon import Plan, Outcome`` keeps
working.
"""

from __future__ import annotations

from .control.horizon import PHASES, Outcome, Plan, RecedingHorizonController, Solved

__all__ = ["PHASES", "Outcome", "Plan", "RecedingHorizonController", "Solved"]
