"""HPIPM's active-set guess (solvers.hpipm_shortcut): exact where it answers, the IPM elsewhere."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import InvalidOptionError, Status, get_backend

from .qp_cases import backend_params, reference
from .test_backends import check_against_reference
from .test_stages import ocp_qp

HPIPM = backend_params(["hpipm"])


def widened(seed: int, width: float) -> object:
    """:func:`ocp_qp` with its bounds and inequality rows ``width`` times wider (fewer active)."""
    qp = ocp_qp(seed, N=6, permute=seed % 2 == 0)
    return dataclasses.replace(qp, lb=qp.lb * width, ub=qp.ub * width, u=np.where(qp.l == qp.u, qp.u, qp.u * width))


@pytest.mark.parametrize("name", HPIPM)
def test_the_guess_is_the_qps_solution_or_gives_way(name: str) -> None:
    """Over QPs with 0, 1-3 and more active inequalities: each answer is the reference's.

    At width 8 the 20 QPs have every case (0 active: 6, 1-3: 9, more or a wrong guess: 5). A
    guessed answer satisfies the KKT conditions to rounding (its dual residual 1e-8 at most,
    against the IPM's 1e-9 stopping tolerance on scaled residuals) and agrees with HPIPM's
    interior point to 1e-7 (the IPM's own error at ``eps_abs = 1e-9`` was 4.3e-8 on such QPs).
    """
    kinds: Counter[str] = Counter()
    for seed in range(20):
        qp = widened(seed, 8.0)
        guess, ipm = get_backend(name).solve(qp), get_backend(name, settings={"guess": False}).solve(qp)
        check_against_reference(name, qp, guess, reference(qp))
        assert guess.status is Status.OPTIMAL and np.abs(guess.x - ipm.x).max() <= 1e-7
        assert "guess_active" not in ipm.extras
        active = guess.extras.get("guess_active")
        if active is None:
            kinds["interior point"] += 1
            assert guess.iterations > 0
            continue
        kinds["none active" if active == 0 else "some active"] += 1
        assert guess.iterations == 0 and guess.message == "SUCCESS (active-set guess)"
        assert guess.dual_residual() <= 1e-8 and guess.primal_residual() <= 1e-9
        assert abs(guess.duality_gap()) <= 1e-8 * max(1.0, abs(guess.objective))
    assert kinds["none active"] and kinds["some active"] and kinds["interior point"], kinds


@pytest.mark.parametrize("name", HPIPM)
def test_the_guess_follows_updates_and_the_bare_call(name: str) -> None:
    qps = [widened(seed, 12.0) for seed in (0, 2, 4)]
    stages = qps[0].stages
    qps = [qps[0]] + [dataclasses.replace(qps[0], q=qp.q, stages=stages) for qp in qps[1:]]
    backend = get_backend(name)
    for qp in qps:
        check_against_reference(name, qp, backend.solve(qp), reference(qp))
    assert backend.updates == 2
    assert backend.bare_call(qps[2])() == 0  # HPIPM's SUCCESS, by the guess or the IPM


@pytest.mark.parametrize("name", HPIPM)
def test_no_guess_with_equalities_beyond_the_dynamics(name: str) -> None:
    """A fixed variable or an equality general row: the guess does not apply, the IPM answers."""
    qp = widened(0, 100.0)
    assert "guess_active" in get_backend(name).solve(qp).extras
    lb, ub = qp.lb.copy(), qp.ub.copy()
    j = int(np.flatnonzero(np.isfinite(lb))[0])
    lb[j] = ub[j] = 0.0
    fixed = dataclasses.replace(qp, lb=lb, ub=ub)
    sol = get_backend(name).solve(fixed)
    check_against_reference(name, fixed, sol, reference(fixed))
    assert "guess_active" not in sol.extras


@pytest.mark.parametrize("name", HPIPM)
def test_the_guess_setting_is_checked(name: str) -> None:
    with pytest.raises(
        InvalidOptionError, match=r"setting 'guess' of backend 'hpipm' must be True or False, got 'yes'"
    ):
        get_backend(name, settings={"guess": "yes"})


@pytest.mark.parametrize("name", HPIPM)
def test_the_guess_on_a_one_stage_horizon(name: str) -> None:
    """N = 1: the dynamics fields of stage 0 are empty (no state at stage 0), as in the LMPC's sparse form."""
    from lmpc_cvx import FalconModel, Trajectory
    from lmpc_cvx.control.lmpc import LMPC

    lmpc = LMPC(FalconModel(), Trajectory.sine(), "hpipm", form="sparse", horizon=1)
    u, record = lmpc.control(0.0, np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert record.solver is not None and record.solver.status == Status.OPTIMAL.value


@pytest.mark.parametrize("name", HPIPM)
def test_a_flat_direction_is_left_to_the_interior_point(name: str) -> None:
    """An input without cost or dynamics: the problem without inequalities is singular.

    HPIPM factors it with its regularized zero pivot and puts the input at -1e15, past its
    bound; the guess holds that bound and the answer is the reference's (the optimum at the
    lower bound, as the input's cost is +1). Whatever the factorization gives along a flat
    direction, the guess's answer is checked for stationarity before it is taken.
    """
    for seed in range(6):
        qp = widened(seed, 100.0)
        st = qp.stages
        j = st.variables[st.nx[0]] if st.variables is not None else st.nx[0]  # stage 0's first input
        P, A, q = qp.P_dense().copy(), qp.A.toarray(), qp.q.copy()
        P[j, :] = P[:, j] = 0.0
        A[:, j] = 0.0
        q[j] = 1.0  # the optimum holds it at its lower bound
        flat = dataclasses.replace(qp, P=P, A=sp.csc_matrix(A), q=q)
        sol = get_backend(name).solve(flat)
        check_against_reference(name, flat, sol, reference(flat))
        assert sol.x[j] == pytest.approx(flat.lb[j], abs=1e-6)
