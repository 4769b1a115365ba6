"""
Writing and registering a QP backend
====================================

A backend is any object with a ``name`` and a method ``solve(qp, warm_start=None)`` that
returns a :class:`solvers.QPSolution`. This one hands the QP to SciPy's SLSQP;
registered with :func:`solvers.register`, it is a backend like the built-in ones: the
LMPC takes it by name, and so do ``lmpc-cvx`` commands run in the same process.

Whatever a backend returns, the controller certifies the first thrust against the bounds
(12d) and the contraction constraint (12e) before applying it; the second backend below
answers nonsense on purpose, and the closed loop stays safe.

Run: ``python examples/custom_backend.py [--steps N] [--out DIR]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import Bounds, LinearConstraint, minimize

import solvers
from lmpc_cvx import run_scenario, scenario
from lmpc_cvx.plots import errors_over_time

parser = argparse.ArgumentParser(description="Writing and registering a QP backend.")
parser.add_argument(
    "--steps",
    type=int,
    default=60,
    help="steps of the closed loops (the scenario has 195)",
)
parser.add_argument(
    "--out",
    default="custom_backend-figures",
    help="write the figure here (default: %(default)s)",
)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)


# %%
# The backend
# -----------
# The problem is ``min 0.5 z'Pz + q'z`` subject to ``l <= Az <= u`` and
# ``lb <= z <= ub`` (:class:`solvers.QP`). A solver failure is reported as a
# :class:`solvers.Status`, never raised: the controller then falls back and records why.
class SLSQPBackend:
    """The QP solved by ``scipy.optimize.minimize(method="SLSQP")`` (dense: small QPs).

    Parameters
    ----------
    ftol : float
        SLSQP's tolerance on the objective.
    max_iter : int
        SLSQP's iteration limit.
    """

    name = "scipy-slsqp"

    def __init__(self, ftol: float = 1e-12, max_iter: int = 200) -> None:
        self.ftol, self.max_iter = ftol, max_iter

    def solve(
        self, qp: solvers.QP, warm_start: np.ndarray | None = None
    ) -> solvers.QPSolution:
        tic = time.perf_counter()
        P, q, A = qp.P_dense(), qp.q, qp.A_dense()
        lb, ub = qp.bounds()
        z0 = np.clip(np.zeros(qp.n) if warm_start is None else warm_start, lb, ub)
        # SLSQP's tolerances are absolute: a cost of size 1
        s = 1.0 / max(1.0, float(np.abs(np.diag(P)).max()))
        result = minimize(
            lambda z: s * (0.5 * z @ P @ z + q @ z),
            z0,
            jac=lambda z: s * (P @ z + q),
            method="SLSQP",
            bounds=Bounds(lb, ub),
            constraints=[LinearConstraint(A, qp.l, qp.u)] if qp.m else [],
            options={"ftol": self.ftol, "maxiter": self.max_iter},
        )
        if result.success:
            status = solvers.Status.OPTIMAL
        elif result.status == 9:  # iteration limit
            status = solvers.Status.MAX_ITERATIONS
        else:
            status = solvers.Status.NUMERICAL_ERROR
        x = np.asarray(result.x, dtype=float)
        seconds = time.perf_counter() - tic
        return solvers.QPSolution(
            x=x,
            status=status,
            iterations=int(result.nit),
            solve_time=seconds,
            wall_time=seconds,
            objective=qp.objective(x),
            backend=self.name,
            message=str(result.message),
            qp=qp,
        )


# %%
# Register it
# -----------
# Registering the class makes it a factory: :func:`solvers.get_backend` creates a new
# instance, with the given options, for each controller (each keeps its solver state).
solvers.register(SLSQPBackend)
print("backends:", solvers.available_backends())
backend = solvers.get_backend("scipy-slsqp", ftol=1e-12)
print(
    backend.name,
    "solves a one-off QP:",
    backend.solve(solvers.QP(P=[[2.0]], q=[-2.0], lb=[-0.5], ub=[0.5])).x,
)

# %%
# Use it in an LMPC run
# ---------------------
# The first 6 s of the disturbed Case I with SLSQP and with DAQP: the same thrusts to
# within the solvers' tolerances, so the same tracking. SLSQP is a general NLP method
# and much slower than a QP solver; the time per step shows it.
sc = scenario("paper-case1-disturbed")
runs = {
    name: run_scenario(sc, "lmpc", backend=name, steps=args.steps)
    for name in ("scipy-slsqp", "daqp")
}
for name, run in runs.items():
    m = run.mse
    step_ms = 1e3 * float(np.median(run.step_times()))
    print(
        f"LMPC [{name:11s}] MSE x {m['x']:.5f} y {m['y']:.5f} psi {m['psi']:.5f},",
        f"{step_ms:.2f} ms per step",
    )
du = np.abs(runs["scipy-slsqp"].thrust - runs["daqp"].thrust).max()
print(
    f"largest thrust difference over the run: {du:.2e} N,",
    f"fallbacks: {runs['scipy-slsqp'].fallbacks or 'none'}",
)


# %%
# A backend that is wrong
# -----------------------
# This one wraps a built-in backend through the public API and is registered as an
# object (not a factory): :func:`solvers.get_backend` returns that very object. It
# answers three times DAQP's optimum: "optimal", yet outside the thrust box. Every
# answer is rejected by the certification (reason ``"bounds"``), the saturated auxiliary
# law ``h_sat(x)`` is applied instead, and every applied thrust stays inside the box.
class Overshooting:
    name = "overshooting"

    def __init__(self) -> None:
        self.inner = solvers.get_backend("daqp")

    def solve(
        self, qp: solvers.QP, warm_start: np.ndarray | None = None
    ) -> solvers.QPSolution:
        solution = self.inner.solve(qp, warm_start)
        return dataclasses.replace(solution, x=3.0 * solution.x)


solvers.register(Overshooting())
wrong = run_scenario(sc, "lmpc", backend="overshooting", steps=args.steps)
saturated = run_scenario(sc, "backstepping-sat", steps=args.steps)
print("fallbacks by reason:", wrong.fallbacks)
print("first record:", wrong.records[0].status, wrong.records[0].fallback_reason)
print(f"largest applied thrust {np.abs(wrong.thrust).max():.1f} N (bound 500 N)")
print("the same run as the saturated law:", np.allclose(wrong.x, saturated.x))

fig, ax = plt.subplots(figsize=(7.0, 3.2))
for label, run in {
    **{f"LMPC [{k}]": v for k, v in runs.items()},
    "LMPC [overshooting]": wrong,
}.items():
    err = errors_over_time(run)
    ax.plot(
        run.t,
        np.hypot(err[:, 0], err[:, 1]),
        label=label,
        ls="--" if "daqp" in label else "-",
    )
ax.set(
    xlabel="t [s]",
    ylabel="position error [m]",
    yscale="log",
    title="Disturbed Case I, three backends",
)
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
fig.tight_layout()
path = out / "position_error.png"
fig.savefig(path)
print(f"wrote {path}")

# %%
# The registry is process-wide: remove what was registered.
solvers.unregister("scipy-slsqp")
solvers.unregister("overshooting")
