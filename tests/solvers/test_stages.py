"""The optional stage structure of a QP (solvers.Stages) and the HPIPM backend that reads it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, InvalidArgumentError, Stages, Status, get_backend

from .qp_cases import backend_params, reference, x_error
from .test_backends import check_against_reference

HPIPM = backend_params(["hpipm"])


def ocp_qp(seed: int, N: int = 4, nx: int = 3, nu: int = 2, permute: bool = True) -> QP:
    """A random feasible OCP QP: x_0 free with a box, dynamics, a row at stages 0 and 2, mixed bounds.

    The variables and rows are shuffled (``permute``), and the stages say where they went.
    """
    rng = np.random.default_rng(seed)
    sizes_x, sizes_u = [nx] * (N + 1), [nu] * N + [0]
    ng = [1 if k in (0, 2) else 0 for k in range(N + 1)]
    n = sum(sizes_x) + sum(sizes_u)
    offsets, at = [], 0
    for k in range(N + 1):
        offsets.append((at, at + sizes_x[k]))
        at += sizes_x[k] + sizes_u[k]
    P = np.zeros((n, n))
    for k in range(N + 1):
        size = sizes_x[k] + sizes_u[k]
        M = rng.standard_normal((size, size))
        a = offsets[k][0]
        P[a : a + size, a : a + size] = M @ M.T / size + 0.1 * np.eye(size)
    q = rng.standard_normal(n)
    rows, l, u = [], [], []
    for k in range(N + 1):
        xk, uk = offsets[k]
        if k < N:
            for i in range(nx):
                row = np.zeros(n)
                row[xk : xk + nx] = -0.5 * rng.standard_normal(nx)
                row[uk : uk + nu] = -rng.standard_normal(nu)
                row[offsets[k + 1][0] + i] = 1.0
                b = rng.standard_normal()
                rows.append(row)
                l.append(b)
                u.append(b)
        for _ in range(ng[k]):
            row = np.zeros(n)
            row[xk : xk + nx + sizes_u[k]] = rng.standard_normal(nx + sizes_u[k])
            rows.append(row)
            l.append(-np.inf)
            u.append(0.3)
    A = np.array(rows)
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    for k in range(N + 1):
        xk, uk = offsets[k]
        lb[uk : uk + sizes_u[k]], ub[uk : uk + sizes_u[k]] = -0.4, 0.4
        ub[xk] = 0.5  # one-sided state bounds
        if k == 0:
            lb[xk : xk + nx], ub[xk : xk + nx] = -1.0, 1.0
    m = A.shape[0]
    pos, row_pos = (rng.permutation(n), rng.permutation(m)) if permute else (np.arange(n), np.arange(m))
    # Stage-order variable i is the QP's variable pos[i], stage-order row r the QP's row row_pos[r].
    Pq, Aq = np.empty((n, n)), np.empty((m, n))
    Pq[np.ix_(pos, pos)] = P
    Aq[np.ix_(row_pos, pos)] = A
    qq, lbq, ubq, lq, uq = np.empty(n), np.empty(n), np.empty(n), np.empty(m), np.empty(m)
    qq[pos], lbq[pos], ubq[pos] = q, lb, ub
    lq[row_pos], uq[row_pos] = l, u
    stages = Stages(sizes_x, sizes_u, ng, variables=pos, rows=row_pos)
    return QP(Pq, qq, sp.csc_matrix(Aq), lq, uq, lbq, ubq, stages=stages)


def test_stages_describe_their_sizes() -> None:
    st = Stages([0, 6, 6], [4, 4, 0], [1, 0, 0])
    assert (st.N, st.n, st.m) == (2, 20, 13)
    assert Stages.single(5, 3).n == 5 and Stages.single(5, 3).m == 3
    with pytest.raises(InvalidArgumentError, match="one entry per stage"):
        Stages([0, 6], [4], [1, 0])
    with pytest.raises(InvalidArgumentError, match="integers >= 0"):
        Stages([0, -1], [1, 0], [0, 0])
    with pytest.raises(InvalidArgumentError, match="permutation of 0 .. 19"):
        Stages([0, 6, 6], [4, 4, 0], [1, 0, 0], variables=np.zeros(20, dtype=int))
    with pytest.raises(InvalidArgumentError, match=r"variables must be 20 integers, got shape \(3,\)"):
        Stages([0, 6, 6], [4, 4, 0], [1, 0, 0], variables=[0, 1, 2])


def test_a_qp_checks_its_stages() -> None:
    with pytest.raises(InvalidArgumentError, match=r"stages describe 3 variables and 1 rows .* the QP has 2 and 0"):
        QP(np.eye(2), np.zeros(2), stages=Stages([0, 1], [2, 0], [0, 0]))
    with pytest.raises(InvalidArgumentError, match="stages must be a solvers.Stages or None"):
        QP(np.eye(2), np.zeros(2), stages=(2, 0))  # type: ignore[arg-type]
    qp = QP(np.eye(2), np.zeros(2), stages=Stages.single(2, 0))
    assert qp.structure.stages == Stages.single(2, 0)
    assert qp.structure != QP(np.eye(2), np.zeros(2)).structure  # the stages are part of the structure


@pytest.mark.parametrize("permute", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", HPIPM)
def test_hpipm_solves_a_staged_qp_in_any_order(name: str, seed: int, permute: bool) -> None:
    qp = ocp_qp(seed, permute=permute)
    check_against_reference(name, qp, get_backend(name).solve(qp), reference(qp))


@pytest.mark.parametrize("name", HPIPM)
def test_hpipm_updates_a_staged_qp(name: str) -> None:
    qps = [ocp_qp(seed) for seed in range(3)]
    qps = [dataclasses.replace(qp, stages=qps[0].stages) for qp in qps]  # one order, new numbers
    qps = [ocp_qp(0)] + [dataclasses.replace(qps[0], q=qp.q) for qp in qps[1:]]
    backend = get_backend(name)
    for qp in qps:
        check_against_reference(name, qp, backend.solve(qp), reference(qp))
    assert (backend.setups, backend.updates) == (1, 2)
    bare = backend.bare_call(qps[1])
    assert bare() == 0  # HPIPM's SUCCESS


@pytest.mark.parametrize("name", HPIPM)
def test_hpipm_refuses_a_qp_that_breaks_its_stages(name: str) -> None:
    qp = ocp_qp(0, permute=False)
    P = qp.P_dense().copy()
    P[0, -1] = P[-1, 0] = 0.01  # the first state with the last stage's
    sol = get_backend(name).solve(dataclasses.replace(qp, P=P))
    assert sol.status is Status.SOLVER_ERROR
    assert "P couples variables of different stages" in sol.message
    A = qp.A.toarray()
    first = qp.stages.rows[0] if qp.stages.rows else 0  # a dynamics row of stage 0
    A[first, A[first] == 1.0] = 2.0
    sol = get_backend(name).solve(dataclasses.replace(qp, A=sp.csc_matrix(A)))
    assert sol.status is Status.SOLVER_ERROR and "coefficient of x_{k+1} is not 1" in sol.message
    u = qp.u.copy()
    u[first] += 1.0
    sol = get_backend(name).solve(dataclasses.replace(qp, u=u))
    assert sol.status is Status.SOLVER_ERROR and "not an equality" in sol.message


@pytest.mark.parametrize("name", ["osqp", "piqp", "clarabel"])
def test_other_backends_ignore_the_stages(name: str) -> None:
    pytest.importorskip({"osqp": "osqp", "piqp": "piqp", "clarabel": "clarabel"}[name])
    qp = ocp_qp(1)
    plain = dataclasses.replace(qp, stages=None)
    a, b = get_backend(name).solve(qp), get_backend(name).solve(plain)
    assert a.status is Status.OPTIMAL and x_error(a.x, b.x) == 0.0


@pytest.mark.parametrize("name", HPIPM)
def test_hpipm_on_the_lmpc_sparse_qp(name: str) -> None:
    from lmpc_cvx import FalconModel, Trajectory
    from lmpc_cvx.control.lmpc import LMPC

    lmpc = LMPC(FalconModel(), Trajectory.sine(), "hpipm", form="sparse", horizon=8)
    x0 = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    u, record = lmpc.control(0.0, x0)
    assert record.solver is not None and record.solver.status == Status.OPTIMAL.value
    assert lmpc.builder.stages.N == 8  # the sparse form declares its stages
    reference_lmpc = LMPC(FalconModel(), Trajectory.sine(), "clarabel", form="sparse", horizon=8)
    u_ref, _ = reference_lmpc.control(0.0, x0)
    assert np.max(np.abs(u - u_ref)) <= 1e-6 * 500  # within 1e-6 of the thrust bound [N]
