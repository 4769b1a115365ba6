"""The per-step time budget under its historical module: the names of :mod:`lmpc_cvx.control.budget`.

This module re-exports them so that ``from lmpc_cvx.budget import StepClock, SolveWorker`` keeps
working.
"""

from __future__ import annotations

from .control.budget import BudgetExceeded, SolveWorker, StepClock

__all__ = ["BudgetExceeded", "SolveWorker", "StepClock"]
