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
    """Updates answered by the guess and by the interior point in turn (the IPM packs the QP
    only when it runs): each answer is the reference's, and the bare call gives SUCCESS."""
    base = widened(0, 8.0)
    qps = [dataclasses.replace(base, q=base.q * f) for f in (0.01, 5.0, 1.0, 5.0, 0.01)]
    backend = get_backend(name)
    paths = []
    for qp in qps:
        sol = backend.solve(qp)
        check_against_reference(name, qp, sol, reference(qp))
        paths.append("guess" if "guess_active" in sol.extras else "ipm")
    assert paths == ["guess", "ipm", "guess", "ipm", "guess"]
    assert (backend.setups, backend.updates) == (1, 4)
    assert backend.bare_call(qps[1])() == 0 and backend.bare_call(qps[2])() == 0  # the IPM's and the guess's


@pytest.mark.parametrize("name", HPIPM)
def test_no_guess_with_equalities_beyond_the_dynamics(name: str) -> None:
    """A fixed variable: the guess does not apply, the IPM answers (an equality general row is
    refused alike, by the same check of HPIPM's equalities, ``ActiveSetGuess.applies``)."""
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


def flat_last_stage(seed: int, permute: bool) -> object:
    """:func:`ocp_qp` (N = 4) with a flat direction: the last state without cost or bounds, and
    stage N - 1's first input without cost in ``P`` but a linear cost of +1 (its optimum: its
    lower bound). Without the inequalities the problem is singular along that input."""
    qp = ocp_qp(seed, N=4, permute=permute)
    vs, vk, vl, *_ = qp.stages.layout()
    N = qp.stages.N
    last = np.flatnonzero((vs == N) & (vk == 0))
    j = int(np.flatnonzero((vs == N - 1) & (vk == 1) & (vl == 0))[0])
    P, q = qp.P_dense().copy(), qp.q.copy()
    P[last, :] = P[:, last] = 0.0
    q[last] = 0.0
    P[j, :] = P[:, j] = 0.0
    q[j] = 1.0
    lb, ub = qp.lb * 50, qp.ub * 50
    lb[last], ub[last] = -np.inf, np.inf
    u = np.where(qp.l == qp.u, qp.u, qp.u * 50)
    return dataclasses.replace(qp, P=sp.csc_matrix(P), q=q, lb=lb, ub=ub, u=u), j


@pytest.mark.parametrize("permute", [False, True])
@pytest.mark.parametrize("name", HPIPM)
def test_a_flat_direction_is_not_taken_from_the_guess(name: str, permute: bool) -> None:
    """HPIPM factors the singular problem with a regularized zero pivot and puts the flat input
    at about -1e15; holding its bound, the guess's sum cancels numbers of that size and breaks
    the dynamics of the cost-free last state by 1e-2 (measured), while its multipliers still
    look right. The check on the QP's own numbers (every row, the dynamics included) refuses
    it, and the interior point answers: feasible to 1e-8, the reference's solution."""
    for seed in range(4):
        qp, j = flat_last_stage(seed, permute)
        sol = get_backend(name).solve(qp)
        assert sol.status is Status.OPTIMAL and sol.primal_residual() <= 1e-8
        assert sol.objective == pytest.approx(reference(qp).objective, rel=1e-7, abs=1e-7)
        assert sol.x[j] == pytest.approx(qp.lb[j], abs=1e-6)
        assert "guess_active" not in sol.extras  # refused: the interior point's answer


@pytest.mark.parametrize("name", HPIPM)
def test_a_nan_fails_the_kkt_check(name: str) -> None:
    """The check counts a NaN as the worst residual (a comparison with NaN is false), compiled
    (CSC matrices) and in NumPy (dense ones), and both give the same residuals."""
    from solvers.hpipm_shortcut import kkt_residuals

    base = widened(0, 100.0)
    rng = np.random.default_rng(3)
    point = (rng.standard_normal(base.n), rng.standard_normal(base.m), rng.standard_normal(base.n))
    forms = [
        dataclasses.replace(base, P=sp.csc_matrix(base.P_dense()), A=sp.csc_matrix(base.A)),
        dataclasses.replace(base, P=base.P_dense(), A=base.A.toarray()),
    ]
    compiled, dense = (kkt_residuals(qp, *point) for qp in forms)
    assert np.allclose(compiled, dense, rtol=1e-12)  # a multiplier on an infinite side: inf in both
    no_multipliers = (point[0], np.zeros(base.m), np.zeros(base.n))
    compiled, dense = (kkt_residuals(qp, *no_multipliers) for qp in forms)
    assert np.allclose(compiled, dense, rtol=1e-12) and all(np.isfinite(compiled))
    for qp in forms:
        x = point[0].copy()
        x[0] = np.nan
        dual, _, primal, _ = kkt_residuals(qp, x, *point[1:])
        assert dual == np.inf and primal == np.inf


@pytest.mark.parametrize("name", HPIPM)
def test_the_compiled_load_and_check_are_the_numpy_ones(name: str) -> None:
    """The backend's compiled load (``hpipm_kernels.load_block``) fills HPIPM's block bit for bit
    as its NumPy route does, and names the same broken structure; the compiled check of a guess
    (``guess_kkt``) accepts where the NumPy route does, with its ``x``, ``y``, ``y_bounds`` bit for bit."""
    from solvers.hpipm_kernels import load_block, load_block_numpy

    checked = 0
    for seed in range(6):
        qp = widened(seed, 8.0)
        backend = get_backend(name)
        backend.solve(qp)
        args = backend._bases, backend._values_buffer, backend._gather, backend._sign
        P, A, (lb, ub) = backend._P_values(qp), qp.A_data(), qp.bounds()
        blocks = []
        for load in (load_block, load_block_numpy):
            block = np.full_like(backend._problem.block, np.nan)
            assert load((P, A, qp.q, qp.l, qp.u, lb, ub), *args, block, backend._checks) == 0
            blocks.append(block)
        assert np.array_equal(blocks[0], blocks[1]) and np.isfinite(blocks[0]).all()
        broken = A.copy()
        broken[backend._checks[2][0]] = 2.0  # a dynamics coefficient of x_{k+1}
        sources = (P, broken, qp.q, qp.l, qp.u, lb, ub)
        codes = [load(sources, *args, blocks[0], backend._checks) for load in (load_block, load_block_numpy)]
        assert codes[0] == codes[1] == 3
        backend._load(qp)
        answer = backend._guess.solve()
        if answer is None:
            continue
        compiled, numpy = backend._stationary(qp, answer), backend._stationary_numpy(qp, answer)
        assert (compiled is None) == (numpy is None)
        if compiled is not None:
            checked += 1
            for a, b in zip(compiled[:3], numpy[:3]):
                assert np.array_equal(a, b)
    assert checked  # some of the QPs were answered by the guess


@pytest.mark.parametrize("name", HPIPM)
def test_the_compiled_free_solve_is_the_ctypes_one(name: str) -> None:
    """The guess's solve of the problem without inequalities, called by address in one kernel
    (``hpipm_kernels.free_solve``), gives the same answer bit for bit as its ``ctypes`` route,
    over QPs with 0, 1-3 and more broken inequalities (the same guesses, held the same)."""
    if not __import__("solvers._compiled", fromlist=["AVAILABLE"]).AVAILABLE:
        pytest.skip("numba is not installed: only the ctypes route exists")
    seen: Counter[str] = Counter()
    for seed in range(20):
        qp = widened(seed, 8.0)
        backend = get_backend(name)
        backend.solve(qp)
        backend._load(qp)
        guess = backend._guess
        calls = guess._calls
        assert calls is not None
        answers = []
        for route in (calls, None):
            guess._calls = route
            answers.append(guess.solve())
        guess._calls = calls
        compiled, ctypes_route = answers
        assert (compiled is None) == (ctypes_route is None)
        if compiled is None:
            seen["refused"] += 1
            continue
        seen["none held" if compiled.active == 0 else "some held"] += 1
        assert compiled.active == ctypes_route.active
        for a, b in zip(compiled[:4], ctypes_route[:4]):
            assert np.array_equal(a, b)
    assert seen["none held"] and seen["some held"] and seen["refused"], seen
