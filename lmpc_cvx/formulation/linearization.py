"""The warm start and the discrete model linearized along it (Section III, steps 1 and 2).

At the measured state ``x(t)``: :func:`rollout` - the nominal discrete model rolled forward ``N``
steps under ``h_sat`` (or along a given thrust guess); :func:`linearize` - the discrete model's
analytic Jacobians along it, ``dx_{k+1} = A_k dx_k + B_k du_k``; :func:`prediction_matrix` - the
condensed prediction ``dx_{1..N} = G (w - w_bar)`` in the normalized thrusts.
"""

from __future__ import annotations

import numpy as np

from .._validation import FloatArray
from ..backstepping import Backstepping
from ..kernels import records
from ..kernels.horizon import rollout_into
from ..kernels.records import Reference, WarmStart
from ..model import NX, FalconModel
from ..reference import AugmentedReference
from ..thrust import ThrustBox, as_box
from ..vehicles.model import VehicleModel
from .problem import Linearization, tracking_error


def rollout(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    bounds: ThrustBox | FloatArray,
    integrator: str = "euler",
    guess: FloatArray | None = None,
    first: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Roll the nominal model (``law.model``) forward from ``x0``.

    Under ``h_sat`` (``h`` clipped to the thrust box) when ``guess`` is None, else under the
    given thrusts (clipped): ``x_bar_0 = x0``, ``x_bar_{k+1} = F(x_bar_k, u_bar_k)`` (no
    disturbance) with ``u_bar_k = h_sat(x_bar_k) = clip(h(x_bar_k), lower, upper)``, ``h``
    evaluated with the reference at ``t_k``, or ``u_bar_k = clip(guess_k, lower, upper)``.
    Runs on the compiled kernels (:func:`lmpc_cvx.kernels.horizon.rollout_into`); the NumPy model
    (:func:`_rollout_numpy`, the readable reference).

    Parameters
    ----------
    law : Backstepping
        The auxiliary law ``h(x) = B^+ tau(x)`` of eq. (23); the steps run on its model (the
        controller's nominal model).
    x0 : ndarray, shape (6,)
        The measured state ``x(t) = [eta, nu]``.
    ref : AugmentedReference
        The reference at ``t_0 .. t_N`` (batched, ``N + 1`` samples; it fixes the horizon ``N``).
    dt : float
        The sampling period [s].
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box of (12d), or a symmetric bound ``u_max`` [N].
    integrator : str
        The discrete model ``F``: ``"euler"`` or ``"rk4"``.
    guess : ndarray, shape (N, n), optional
        A thrust plan [N] to roll out instead of ``h_sat``; clipped to the box.
    first : ndarray, shape (n,), optional
        ``h_sat(x0)`` [N] when the caller has it already; used as ``u_bar_0`` as given
        when ``guess`` is None, ignored otherwise.

    Returns
    -------
    x_bar : ndarray, shape (N + 1, 6)
        The states ``x_bar_0 = x0 .. x_bar_N``.
    u_bar : ndarray, shape (N, n)
        The thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].
    """
    box = as_box(bounds)
    return _rollout_compiled(law, x0, ref, dt, box, integrator, guess, first)


def _rollout_compiled(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    box: ThrustBox,
    integrator: str,
    guess: FloatArray | None,
    first: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """:func:`rollout` on the compiled kernels (:func:`lmpc_cvx.kernels.horizon.rollout_into`), any vehicle."""
    N, n = ref.t.shape[0] - 1, box.n
    plan = np.empty((0, n)) if guess is None else np.ascontiguousarray(guess, dtype=float)
    given = np.empty(0) if (first is None or guess is not None) else np.ascontiguousarray(first, dtype=float)
    reference = Reference(
        np.empty((4, 0, 2)),
        np.ascontiguousarray(ref.eta, dtype=float),
        np.ascontiguousarray(ref.eta_dot, dtype=float),
        np.ascontiguousarray(ref.eta_ddot, dtype=float),
        np.empty((0, 6)),
    )
    ws = WarmStart(np.empty(n), np.empty(n), np.empty(n), np.empty((N + 1, 6)), np.empty((N, n)))
    rollout_into(
        law._vehicle,
        law._gains,
        records.box(box),
        reference,
        np.ascontiguousarray(x0, dtype=float),
        float(dt),
        integrator == "rk4",
        plan,
        given,
        ws,
    )
    return ws.x_bar, ws.u_bar


def _rollout_numpy(
    law: Backstepping,
    x0: FloatArray,
    ref: AugmentedReference,
    dt: float,
    box: ThrustBox,
    integrator: str,
    guess: FloatArray | None,
    first: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """:func:`rollout` on the model's NumPy methods (any vehicle)."""
    model = law.model
    horizon = ref.t.shape[0] - 1
    plan = None if guess is None else box.clip(np.asarray(guess, dtype=float))
    x = np.array(x0, dtype=float)
    xs, us = np.empty((horizon + 1, NX)), np.empty((horizon, box.n))
    xs[0] = x
    for j in range(horizon):
        if plan is not None:
            u = plan[j]
        elif j == 0 and first is not None:
            u = np.asarray(first, dtype=float)
        else:
            h, _ = law.auxiliary(x, ref.t[j], ref.at(j))
            u = box.clip(h)
        x = model.step(x, u, dt, integrator=integrator)
        xs[j + 1], us[j] = x, u
    return xs, us


def linearize(
    model: FalconModel | VehicleModel,
    x_bar: FloatArray,
    u_bar: FloatArray,
    x_ref: FloatArray,
    dt: float,
    integrator: str = "euler",
) -> Linearization:
    """Jacobians of the discrete step along the warm start (batched over the horizon).

    ``A_k = dF/dx`` and ``B_k = dF/du`` at ``(x_bar_k, u_bar_k)``, ``k = 0 .. N-1``, analytic
    (``model.discrete_jacobians``), and the errors ``e_k = x_bar_k - x_d,k``,
    ``k = 1 .. N`` (:func:`~lmpc_cvx.formulation.problem.tracking_error`).

    Parameters
    ----------
    model : FalconModel or VehicleModel
        The prediction model (nominal, no disturbance).
    x_bar : ndarray, shape (N + 1, 6)
        Warm-start states ``x_bar_0 .. x_bar_N``.
    u_bar : ndarray, shape (N, n)
        Warm-start thrusts ``u_bar_0 .. u_bar_{N-1}`` [N].
    x_ref : ndarray, shape (N + 1, 6)
        The reference state ``x_d`` at ``t_0 .. t_N``.
    dt : float
        The sampling period [s].
    integrator : str
        The discrete model ``F``: ``"euler"`` or ``"rk4"``.

    Returns
    -------
    Linearization
        ``x_bar``, ``u_bar``, the Jacobians ``A``, ``B`` and the errors ``e_1 .. e_N``.
    """
    A, B = model.discrete_jacobians(x_bar[:-1], u_bar, dt, integrator=integrator)
    return Linearization(x_bar, u_bar, A, B, tracking_error(x_bar[1:], x_ref[1:]))


def prediction_matrix(lin: Linearization, bounds: ThrustBox | FloatArray) -> FloatArray:
    """``G`` with ``dx_{1..N} = G (w - w_bar)``: block lower triangular, shape (6N, nN).

    Block ``(k, j)`` (state ``k+1``, input ``j <= k``) is ``A_k ... A_{j+1} B_j diag(r)``
    (``u = c + diag(r) w``); built one block row at a time:
    ``G_k = A_k G_{k-1} + [0 .. B_k diag(r) .. 0]``.

    Parameters
    ----------
    lin : Linearization
        The warm start and the Jacobians ``A_k``, ``B_k``.
    bounds : ThrustBox or ndarray, shape (n,)
        The thrust box, or a symmetric bound ``u_max`` [N]: the scaling ``u_k = c + diag(r) w_k``.

    Returns
    -------
    G : ndarray, shape (6N, nN)
        Rows ``dx_1 .. dx_N`` (6 each), columns ``w_0 .. w_{N-1}`` (``n`` each).
    """
    box = as_box(bounds)
    N, nu = lin.horizon, box.n
    Bs = lin.B * box.radius  # d x_{k+1} / d w_k
    G = np.zeros((N, NX, N * nu))
    G[0, :, :nu] = Bs[0]
    for k in range(1, N):
        G[k] = lin.A[k] @ G[k - 1]
        G[k, :, k * nu : (k + 1) * nu] = Bs[k]
    return G.reshape(N * NX, N * nu)
