"""Closed loops run in turns: a few steps of each, in a fixed order, one loop at a time.

A timing comparison on a shared machine is only as good as the conditions the contenders
share: a machine whose speed drifts over seconds favours whichever contender ran during a
fast spell. :func:`run_in_turns` runs several closed loops (:func:`~lmpc_cvx.simulate` or
anything taking its ``progress`` wrapper) so that they advance together, ``chunk`` steps at
a time each, and a drift falls on all of them alike. Each loop runs in a thread of its own,
but only one at a time: a loop hands the turn on between two of its steps (outside the
timed control step), and waits for it to come back.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

R = TypeVar("R")

#: a loop: called with the wrapper of its step iterator (simulate's ``progress``), returns its result
Loop = Callable[[Callable[[Iterable[int]], Iterable[int]]], R]


def run_in_turns(
    loops: Sequence[Loop[R]], chunk: int | Sequence[int] = 10, on_step: Callable[[], Any] | None = None
) -> list[R]:
    """Run ``loops`` in turns of ``chunk`` steps each, one at a time; their results in order.

    Parameters
    ----------
    loops : sequence of callable
        Each takes the wrapper of its step iterator (pass it as ``progress`` to
        :func:`~lmpc_cvx.simulate`) and returns its result.
    chunk : int or sequence of int
        Steps a loop takes before it hands the turn to the next unfinished one (one number
        for every loop, or one per loop).
    on_step : callable, optional
        Called (without arguments) before every step of every loop, e.g. to advance a
        progress bar.

    Returns
    -------
    list
        The loops' results, in the order of ``loops``.

    Raises
    ------
    BaseException
        The first exception a loop raised (the other loops run to their end first).
    """
    n = len(loops)
    chunks = [chunk] * n if isinstance(chunk, int) else list(chunk)
    if len(chunks) != n or any(not isinstance(c, int) or c < 1 for c in chunks):
        raise ValueError(f"chunk must be at least 1 (one number, or one per loop), got {chunk!r}")
    cond = threading.Condition()
    state = {"turn": 0}
    done = [False] * n
    results: list[Any] = [None] * n
    errors: list[BaseException | None] = [None] * n

    def hand_on(i: int) -> None:  # with cond held: the turn to the next unfinished loop after i
        for d in range(1, n + 1):
            j = (i + d) % n
            if not done[j]:
                state["turn"] = j
                break
        cond.notify_all()

    def wrapper(i: int) -> Callable[[Iterable[int]], Iterable[int]]:
        def wrap(steps: Iterable[int]) -> Iterator[int]:
            size = chunks[i]
            for count, k in enumerate(steps):
                if count and count % size == 0:
                    with cond:
                        hand_on(i)
                        cond.wait_for(lambda: state["turn"] == i)
                if on_step is not None:
                    on_step()
                yield k

        return wrap

    def body(i: int) -> None:
        with cond:
            cond.wait_for(lambda: state["turn"] == i)
        try:
            results[i] = loops[i](wrapper(i))
        except BaseException as exc:  # handed to the caller below
            errors[i] = exc
        finally:
            with cond:
                done[i] = True
                hand_on(i)

    threads = [threading.Thread(target=body, args=(i,), name=f"lmpc-turn-{i}", daemon=True) for i in range(n)]
    for thread in threads:
        thread.start()
    for thread in threads:
        # a plain join (interruptible by Ctrl-C on POSIX): a join polled with a timeout wakes
        # the main thread for the GIL again and again, which slowed the running loop by 20 %
        thread.join()
    for exc in errors:
        if exc is not None:
            raise exc
    return results
