"""The controller interface shared by backstepping, the LMPC and the nonlinear reference.

A controller maps the measured ``(t, x)`` to the thrust to apply and a
:class:`StepRecord` of the step, which the closed-loop simulation stores.
"""

from __future__ import annotations

import abc
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ._validation import FloatArray

#: Status of a step whose thrust came from the controller's own law or optimizer.
STATUS_OK = "ok"
#: Status of a step whose optimizer result was rejected and replaced by h_sat(x).
STATUS_FALLBACK = "fallback"


@dataclass
class StepRecord:
    """What happened at one control step.

    Attributes
    ----------
    t:
        Time of the step [s].
    status:
        ``"ok"`` or ``"fallback"`` (the optimizer's answer was replaced by the auxiliary law).
    fallback_reason:
        Why the answer was replaced (``None`` when it was not).
    time_s:
        Wall time spent in the controller for this step [s].
    phases_s:
        The same time split into phases (e.g. ``warm_start``, ``build``, ``solve``) [s].
    info:
        Controller-specific numbers worth inspecting (``V2``, ``V2_dot``, ``iterations``,
        ``objective``, ``contraction_margin``, solver status, ...). JSON-serializable.
    """

    t: float
    status: str = STATUS_OK
    fallback_reason: str | None = None
    time_s: float = 0.0
    phases_s: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        return _jsonable(asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StepRecord:
        """Inverse of :meth:`to_dict`."""
        return cls(
            t=float(data["t"]),
            status=str(data.get("status", STATUS_OK)),
            fallback_reason=data.get("fallback_reason"),
            time_s=float(data.get("time_s", 0.0)),
            phases_s={k: float(v) for k, v in data.get("phases_s", {}).items()},
            info=dict(data.get("info", {})),
        )


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if np.isfinite(v) else None
    return value


class Controller(abc.ABC):
    """A feedback law ``(t, x) -> thrust`` with a record of each step."""

    #: short name used in results and on the command line
    name: str = "controller"
    #: QP or NLP backend name, ``None`` where there is none
    backend: str | None = None

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget any state kept between steps (warm starts); called by ``simulate``."""

    @abc.abstractmethod
    def control(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """Return the thrust to apply at ``(t, x)`` and the step's record."""
