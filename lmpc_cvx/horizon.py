"""What the LMPC and the nonlinear reference share: the data of problem (12).

Both controllers solve (12) over the same horizon with the same cost (12a), bounds
(12d) and contraction constraint (12e); they differ only in the prediction model
(linearized QP or nonlinear NLP). This base class validates the common options and
evaluates the reference and (12e) at the measured state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, as_count, as_positive, as_weight
from .backstepping import Backstepping
from .controller import Controller
from .errors import InvalidArgumentError, UnknownNameError
from .formulation import Contraction, Weights
from .model import INTEGRATORS, NU, NX, FalconModel
from .reference import AugmentedReference, Trajectory, augmented_reference

#: the paper's weights (Section V-A) with R = 1e-4 I as docs/protocol.md establishes
PAPER_Q = (1e5, 1e5, 1e3, 1e2, 1e2, 1e2)
PAPER_R = (1e-4, 1e-4, 1e-4, 1e-4)
PAPER_P = (1e3, 1e3, 1e2, 10.0, 10.0, 10.0)

AUXILIARIES = ("saturated", "unsaturated")


class RecedingHorizonController(Controller):
    """Common options of problem (12), validated; see :class:`~lmpc_cvx.lmpc.LMPC` for their meaning."""

    def __init__(
        self,
        model: FalconModel,
        trajectory: Trajectory,
        *,
        horizon: int,
        dt: float,
        Q: ArrayLike,
        R: ArrayLike,
        P: ArrayLike,
        Kp: ArrayLike,
        Kd: ArrayLike,
        u_max: ArrayLike | None,
        integrator: str,
        contraction: bool,
        auxiliary: str,
    ) -> None:
        if not isinstance(model, FalconModel):
            raise InvalidArgumentError(f"model must be a FalconModel, got {type(model).__name__}")
        self.model = model
        self.trajectory = trajectory
        self.law = Backstepping(model, trajectory, Kp=Kp, Kd=Kd)
        self.horizon = as_count("horizon", horizon, minimum=1)
        self.dt = as_positive("dt", dt)
        self.weights = Weights(
            Q=as_weight("Q", Q, NX, definite=False),
            R=as_weight("R", R, NU, definite=True),
            P=as_weight("P", P, NX, definite=False),
        )
        self.u_max = as_u_max(model.u_max if u_max is None else u_max)
        check_name("integrator", integrator, INTEGRATORS)
        check_name("auxiliary", auxiliary, AUXILIARIES)
        self.integrator = integrator
        self.contraction = bool(contraction)
        self.auxiliary = auxiliary
        self._offsets = np.arange(self.horizon + 1) * self.dt

    def reference(self, t: float) -> AugmentedReference:
        """The augmented reference (7) at ``t, t + dt, .., t + N dt``."""
        return augmented_reference(self.model, self.trajectory, t + self._offsets)

    def contraction_at(
        self, x: FloatArray, t: float, ref: AugmentedReference | None = None
    ) -> tuple[Contraction, FloatArray]:
        """(12e) at the measured state, ``g (u_0 - h_aux) <= 0``, and ``h_sat(x)``."""
        ref0 = (self.reference(t) if ref is None else ref).at(0)
        h, g = self.law.auxiliary(x, t, ref0)
        h_sat = np.clip(h, -self.u_max, self.u_max)
        return Contraction(g=g, h_aux=h_sat if self.auxiliary == "saturated" else h), h_sat


def check_name(label: str, value: object, known: tuple[str, ...]) -> None:
    """Raise :class:`UnknownNameError` naming ``label`` unless ``value`` is one of ``known``."""
    if value not in known:
        raise UnknownNameError(f"{label} must be one of {known}, got {value!r}")


def as_u_max(value: ArrayLike) -> FloatArray:
    """A thrust bound, scalar or per thruster, as a positive vector of 4."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(NU, float(arr))
    if arr.shape != (NU,):
        raise InvalidArgumentError(f"u_max must be a scalar or have shape ({NU},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidArgumentError(f"u_max must be finite and > 0, got {arr.tolist()}")
    return arr
