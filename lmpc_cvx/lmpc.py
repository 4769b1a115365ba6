"""The LMPC controller under its historical module: the names of :mod:`lmpc_cvx.control.lmpc`.

This module re-exports them so that ``from lmpc_cvx.lmpc import LMPC, make_backend`` keeps
working.
"""

from __future__ import annotations

from .control.lmpc import (
    FORMS,
    LMPC,
    PREDICTION_SPEED_LIMIT,
    STATUS_REASONS,
    WARM_STARTS,
    checked_answer,
)
from .control.lmpc import accepts_time_limit as accepts_time_limit
from .control.lmpc import make_backend as make_backend

__all__ = ["FORMS", "LMPC", "PREDICTION_SPEED_LIMIT", "STATUS_REASONS", "WARM_STARTS", "checked_answer"]
