"""The check of an HPIPM build named by :data:`~solvers.hpipm_library.LIBRARY_DIR`, run in a child process.

:func:`check_build` solves a small optimal-control QP through this package's bindings and
compares HPIPM's answer with the exact solution of the QP's optimality system.
"""

from __future__ import annotations

import numpy as np

from .errors import NativeSolverError
from .hpipm_native import HPIPMProblem

__all__ = ["check_build"]


def check_build() -> None:
    """Solve a small optimal-control QP with the loaded HPIPM and compare it with its exact solution.

    Three stages of two states and one input, the dynamics, a positive definite cost and,
    on the inputs, bounds far from the optimum: HPIPM's interior point (with its bounds, in
    :class:`~solvers.hpipm_native.HPIPMProblem`) must give the solution of the QP's
    optimality system (the bounds inactive, a linear system solved by NumPy) to 1e-9.

    Raises
    ------
    NativeSolverError
        If HPIPM's status is not success or its solution is off.
    """
    N, nx, nu = 3, [2, 2, 2, 2], [1, 1, 1, 0]
    A, B, b = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]]), np.array([0.01, -0.02])
    Q, R, q = np.diag([2.0, 1.0]), np.array([[0.5]]), np.array([1.0, -1.0])
    bounded = [np.array([0]) if nu[k] else np.zeros(0, dtype=int) for k in range(N + 1)]
    none = [np.zeros(0, dtype=int)] * (N + 1)
    masks = [(np.ones(len(i)), np.ones(len(i))) for i in bounded]
    problem = HPIPMProblem(nx, nu, [0] * (N + 1), none, bounded, none, masks, "robust", {"tol_stat": 1e-12})
    data = problem.data
    for k in range(N + 1):
        if k < N:
            data["A"][k][...], data["B"][k][...], data["b"][k][...] = A.ravel("F"), B.ravel("F"), b
            data["R"][k][...], data["lbu"][k][...], data["ubu"][k][...] = R.ravel("F"), -1e3, 1e3
        data["Q"][k][...], data["q"][k][...] = Q.ravel("F"), q
    problem.set_all()
    status, _ = problem.solve()
    # the exact solution: z = [u_0, x_0, u_1, x_1, u_2, x_2, x_3], the dynamics as equalities
    n = sum(nx) + sum(nu)
    H, g = np.zeros((n, n)), np.zeros(n)
    E, e = np.zeros((2 * N, n)), np.zeros(2 * N)
    starts = np.cumsum([0] + [nu[k] + nx[k] for k in range(N + 1)])
    for k in range(N + 1):
        u, x = slice(starts[k], starts[k] + nu[k]), slice(starts[k] + nu[k], starts[k + 1])
        H[x, x], g[x] = Q, q
        if k < N:
            H[u, u] = R
            rows = slice(2 * k, 2 * k + 2)
            E[rows, x], E[rows, u] = A, B
            E[rows, starts[k + 1] + nu[k + 1] : starts[k + 2]] = -np.eye(2)
            e[rows] = -b
    kkt = np.block([[H, E.T], [E, np.zeros((2 * N, 2 * N))]])
    z = np.linalg.solve(kkt, np.concatenate([-g, e]))[:n]
    got = np.concatenate([np.concatenate((problem.sol["u"][k], problem.sol["x"][k])) for k in range(N + 1)])
    error = float(np.abs(got - z).max())
    if status != 0 or not error <= 1e-9:
        raise NativeSolverError(f"HPIPM's answer to the check QP: status {status}, off by {error:.3g}")
