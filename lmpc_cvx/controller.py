"""The controller interface under its historical module: the names of :mod:`lmpc_cvx.control.base`.

This module re-exports them so that ``from lmpc_cvx.controller import Controller, StepRecord``
keeps working.
"""

from __future__ import annotations

from .control.base import STATUS_FALLBACK, STATUS_OK, Controller, SolverInfo, StepRecord

__all__ = ["STATUS_FALLBACK", "STATUS_OK", "Controller", "SolverInfo", "StepRecord"]
