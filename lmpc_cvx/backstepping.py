"""The Lyapunov-based backstepping law of Section IV-A (eq. 13-24).

It is both the paper's baseline controller and the auxiliary law ``h(x)`` whose
Lyapunov function ``V2`` defines the LMPC's contraction constraint (12e).
All functions accept one state ``(6,)`` with a scalar time, or a batch ``(K, 6)``
with ``K`` times.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validation import (
    FloatArray,
    all_finite,
    as_array,
    as_flag,
    as_time,
    as_weight,
)
from .control.base import Controller, StepRecord
from .errors import InvalidArgumentError
from .kernels import law as law_kernels
from .kernels import records
from .kernels.records import Gains, Reference
from .kernels.reference import augment
from .model import NX, FalconModel, wrap_angle
from .reference import _MIN_SPEED2 as MIN_SPEED2
from .reference import AugmentedReference, Trajectory, as_trajectory, augmented_reference, inertia_force
from .vehicles.frames import reduce_angle
from .vehicles.model import VehicleModel, as_vehicle_model


def _rot(psi: FloatArray, w: FloatArray) -> FloatArray:
    """``R(psi) w`` for a batch of angles and vectors."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack((c * w[..., 0] - s * w[..., 1], s * w[..., 0] + c * w[..., 1], w[..., 2]), axis=-1)


def _rot_t(psi: FloatArray, w: FloatArray) -> FloatArray:
    """``R(psi)^T w`` for a batch of angles and vectors."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack((c * w[..., 0] + s * w[..., 1], -s * w[..., 0] + c * w[..., 1], w[..., 2]), axis=-1)


@dataclass(frozen=True)
class BacksteppingTerms:
    """The intermediate signals of eq. (13)-(16) at a state and time.

    Attributes
    ----------
    eta_tilde : FloatArray
        ``eta - eta_d``, the heading error wrapped to ``(-pi, pi]``.
    eta_tilde_dot : FloatArray
        ``R(psi) v - eta_d'``.
    s : FloatArray
        Eq. (13c): ``eta_tilde' + eta_tilde``.
    nu_r : FloatArray
        Eq. (13b): ``R^T (eta_d' - eta_tilde)``.
    nu_r_dot : FloatArray
        Eq. (37): ``R^T eta_r'' - r Omega(psi) eta_r'``.
    """

    eta_tilde: FloatArray
    eta_tilde_dot: FloatArray
    s: FloatArray
    nu_r: FloatArray
    nu_r_dot: FloatArray


class Backstepping(Controller):
    """The backstepping law ``tau(x)`` of eq. (23) with ``h(x) = B^+ tau(x)``.

    The methods of the law accept one state ``(6,)`` with a scalar time or a batch
    ``(K, 6)`` with ``K`` times, and an optional precomputed ``ref`` (the reference at
    those times) to skip its evaluation.

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The controller's (nominal) model: the Falcon, or any planar vehicle, for which the
        law takes its general form ``tau = M nu_r' + C(nu) nu_r + D(nu) nu_r - R^T (Kp eta~ + Kd s)``
        and ``h = B^+ tau`` (Moore-Penrose for more than 3 thrusters).
    trajectory : Trajectory
        The planar reference ``p(t)``.
    Kp, Kd : ArrayLike
        Gains of eq. (17) and (23): symmetric positive definite 3x3 matrices, or a
        vector (diagonal) or scalar. The paper uses ``Kp = Kd = I``.
    saturate : bool
        When used as a controller, apply ``h_sat(x)``, ``h(x)`` clipped to the per-thruster box
        ``[thrust_lower, thrust_upper]`` (``+-u_max`` for the Falcon), instead of ``h(x)``.
        The paper's baseline (Tables I-II) is unsaturated.
    """

    name = "backstepping"

    def __init__(
        self,
        model: FalconModel | VehicleModel,
        trajectory: Trajectory,
        Kp: ArrayLike = 1.0,
        Kd: ArrayLike = 1.0,
        *,
        saturate: bool = False,
    ) -> None:
        self.model = as_vehicle_model("model", model)
        self.trajectory = as_trajectory("trajectory", trajectory)
        self.Kp = as_weight("Kp", Kp, 3, definite=True)
        self.Kd = as_weight("Kd", Kd, 3, definite=True)
        self.saturate = as_flag("saturate", saturate)
        self.name = "backstepping-sat" if self.saturate else "backstepping"
        self._Kp_arr = np.ascontiguousarray(self.Kp, dtype=float)
        self._Kd_arr = np.ascontiguousarray(self.Kd, dtype=float)
        #: the vehicle's numbers for the compiled single-state route
        self._vehicle = records.vehicle(self.model)
        self._gains = Gains(self._Kp_arr, self._Kd_arr)
        self._t1 = np.empty(1)
        self._ref1 = Reference(
            np.empty((4, 1, 2)), np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3)), np.empty((1, NX))
        )

    # --- reference --------------------------------------------------------------------------
    def reference(self, t: ArrayLike) -> AugmentedReference:
        """The augmented reference (7)-(9) at ``t``.

        Parameters
        ----------
        t : ArrayLike
            A time [s] or a 1-D array of them.

        Returns
        -------
        AugmentedReference
        """
        return augmented_reference(self.model, self.trajectory, t)

    def _ref(self, t: ArrayLike, ref: AugmentedReference | None) -> AugmentedReference:
        if ref is None:
            return self.reference(t)
        if not isinstance(ref, AugmentedReference):
            raise InvalidArgumentError(f"ref must be an AugmentedReference or None, got {type(ref).__name__}")
        return ref

    # --- eq. (13)-(16) ----------------------------------------------------------------------
    def terms(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> BacksteppingTerms:
        """The change of variables of eq. (13).

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        BacksteppingTerms
        """
        x = as_array("x", x, NX)
        ref = self._ref(t, ref)
        if x.shape[:-1] != ref.eta.shape[:-1] and ref.eta.ndim > 1:
            try:
                np.broadcast_shapes(x.shape[:-1], ref.eta.shape[:-1])
            except ValueError as exc:
                raise InvalidArgumentError(
                    f"x of shape {x.shape} does not match the {ref.eta.shape[0]} reference times"
                ) from exc
        psi, nu, r = x[..., 2], x[..., 3:6], x[..., 5]
        eta_tilde = x[..., 0:3] - ref.eta
        # the headings reduced before their difference: the law is 2 pi-periodic at any heading
        eta_tilde[..., 2] = wrap_angle(reduce_angle(psi) - reduce_angle(ref.eta[..., 2]))
        eta_tilde_dot = _rot(psi, nu) - ref.eta_dot
        eta_r_dot = ref.eta_dot - eta_tilde
        eta_r_ddot = ref.eta_ddot - eta_tilde_dot
        c, s_ = np.cos(psi), np.sin(psi)
        # R^T eta_r'' - r Omega(psi) eta_r', Omega of eq. (38)
        omega_term = np.stack(
            (s_ * eta_r_dot[..., 0] - c * eta_r_dot[..., 1], c * eta_r_dot[..., 0] + s_ * eta_r_dot[..., 1], 0.0 * r),
            axis=-1,
        )
        nu_r_dot = _rot_t(psi, eta_r_ddot) - r[..., None] * omega_term
        return BacksteppingTerms(
            eta_tilde=eta_tilde,
            eta_tilde_dot=eta_tilde_dot,
            s=eta_tilde_dot + eta_tilde,
            nu_r=_rot_t(psi, eta_r_dot),
            nu_r_dot=nu_r_dot,
        )

    # --- eq. (23) -----------------------------------------------------------------------------
    def tau(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """Generalized force of eq. (23): ``M v_r' + C v_r + D v_r - R^T Kp eta~ - R^T Kd s``.

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            ``tau``, shape ``(3,)`` or ``(K, 3)``.
        """
        x = as_array("x", x, NX)
        return self._tau(x, self.terms(x, t, ref))

    def _tau(self, x: FloatArray, k: BacksteppingTerms) -> FloatArray:
        m = self.model
        feedback = k.eta_tilde @ self.Kp.T + k.s @ self.Kd.T
        return (
            inertia_force(m, k.nu_r_dot) + m.coriolis_damping_force(x[..., 3:6], k.nu_r) - _rot_t(x[..., 2], feedback)
        )

    def h(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """Thrust allocation by pseudoinverse, ``h(x) = B^+ tau(x)`` (eq. 9, Proposition 2).

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            The thrust [N], shape ``(4,)`` or ``(K, 4)``.
        """
        return self.tau(x, t, ref) @ self.model.B_pinv.T

    def h_sat(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """The saturated auxiliary law ``clip(B^+ tau(x), thrust_lower, thrust_upper)`` (docs/protocol.md).

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            The thrust [N], shape ``(4,)`` or ``(K, 4)``.
        """
        return np.clip(self.h(x, t, ref), self.model.thrust_lower, self.model.thrust_upper)

    # --- eq. (19), (21), (24) -----------------------------------------------------------------
    def V2(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """Lyapunov function of eq. (19): ``1/2 s^T R M R^T s + 1/2 eta~^T Kp eta~``.

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            ``V2``, shape ``()`` or ``(K,)``.
        """
        x = as_array("x", x, NX)
        k = self.terms(x, t, ref)
        s_body = _rot_t(x[..., 2], k.s)
        return 0.5 * np.sum(s_body * inertia_force(self.model, s_body), axis=-1) + 0.5 * np.einsum(
            "...i,ij,...j->...", k.eta_tilde, self.Kp, k.eta_tilde
        )

    def V2_dot(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """Derivative of ``V2`` under the law itself, eq. (24): ``-s^T (D* + Kd) s - eta~^T Kp eta~``.

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            ``dV2/dt``, shape ``()`` or ``(K,)``.
        """
        x = as_array("x", x, NX)
        k = self.terms(x, t, ref)
        s_body = _rot_t(x[..., 2], k.s)
        return -(
            _damping_form(self.model, x[..., 3:6], s_body)
            + np.einsum("...i,ij,...j->...", k.s, self.Kd, k.s)
            + np.einsum("...i,ij,...j->...", k.eta_tilde, self.Kp, k.eta_tilde)
        )

    def V2_dot_along(
        self,
        x: ArrayLike,
        t: ArrayLike,
        thrust: ArrayLike,
        disturbance: ArrayLike | None = None,
        ref: AugmentedReference | None = None,
    ) -> FloatArray:
        """Derivative of ``V2`` along the model (6) with any thrust, eq. (21) with (22).

        ``-s^T D* s + s^T R (tau - M v_r' - C v_r - D v_r) - eta~^T Kp eta~ + s^T Kp eta~``,
        with ``tau = B thrust + disturbance``. It is affine in the thrust with slope
        :meth:`contraction_row`, which is what makes (12e) linear.

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        thrust : ArrayLike
            The applied thrust [N], ``(4,)`` or ``(K, 4)``.
        disturbance : ArrayLike or None
            A body-frame generalized force added to ``B thrust``.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            ``dV2/dt``, shape ``()`` or ``(K,)``.
        """
        x = as_array("x", x, NX)
        k = self.terms(x, t, ref)
        m = self.model
        tau = as_array("thrust", thrust, m.n_thrusters) @ m.B.T
        if disturbance is not None:
            tau = tau + as_array("disturbance", disturbance, 3)
        nu = x[..., 3:6]
        s_body = _rot_t(x[..., 2], k.s)
        residual = tau - inertia_force(m, k.nu_r_dot) - m.coriolis_damping_force(nu, k.nu_r)
        return (
            -_damping_form(m, nu, s_body)
            + np.sum(s_body * residual, axis=-1)
            - np.einsum("...i,ij,...j->...", k.eta_tilde, self.Kp, k.eta_tilde)
            + np.einsum("...i,ij,...j->...", k.s, self.Kp, k.eta_tilde)
        )

    def contraction_row(self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None) -> FloatArray:
        """``g(x) = s^T R(psi) B``, the thrust gradient of ``dV2/dt`` in (12e).

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        numpy.ndarray
            ``g(x)``, shape ``(4,)`` or ``(K, 4)``.
        """
        x = as_array("x", x, NX)
        k = self.terms(x, t, ref)
        return _rot_t(x[..., 2], k.s) @ self.model.B

    def auxiliary(
        self, x: ArrayLike, t: ArrayLike, ref: AugmentedReference | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """``(h(x), g(x))`` from one evaluation of eq. (13): the LMPC's per-step need.

        A single state takes a fast path: the compiled kernels (:mod:`lmpc_cvx.kernels.law`);
        batches take NumPy.

        Parameters
        ----------
        x : ArrayLike
            A state ``(6,)`` or a batch ``(K, 6)``.
        t : ArrayLike
            The time [s], or ``K`` times for a batch.
        ref : AugmentedReference or None
            The reference at ``t``, to reuse one already evaluated.

        Returns
        -------
        tuple of numpy.ndarray
            ``h(x)`` and ``g(x)``.
        """
        x = as_array("x", x, NX)
        ref = self._ref(t, ref)
        if x.ndim == 1 and np.ndim(ref.t) == 0:  # one state: the compiled law
            eta, eta1, eta2 = (np.ascontiguousarray(a, dtype=float) for a in (ref.eta, ref.eta_dot, ref.eta_ddot))
            return law_kernels.law(self._vehicle, self._gains, np.ascontiguousarray(x), eta, eta1, eta2)
        k = self.terms(x, t, ref)
        return self._tau(x, k) @ self.model.B_pinv.T, _rot_t(x[..., 2], k.s) @ self.model.B

    # --- controller interface -----------------------------------------------------------------
    def control(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """Apply ``h(x)`` (or ``h_sat(x)`` when ``saturate=True``).

        ``time_s`` measures the reference and the law; the record's ``V2`` (eq. 19) and
        its rate under the applied thrust on the nominal model (eq. 21; eq. 24 when
        unsaturated) are computed afterwards, outside the timed part.

        Parameters
        ----------
        t : float
            The time [s], finite.
        x : FloatArray
            The measured state, shape ``(6,)``, finite.

        Returns
        -------
        tuple of numpy.ndarray and StepRecord
            The thrust ``(4,)`` and the step's record.

        Raises
        ------
        InvalidArgumentError
            For a non-finite time, a state of the wrong shape or with non-finite entries, or a
            finite state so large that the law overflows (no finite thrust exists to apply).
        """
        t = as_time("t", t)
        x = self.model.check_state(x, "x")
        start = time.perf_counter()
        h = self._compiled_law(t, x)
        ref = None
        if not all_finite(h):
            raise InvalidArgumentError(out_of_range(x, h))
        thrust = np.clip(h, self.model.thrust_lower, self.model.thrust_upper) if self.saturate else h
        elapsed = time.perf_counter() - start
        if ref is None:  # the record's V2 and its rate take the NumPy route, outside the timed part
            ref = self.reference(t)
        record = StepRecord(
            t=float(t),
            time_s=elapsed,
            phases_s={"law": elapsed},
            info={"V2": float(self.V2(x, t, ref)), "V2_dot": float(self.V2_dot_along(x, t, thrust, ref=ref))},
        )
        return thrust, record

    def _compiled_law(self, t: float, x: FloatArray) -> FloatArray:
        """``h(x)`` at one time on the compiled kernels: the reference (7)-(10) and the law (23)."""
        self._t1[0] = t
        kernel = self.trajectory._kernel
        ref = self._ref1
        if kernel is not None:  # a built-in trajectory: compiled too
            kernel[0](self._t1, kernel[1], ref.D)
        else:
            ref = ref._replace(D=np.ascontiguousarray(self.trajectory.derivatives(self._t1), dtype=float))
        if not augment(ref) >= MIN_SPEED2:
            self.reference(t)  # raises, naming the time and the speed
        h, _ = law_kernels.law(self._vehicle, self._gains, x, ref.eta[0], ref.eta_dot[0], ref.eta_ddot[0])
        return h


def out_of_range(x: FloatArray, h: FloatArray) -> str:
    """The message for a finite state at which the law (23) overflows.

    Parameters
    ----------
    x : ndarray, shape (6,)
        The state.
    h : ndarray, shape (4,)
        The non-finite ``h(x)``.

    Returns
    -------
    str
        The message.
    """
    return (
        f"x = {np.array2string(np.asarray(x), precision=4)} is outside the range where the law (23) can be "
        f"evaluated: h(x) = B^+ tau(x) overflowed to {np.array2string(np.asarray(h), precision=4)}"
    )


def _damping_form(model: object, nu: FloatArray, w: FloatArray) -> FloatArray:
    """``w^T D(nu) w`` for batches (``D(nu)`` of eq. 3 for the Falcon)."""
    Dw = np.matmul(model.damping(nu), w[..., None])[..., 0]  # type: ignore[attr-defined]
    return np.sum(w * Dw, axis=-1)
