"""The vehicle model of eq. (6) as a CasADi expression, for the nonlinear MPC.

The same formula as :meth:`VehicleModel.dynamics <lmpc_cvx.vehicles.VehicleModel.dynamics>`,
written once for every vehicle (the Falcon included), on the model's arrays. CasADi is an
optional dependency: it is imported when an expression is built, not with this module.
"""

from __future__ import annotations

from typing import Any

from .model import VehicleModel


def symbolic_dynamics(model: VehicleModel, x: Any, tau: Any) -> Any:
    """``f(x, tau)`` of eq. (6) as a CasADi expression.

    ``eta_dot = R(psi) nu`` and ``nu_dot = M^-1 (tau - C(nu) nu - D(nu) nu)`` with the skew
    ``C(nu) nu = [-a_2 r, a_1 r, a_2 u - a_1 v]``, ``a = M nu`` (zero without Coriolis) and
    ``D(nu) nu = D_linear nu + D_quadratic |nu| nu``, exactly as the NumPy model computes them.

    Parameters
    ----------
    model : VehicleModel
        The vehicle whose ``M``, ``M_inv``, ``D_linear`` and ``D_quadratic`` are used.
    x : casadi.SX or casadi.MX, shape (6, 1)
        The state ``[x, y, psi, surge, sway, r]``.
    tau : casadi.SX or casadi.MX, shape (3, 1)
        The body-frame generalized force ``B u + d``.

    Returns
    -------
    casadi.SX or casadi.MX, shape (6, 1)
        ``xdot``.
    """
    import casadi as ca

    M, M_inv, D_lin, D_quad = ca.DM(model.M), ca.DM(model.M_inv), ca.DM(model.D_linear), ca.DM(model.D_quadratic)
    psi, nu = x[2], x[3:6]
    su, sv, r = nu[0], nu[1], nu[2]
    c, sn = ca.cos(psi), ca.sin(psi)
    force = ca.mtimes(D_lin, nu) + D_quad * ca.fabs(nu) * nu
    if model.vehicle.coriolis:
        a = ca.mtimes(M, nu)
        force = force + ca.vertcat(-a[1] * r, a[0] * r, a[1] * su - a[0] * sv)
    return ca.vertcat(c * su - sn * sv, sn * su + c * sv, r, ca.mtimes(M_inv, tau - force))
