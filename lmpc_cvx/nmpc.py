"""The nonlinear MPC reference under its historical module: the names of :mod:`lmpc_cvx.control.nmpc`.

The controller is :mod:`lmpc_cvx.control.nmpc` and its CasADi NLP :mod:`lmpc_cvx.control.nlp`;
this module re-exports their names so that ``from lmpc_cvx.nmpc import NMPC, METHODS`` keeps
working.
"""

from __future__ import annotations

from .control.nlp import IPOPT_WARM_OPTIONS, METHODS, STATUS_REASONS, nlp_rejection
from .control.nmpc import NLP_PHASES, NMPC

__all__ = ["IPOPT_WARM_OPTIONS", "METHODS", "NLP_PHASES", "NMPC", "STATUS_REASONS", "nlp_rejection"]
