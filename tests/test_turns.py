"""lmpc_cvx.experiments.turns: closed loops advancing together, a chunk of steps each, one at a time."""

from __future__ import annotations

import pytest

from lmpc_cvx import Backstepping, run_scenario, scenario
from lmpc_cvx.experiments.turns import run_in_turns


def _counting(name: str, steps: int, events: list[tuple[str, int]]):
    def loop(wrap):
        for k in wrap(range(steps)):
            events.append((name, k))
        return name

    return loop


def test_loops_take_turns_of_a_chunk_each_and_finish_in_order() -> None:
    events: list[tuple[str, int]] = []
    ticks: list[None] = []
    loops = [_counting(name, steps, events) for name, steps in (("a", 7), ("b", 3), ("c", 5))]
    assert run_in_turns(loops, chunk=2, on_step=lambda: ticks.append(None)) == ["a", "b", "c"]
    order = [name for name, _ in events]
    assert "".join(order) == "aabbccaabccaaca"  # b, then c, drop out when done; a runs on alone
    for name, steps in (("a", 7), ("b", 3), ("c", 5)):
        assert [k for n, k in events if n == name] == list(range(steps))
    assert len(ticks) == 15


def test_each_loop_can_have_a_chunk_of_its_own() -> None:
    events: list[tuple[str, int]] = []
    loops = [_counting(name, steps, events) for name, steps in (("a", 6), ("p", 3))]
    assert run_in_turns(loops, chunk=[3, 1]) == ["a", "p"]
    assert "".join(name for name, _ in events) == "aaapaaapp"  # a probe's sample after each turn of a
    with pytest.raises(ValueError, match="one per loop"):
        run_in_turns(loops, chunk=[3])


def test_one_loop_at_a_time() -> None:
    running = [0]
    peak = [0]

    def loop(wrap):
        for _ in wrap(range(20)):
            running[0] += 1
            peak[0] = max(peak[0], running[0])
            for _ in range(1000):  # give another thread the chance to run, if it could
                pass
            running[0] -= 1

    run_in_turns([loop, loop, loop], chunk=3)
    assert peak[0] == 1


def test_an_exception_reaches_the_caller_after_the_others_finish() -> None:
    events: list[tuple[str, int]] = []

    def failing(wrap):
        for k in wrap(range(5)):
            if k == 3:
                raise RuntimeError("loop failed")

    with pytest.raises(RuntimeError, match="loop failed"):
        run_in_turns([failing, _counting("b", 6, events)], chunk=2)
    assert [k for _, k in events] == list(range(6))
    with pytest.raises(ValueError, match="chunk must be at least 1"):
        run_in_turns([failing], chunk=0)


def test_closed_loops_in_turns_are_the_loops_run_alone() -> None:
    sc = scenario("paper-case1-disturbed")
    alone = run_scenario(sc, Backstepping(sc.model, sc.trajectory), steps=25)
    ctrls = [Backstepping(sc.model, sc.trajectory) for _ in range(2)]
    runs = run_in_turns([lambda wrap, c=c: run_scenario(sc, c, steps=25, progress=wrap) for c in ctrls], chunk=4)
    for run in runs:
        assert (run.x == alone.x).all() and (run.thrust == alone.thrust).all()
