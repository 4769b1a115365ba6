"""HPIPM's guess for a compiled caller (solvers.hpipm_handles, hpipm_held.guess_step): resolve's answers."""

from __future__ import annotations

import dataclasses
import functools
from collections import Counter
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QP, Status, get_backend, registry

from .qp_cases import backend_params
from .test_hpipm_guess import widened

HPIPM = backend_params(["hpipm"])


def _csc(seed: int, width: float = 8.0) -> Any:
    qp: Any = widened(seed, width)
    return dataclasses.replace(qp, P=sp.csc_matrix(qp.P))


def _with(qp: Any, **fields: Any) -> Any:
    """``qp`` with other ``fields``, over the same arrays otherwise (a producer's next QP: the same ``P`` object)."""
    values = {name: getattr(qp, name) for name in ("P", "q", "A", "l", "u", "lb", "ub")}
    values.update(fields)
    return QP.trusted(*values.values(), stages=qp.stages)


def _call(handles: Any, qp: Any, packed: bool = False) -> tuple[int, int, np.ndarray]:
    """:func:`~solvers.hpipm_held.guess_step` on ``qp``'s arrays, as the LMPC's kernel passes them.

    ``packed``: the handles packed into words (:data:`~solvers.hpipm_handles.HANDLES`) and unpacked
    in the compiled call, as the LMPC's kernel is given them.
    """
    from solvers.hpipm_handles import HANDLES
    from solvers.hpipm_held import guess_step
    from solvers.packing import pack

    P, A, (lb, ub) = qp.P, qp.A, qp.bounds()
    x = np.full(qp.n, np.nan)
    sources = (P.data, A.data, qp.q, qp.l, qp.u, lb, ub)
    matrices = (P.indptr, P.indices, P.data, A.indptr, A.indices, A.data, qp.q, qp.l, qp.u, lb, ub)
    if packed:
        route, code = _packed_guess_step()(pack(handles, HANDLES).words, sources, matrices, x)
    else:
        route, code = guess_step(handles, sources, matrices, x)
    return route, code, x


@functools.cache
def _packed_guess_step() -> Any:
    """:func:`~solvers.hpipm_held.guess_step` on the handles unpacked from their words (compiled once)."""
    from numba import njit

    from solvers.hpipm_handles import HANDLES
    from solvers.hpipm_held import guess_step
    from solvers.packing import unpacker

    unpack = unpacker(HANDLES)

    @njit
    def call(words: Any, sources: Any, matrices: Any, x: Any) -> Any:
        return guess_step(unpack(words), sources, matrices, x)

    return call


@pytest.mark.parametrize("packed", [False, True], ids=["tuple", "packed"])
@pytest.mark.parametrize("name", HPIPM)
def test_the_compiled_guess_answers_as_resolve(name: str, packed: bool) -> None:
    """Over QPs that the guess answers with none held, with one to three held, and that go to the
    interior point: ``guess_step`` then ``guess_solved`` or ``guess_answer`` give resolve's answer
    bit for bit (``x``, status, iterations, message) and count the update as resolve does; the
    route without a guess gives the interior point's answer. The same with the handles packed
    (their stage sizes and general rows differ from QP to QP; the template is one)."""
    from solvers.hpipm_kernels import GUESSED, NO_GUESS

    routes: Counter[int] = Counter()
    kinds: Counter[str] = Counter()
    for seed in range(20):
        qp = _csc(seed)
        base = _with(qp, q=qp.q * 0.5)  # set up on another QP of the structure
        compiled, usual = get_backend(name), get_backend(name)
        compiled.solve(base)
        usual.solve(base)
        handles = compiled.guess_handles(qp.structure, qp.P)
        assert handles is not None
        route, code, x = _call(handles, qp, packed)
        expected = usual.resolve(qp)
        routes[route] += 1
        if route == GUESSED:
            compiled.guess_solved()
            assert np.array_equal(x, expected.x) and expected.message == "SUCCESS (active-set guess)"
            assert expected.iterations == 0
        else:
            answer = compiled.guess_answer(qp, route, code, handles)
            assert type(answer) is type(expected) and np.array_equal(answer.x, expected.x)
            assert (answer.status, answer.iterations, answer.message) == (
                expected.status,
                expected.iterations,
                expected.message,
            )
            assert compiled._preloaded is None
        assert compiled.updates == usual.updates
        # the next usual solve on the compiled caller's backend is resolve's as well
        again = _with(qp, q=qp.q * 2.0)
        assert np.array_equal(compiled.resolve(again).x, usual.resolve(again).x)
        if route == GUESSED:
            kinds["held" if code else "none held"] += 1
        else:
            kinds["interior point" if answer.iterations else "guessed in Python"] += 1
        # the route without a guess (a failed free solve, a refused check): the interior point's answer
        ipm = get_backend(name, settings={"guess": False})
        ipm.solve(base)
        _call(handles, qp, packed)
        answer = compiled.guess_answer(qp, NO_GUESS, -1, handles)
        assert answer.iterations > 0 and np.array_equal(answer.x, ipm.resolve(qp).x)
    assert kinds["none held"] and kinds["held"] and kinds["interior point"] and not kinds["guessed in Python"], kinds


@pytest.mark.parametrize("name", HPIPM)
def test_a_broken_structure_in_the_compiled_guess_is_resolves_solver_error(name: str) -> None:
    """A dynamics coefficient of ``x_{k+1}`` other than 1: nothing is loaded, and the answer is
    resolve's SOLVER_ERROR naming it."""
    from solvers.hpipm_kernels import BROKEN_STRUCTURE, NOT_IDENTITY

    qp = _csc(0)
    backend = get_backend(name)
    backend.solve(qp)
    block = backend._problem.block.copy()
    A = qp.A.copy()
    A.data[backend._checks[2][0]] = 2.0
    broken = _with(qp, A=A)
    handles = backend.guess_handles(qp.structure, qp.P)
    route, code, _ = _call(handles, broken)
    assert (route, code) == (BROKEN_STRUCTURE, NOT_IDENTITY)
    assert np.array_equal(backend._problem.block, block)  # nothing loaded
    answer = backend.guess_answer(broken, route, code, handles)
    assert answer.status is Status.SOLVER_ERROR and "not 1" in answer.message


@pytest.mark.parametrize("name", HPIPM)
def test_the_handles_are_refused_where_resolve_would_solve_otherwise(name: str) -> None:
    """No handles before a setup, for another structure or Hessian pattern, with a time limit (a
    loaded one, the backend's), without the guess, for a subclass and for an instance with a
    method of its own; the same handles again otherwise, after a continuation too."""
    qp, other = _csc(0), _csc(1, 3.0)
    backend = get_backend(name)
    assert backend.guess_handles(qp.structure, qp.P) is None  # not set up
    backend.solve(qp)
    handles = backend.guess_handles(qp.structure, qp.P)
    assert handles is not None and backend.guess_handles(qp.structure, qp.P) is handles  # kept
    route, code, _ = _call(handles, qp)
    backend.guess_answer(qp, route, code, handles)  # a continuation adds no reason to rebuild them
    assert backend.guess_handles(qp.structure, qp.P) is handles
    assert backend.guess_handles(qp.structure, sp.csc_matrix(qp.P.toarray())) is None  # another index array
    if other.structure != qp.structure:
        assert backend.guess_handles(other.structure, qp.P) is None
    backend.solve(qp, time_limit=10.0)
    assert backend.guess_handles(qp.structure, qp.P) is None  # a loaded time limit
    backend.solve(qp)
    assert backend.guess_handles(qp.structure, qp.P) is not None
    limited = get_backend(name, time_limit=10.0)  # the backend's own limit: resolve caps by the guess's time
    limited.solve(qp)
    assert limited.guess_handles(qp.structure, qp.P) is None
    no_guess = get_backend(name, settings={"guess": False})
    no_guess.solve(qp)
    assert no_guess.guess_handles(qp.structure, qp.P) is None

    class Sub(registry.backend_class(name)):  # type: ignore[misc, valid-type]
        pass

    sub = Sub()
    sub.solve(qp)
    assert sub.guess_handles(qp.structure, qp.P) is None
    patched = get_backend(name)
    patched.solve(qp)
    patched._run = lambda qp, warm_start: patched.__class__._run(patched, qp, warm_start)  # type: ignore[method-assign]
    assert patched.guess_handles(qp.structure, qp.P) is None
