"""The certification under its historical module: the names of :mod:`lmpc_cvx.control.certify`.

This module re-exports them so that ``from lmpc_cvx.certify import certify, FallbackReason``
keeps working.
"""

from __future__ import annotations

from .control.certify import (
    BOUND_PROJECTION_RTOL,
    CONTRACTION_RTOL,
    REPAIR_RTOL,
    FallbackReason,
    certify,
    fallback_thrust,
)

__all__ = [
    "BOUND_PROJECTION_RTOL",
    "CONTRACTION_RTOL",
    "REPAIR_RTOL",
    "FallbackReason",
    "certify",
    "fallback_thrust",
]
