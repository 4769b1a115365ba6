"""The NMPC's NLP solved in extended precision: the yardstick of the NMPC reference's accuracy.

The NLP of :func:`lmpc_cvx.control.nlp.horizon_nlp` with the states eliminated (single
shooting): its cost is a function of the normalized thrusts ``w`` alone, the model rolled out
by explicit Euler from the measured state. :class:`ExtendedNLP` evaluates it in long double
(``np.longdouble``: a 64-bit mantissa on x86-64, unit roundoff 5.4e-20 against double's
1.1e-16) and differentiates it by complex steps in ``np.clongdouble`` (a derivative exact to
rounding, no difference quotient). :meth:`ExtendedNLP.solve` polishes a double-precision
answer by Newton's method on the KKT system of the active set that answer shows (the thrust
bounds at +-1 and (12e)), the residual in long double and the Newton matrix (the exact
Hessian, from CasADi) in double, so it converges to the long-double KKT point.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lmpc_cvx.formulation.problem import stage_weights

LD, CLD = np.longdouble, np.clongdouble
#: whether long double carries more digits than double here (not on every platform)
EXTENDED = float(np.finfo(LD).eps) < 1e-18
#: a bound or (12e) within this (in w) of the answer is taken as active at first
ACTIVE = 1e-5


def _inverse3(M: np.ndarray) -> np.ndarray:
    """The inverse of a 3 x 3 matrix in long double (its adjugate over its determinant)."""
    M = M.astype(LD)
    adj = np.empty((3, 3), dtype=LD)
    for i in range(3):
        for j in range(3):
            rows = [r for r in range(3) if r != j]
            cols = [c for c in range(3) if c != i]
            minor = M[rows[0], cols[0]] * M[rows[1], cols[1]] - M[rows[0], cols[1]] * M[rows[1], cols[0]]
            adj[i, j] = minor if (i + j) % 2 == 0 else -minor
    return adj / (M[0] @ adj[:, 0])


class ExtendedNLP:
    """Problem (12) of an NMPC in its thrusts alone, in long double.

    Parameters
    ----------
    nmpc : NMPC
        An NMPC with the Euler integrator (its model, weights, box, horizon and ``dt``).
    """

    def __init__(self, nmpc: Any) -> None:
        assert nmpc.integrator == "euler"
        m = nmpc.model
        self.nmpc, self.N, self.n, self.dt = nmpc, nmpc.horizon, nmpc.box.n, LD(nmpc.dt)
        self.Minv, self.M = _inverse3(np.asarray(m.M)), np.asarray(m.M, dtype=LD)
        self.D, self.Dq = np.asarray(m.D_linear, dtype=LD), np.asarray(m.D_quadratic, dtype=LD)
        self.B, self.coriolis = np.asarray(m.B, dtype=LD), bool(m.vehicle.coriolis)
        self.c, self.r = np.asarray(nmpc.box.center, dtype=LD), np.asarray(nmpc.box.radius, dtype=LD)
        self.W, self.R = stage_weights(nmpc.weights, self.N).astype(LD), np.asarray(nmpc.weights.R, dtype=LD)
        self._hessian = self._casadi_hessian()

    def cost(self, w: np.ndarray, p: np.ndarray) -> Any:
        """The NLP's cost at the thrusts ``w`` (``N n``; long double or complex long double)."""
        dtype = w.dtype
        w = w.reshape(self.N, self.n)
        x = p[:6].astype(dtype)
        x_ref = p[6 : 6 + 6 * self.N].reshape(self.N, 6)
        J = dtype.type(0)
        for k in range(self.N):
            u = self.c + self.r * w[k]
            psi, nu = x[2], x[3:]
            cos, sin = np.cos(psi), np.sin(psi)
            eta_dot = np.array([cos * nu[0] - sin * nu[1], sin * nu[0] + cos * nu[1], nu[2]], dtype=dtype)
            x = x + self.dt * np.concatenate((eta_dot, self._acceleration(nu, self.B @ u)))
            e = x - x_ref[k]
            J = J + e @ self.W[k] @ e + u @ self.R @ u
        return J

    def _acceleration(self, nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``M^-1 (tau - C(nu) nu - D(nu) nu)``; ``|nu|`` by the sign of the real part (complex steps)."""
        magnitude = np.where(nu.real >= 0, nu, -nu)
        force = self.D @ nu + self.Dq * magnitude * nu
        if self.coriolis:
            a = self.M @ nu
            force = force + np.array([-a[1] * nu[2], a[0] * nu[2], a[1] * nu[0] - a[0] * nu[1]], dtype=nu.dtype)
        return self.Minv @ (tau - force)

    def gradient(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The cost's gradient by complex steps (``h = 1e-300``), in long double."""
        h = LD(1e-300)
        g = np.empty(w.size, dtype=LD)
        for j in range(w.size):
            wc = w.astype(CLD)
            wc[j] += 1j * h
            g[j] = self.cost(wc, p).imag / h
        return g

    def _casadi_hessian(self) -> Any:
        """The cost's exact Hessian in double, by CasADi on the NMPC's own model ``F(x, w)``."""
        import casadi as ca

        N, n = self.N, self.n
        w, p = ca.SX.sym("w", N * n), ca.SX.sym("p", 6 + 6 * N)
        x, J = p[:6], 0
        R = ca.DM(np.asarray(self.R, dtype=float))
        for k in range(N):
            wk = w[k * n : (k + 1) * n]
            x = self.nmpc.step_function(x, wk)
            e = x - p[6 + 6 * k : 12 + 6 * k]
            u = ca.DM(np.asarray(self.c, dtype=float)) + ca.DM(np.asarray(self.r, dtype=float)) * wk
            J += ca.dot(e, ca.mtimes(ca.DM(np.asarray(self.W[k], dtype=float)), e)) + ca.dot(u, ca.mtimes(R, u))
        return ca.Function("H", [w, p], [ca.hessian(J, w)[0]])

    def solve(self, t: float, x: np.ndarray, w0: np.ndarray, rounds: int = 4) -> tuple[np.ndarray, bool]:
        """The KKT point of the NLP at ``(t, x)`` near the answer ``w0`` (``N n``), and whether it is one.

        The active set read off ``w0`` is corrected after each Newton solve as a primal-dual
        active-set method does (a bound or (12e) violated becomes active, one whose multiplier
        has the wrong sign inactive), up to ``rounds`` times. Returns the thrusts ``w`` (long
        double) and whether they are a KKT point: inside the box and (12e), the multipliers of
        the active ones of the right sign.
        """
        nmpc = self.nmpc
        ref = nmpc.reference(t)
        contraction, _ = nmpc.contraction_at(x, t, ref)
        p = nmpc.parameters(x, ref, contraction).astype(LD)
        row = np.zeros(self.N * self.n, dtype=LD)
        row[: self.n], rhs = p[6 + 6 * self.N : 6 + 6 * self.N + self.n], p[-1]
        w = np.asarray(w0, dtype=LD).reshape(-1).copy()
        upper, lower = w >= 1 - ACTIVE, w <= -1 + ACTIVE
        active = bool(abs(float(row @ w - rhs)) < ACTIVE)
        for _ in range(rounds):
            w[upper], w[lower] = 1, -1
            free = ~(upper | lower)
            on_row = active and bool(np.any(row[free] != 0))  # (12e) on fixed thrusts only: their bounds'
            lam = self._newton(w, p, free, row if on_row else None, rhs)
            bounds = -(self.gradient(w, p) + lam * row)  # >= 0 at an upper bound, <= 0 at a lower one
            violated = free & (np.abs(w) > 1)
            wrong = (upper & (bounds < 0)) | (lower & (bounds > 0))
            row_violated = not active and row @ w - rhs > 0
            if not (violated.any() or wrong.any() or row_violated or lam < 0):
                return w.reshape(self.N, self.n), bool(row @ w - rhs <= 1e-15 * max(1.0, abs(float(rhs))))
            upper, lower = (upper | (violated & (w > 0))) & ~wrong, (lower | (violated & (w < 0))) & ~wrong
            active = (active or row_violated) and not lam < 0
        return w.reshape(self.N, self.n), False

    def _newton(self, w: np.ndarray, p: np.ndarray, free: np.ndarray, row: np.ndarray | None, rhs: Any) -> Any:
        """Newton's method on the free thrusts of ``w`` (in place), with (12e) as an equality if ``row``.

        Returns (12e)'s multiplier (0 without the row).
        """
        lam = LD(0)
        for _ in range(8):  # quadratic convergence: 2-3 iterations from a solver's answer
            H = np.asarray(self._hessian(np.asarray(w, dtype=float), np.asarray(p[: 6 + 6 * self.N], dtype=float)))
            residual = self.gradient(w, p)[free] + (0 if row is None else lam * row[free])
            if row is None:
                step = np.linalg.solve(H[np.ix_(free, free)], -np.asarray(residual, dtype=float))
                w[free] += step.astype(LD)
            else:
                a = np.asarray(row[free], dtype=float)
                K = np.block([[H[np.ix_(free, free)], a[:, None]], [a[None, :], np.zeros((1, 1))]])
                step = np.linalg.solve(K, -np.append(np.asarray(residual, dtype=float), float(row @ w - rhs)))
                w[free] += step[:-1].astype(LD)
                lam += LD(step[-1])
            if np.max(np.abs(step[: int(free.sum())]), initial=0.0) <= 1e-17:  # below double's resolution of w
                break
        return lam
