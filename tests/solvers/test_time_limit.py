"""The ``time_limit`` of a single :meth:`BackendBase.solve` call."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from solvers import InvalidArgumentError, Status, get_backend, registry

from .qp_cases import EXPECT, backend_params, random_qp

# Measured (osqp 1.1.3, clarabel 0.11.1, highspy 1.16, daqp 0.11, piqp 0.7,
# proxsuite 0.8, cvxpy 1.9.3, HPIPM of casadi 3.8.2): the native solvers with a time
# limit. PIQP and ProxQP have no such setting; CVXPY drops DAQP's time_limit. HPIPM has none
# either: the backend caps its iterations by the time an iteration takes.
WITH_TIME_LIMIT = ["osqp", "clarabel", "highs", "daqp", "hpipm", "cvxpy-osqp", "cvxpy-clarabel"]
WITHOUT_TIME_LIMIT = ["piqp", "proxqp", "cvxpy-piqp", "cvxpy-daqp"]

# QPs of one structure that need more iterations than a first time check
# takes: DAQP looks at the clock every 32 iterations, and needs 46-57
# iterations on these from the working set of the previous one; the other
# solvers check it on every iteration.
SHAPE = {"n": 40, "m": 30, "n_eq": 5}
TINY_LIMIT = 1e-7


def test_which_backends_have_a_time_limit() -> None:
    assert set(WITH_TIME_LIMIT) | set(WITHOUT_TIME_LIMIT) == set(EXPECT)
    for name in WITH_TIME_LIMIT:
        assert registry.backend_class(name).supports_time_limit, name
    for name in WITHOUT_TIME_LIMIT:
        assert not registry.backend_class(name).supports_time_limit, name


@pytest.mark.parametrize("name", backend_params(WITH_TIME_LIMIT))
def test_a_call_time_limit_stops_the_solver_without_a_new_setup(name: str) -> None:
    backend = get_backend(name, time_limit=60.0)
    first = backend.solve(random_qp(100, **SHAPE))
    assert first.status is Status.OPTIMAL, first.message
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy warns about the unfinished solve
        stopped = backend.solve(random_qp(200, **SHAPE), time_limit=TINY_LIMIT)
    assert stopped.status is Status.TIME_LIMIT, stopped.message
    assert not stopped.status.is_usable
    # The next call without a time limit runs under the constructor's 60 s again.
    after = backend.solve(random_qp(300, **SHAPE))
    assert after.status is Status.OPTIMAL, after.message
    unlimited = backend.solve(random_qp(301, **SHAPE), time_limit=math.inf)
    assert unlimited.status is Status.OPTIMAL, unlimited.message
    assert (backend.setups, backend.updates) == (1, 3)
    assert backend.time_limit == 60.0


@pytest.mark.parametrize("name", backend_params(["osqp", "clarabel", "highs", "daqp"]))
def test_the_native_limit_is_set_for_the_call_and_restored(name: str) -> None:
    backend = get_backend(name, time_limit=60.0)
    backend.solve(random_qp(100, **SHAPE), time_limit=0.5)
    read = {
        "osqp": lambda: backend._solver.settings.time_limit,
        "clarabel": lambda: backend._solver.get_settings().time_limit,
        "highs": lambda: backend._solver.getOptionValue("time_limit")[1],
        "daqp": lambda: backend._model.settings["time_limit"],
    }[name]
    assert read() == 0.5
    backend.solve(random_qp(101, **SHAPE))
    assert read() == 60.0


@pytest.mark.parametrize("name", backend_params(WITHOUT_TIME_LIMIT))
def test_backends_without_a_time_limit_ignore_it_silently(name: str) -> None:
    backend = get_backend(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = backend.solve(random_qp(100, **SHAPE), time_limit=TINY_LIMIT)
    assert sol.status is Status.OPTIMAL, sol.message


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "1", True])
def test_invalid_call_time_limits(bad) -> None:
    name = next(n for n in EXPECT if registry.backend_class(n).is_installed())
    backend = get_backend(name)
    with pytest.raises(InvalidArgumentError, match="time_limit must be a positive number of seconds or None"):
        backend.solve(random_qp(0), time_limit=bad)
    assert backend.setups == 0


@pytest.mark.parametrize("name", backend_params(["hpipm"]))
def test_hpipm_caps_its_iterations_by_the_time_limit(name: str) -> None:
    """HPIPM has no time limit: a call's limit caps its interior point's iterations at the time
    left over the last iteration's time. A limit of 2.5 iterations allows at most two, fewer than
    the QP needs: TIME_LIMIT, not usable; without the limit the cap is lifted again (the
    same iterations as before). The assertions are on iterations, never on a clock."""
    from .test_stages import ocp_qp

    qp = ocp_qp(3, N=8)  # its bounds and rows active: the guess gives way to the interior point
    backend = get_backend(name)
    first = backend.solve(qp)
    assert first.status is Status.OPTIMAL and first.iterations >= 4, (first.status, first.iterations)
    stopped = backend.solve(qp, time_limit=2.5 * backend._per_iteration)
    assert stopped.status is Status.TIME_LIMIT and not stopped.status.is_usable, stopped.message
    assert stopped.iterations <= 2
    again = backend.solve(qp)
    assert again.status is Status.OPTIMAL and again.iterations == first.iterations
    assert backend._loaded_cap == backend._iter_max


@pytest.mark.parametrize("name", backend_params(["hpipm"]))
def test_hpipm_converged_on_its_capped_iteration_is_optimal(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """HPIPM says MAX_ITER whenever it made ``iter_max`` iterations, also when the last one met the
    tolerances: capped at exactly the iterations the QP needs, the answer is OPTIMAL (the same
    x); one fewer, TIME_LIMIT. The cap is set directly (no clock)."""
    from .test_stages import ocp_qp

    qp = ocp_qp(3, N=8)
    backend = get_backend(name)
    first = backend.solve(qp)
    k = first.iterations
    assert first.status is Status.OPTIMAL and 2 <= k < backend._iter_max
    for cap, status in ((k, Status.OPTIMAL), (k - 1, Status.TIME_LIMIT)):

        def capped(tic: float, cap: int = cap) -> int:
            backend._problem.set_argument("iter_max", cap)
            backend._loaded_cap = cap
            return cap

        monkeypatch.setattr(backend, "_iteration_cap", capped)
        answer = backend.solve(qp)
        assert answer.status is status and answer.iterations == cap, (cap, answer.status, answer.message)
        if status is Status.OPTIMAL:
            assert np.array_equal(answer.x, first.x)


@pytest.mark.parametrize("name", backend_params(["hpipm"]))
def test_hpipm_recovers_from_an_inflated_iteration_time(name: str) -> None:
    """One inflated time of an iteration (a preemption; the first call loading compiled code)
    does not stop every later call: when no iteration fits, one runs (TIME_LIMIT, an iterate of
    this QP) and measures the time again, and the next call with the same limit converges."""
    from .test_stages import ocp_qp

    qp = ocp_qp(3, N=8)
    backend = get_backend(name)
    first = backend.solve(qp)
    backend._per_iteration = 10.0  # as if an iteration had taken 10 s
    stopped = backend.solve(qp, time_limit=1.0)
    assert stopped.status is Status.TIME_LIMIT and stopped.iterations == 1
    assert backend._per_iteration < 1.0  # measured again
    again = backend.solve(qp, time_limit=1.0)
    assert again.status is Status.OPTIMAL and again.iterations == first.iterations
