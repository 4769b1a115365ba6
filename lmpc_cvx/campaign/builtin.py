"""The built-in campaigns, run by name: ``lmpc-cvx campaign run robustness``.

* ``robustness`` extends Tables I and II: the paper's two disturbed cases, the hydrodynamic
  error from 0 to 60 %, a body-frame disturbance of 0-200 N in a random direction, backstepping
  vs the LMPC vs the NMPC. Its size is ``samples`` per level (default 24: 5 levels x 24 samples x
  2 cases x 3 controllers = 720 runs, about 8 minutes on 2 cores; ``--samples`` sets it).
* ``demo`` is the small example of the campaigns guide (docs/campaigns.md; 12 runs, seconds).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any


def robustness() -> dict[str, Any]:
    """The spec of the ``robustness`` campaign.

    Returns
    -------
    dict
        The spec, in the structure of a TOML file.
    """
    return {
        "campaign": {
            "name": "robustness",
            "seed": 2018,
            "samples": 24,
            "description": "Tables I-II extended: model error 0-60 %, disturbance 0-200 N in random directions",
        },
        "base": {"scenarios": ["paper-case1-disturbed", "paper-case2-disturbed"]},
        "controllers": [
            {"controller": "backstepping"},
            {"controller": "lmpc", "backend": "daqp"},
            {"controller": "nmpc"},
        ],
        "grid": {"hydro_error": [0.0, 0.15, 0.3, 0.45, 0.6]},
        "random": {
            "disturbance_magnitude": {"uniform": [0.0, 200.0]},
            "disturbance_direction": {"uniform": [0.0, 2.0 * math.pi]},
        },
    }


def demo() -> dict[str, Any]:
    """The spec of the ``demo`` campaign (the example of docs/campaigns.md).

    Returns
    -------
    dict
        The spec, in the structure of a TOML file.
    """
    return {
        "campaign": {"name": "demo", "seed": 7, "samples": 3, "steps": 60},
        "base": {"scenario": "paper-case1-disturbed"},
        "controllers": [{"controller": "backstepping"}, {"controller": "lmpc", "backend": "daqp"}],
        "grid": {"hydro_error": [0.0, 0.3]},
        "random": {
            "disturbance_magnitude": {"uniform": [0.0, 200.0]},
            "disturbance_direction": {"uniform": [0.0, 6.283185307179586]},
        },
    }


BUILTIN: dict[str, Callable[[], dict[str, Any]]] = {"robustness": robustness, "demo": demo}


def builtin_names() -> list[str]:
    """The names of the built-in campaigns.

    Returns
    -------
    list of str
        ``["robustness", "demo"]``.
    """
    return list(BUILTIN)
