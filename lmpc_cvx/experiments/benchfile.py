"""The check of a benchmark file read back (``lmpc-cvx bench-table``): every key the tables read.

:func:`check_bench` walks the object of a ``bench --json`` file and raises a
:class:`~lmpc_cvx.errors.ResultFileError` that names the first key that is missing or of the
wrong kind: a time that is not a finite number >= 0 (a string, ``null`` where a time is
required, NaN, a negative one), a ratio that is not finite, a table that is not a table, a
horizon that is not an integer >= 1 (bench/9: every scenario entry has one).
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ResultFileError

#: the schemas whose every scenario entry has a ``horizon`` (bench/9 on)
_WITH_HORIZONS = ("lmpc-cvx/bench/9", "lmpc-cvx/bench/10")


class _Check:
    """The checks of one file, each naming the key path it looks at."""

    def __init__(self, path: str | None) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> None:
        raise ResultFileError(problem, where, self.path)

    def table(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(where, f"must be a table (JSON object), got {type(value).__name__}")
        return value

    def rows(self, value: Any, where: str) -> list[Any]:
        if not isinstance(value, list):
            self.fail(where, f"must be a list, got {type(value).__name__}")
        return value

    def key(self, obj: dict[str, Any], key: str, where: str) -> Any:
        if key not in obj:
            self.fail(where, f"missing key {key!r}")
        return obj[key]

    def text(self, value: Any, where: str, optional: bool = False) -> None:
        if not (isinstance(value, str) or (optional and value is None)):
            self.fail(where, f"must be a string{' or null' if optional else ''}, got {value!r}")

    def count(self, value: Any, where: str, optional: bool = False) -> None:
        if optional and value is None:
            return
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            self.fail(where, f"must be an integer >= 1{' or null' if optional else ''}, got {value!r}")

    def number(self, value: Any, where: str, optional: bool = False, minimum: float | None = 0.0) -> None:
        if optional and value is None:
            return
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f"must be a finite number{' or null' if optional else ''}, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(where, f"must be >= {minimum:g}, got {value!r}")


def check_bench(data: Any, path: str | None = None) -> dict[str, Any]:
    """``data`` if the speed table can be made of it, else an error naming the key.

    Parameters
    ----------
    data : Any
        The object read from a ``bench --json`` file (its schema already checked).
    path : str, optional
        The file, for the message.

    Returns
    -------
    dict
        ``data``.

    Raises
    ------
    ResultFileError
        Naming the first key (as a path such as ``scenarios[0].controllers[2].step_time_s.median``)
        that is missing or of the wrong kind.
    """
    c = _Check(path)
    top = c.table(data, "(top)")
    c.table(c.key(top, "machine", "machine"), "machine")
    for i, run in enumerate(c.rows(c.key(top, "scenarios", "scenarios"), "scenarios")):
        where = f"scenarios[{i}]"
        run = c.table(run, where)
        c.text(c.key(run, "scenario", f"{where}.scenario"), f"{where}.scenario")
        steps = c.key(run, "steps", f"{where}.steps")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            c.fail(f"{where}.steps", f"must be an integer >= 1, got {steps!r}")
        if "horizon" in run or top.get("schema") in _WITH_HORIZONS:  # bench/9 on: every entry has it
            c.count(c.key(run, "horizon", f"{where}.horizon"), f"{where}.horizon")
        for j, e in enumerate(c.rows(c.key(run, "controllers", f"{where}.controllers"), f"{where}.controllers")):
            _entry(c, c.table(e, f"{where}.controllers[{j}]"), f"{where}.controllers[{j}]")
    for i, t in enumerate(c.rows(c.key(top, "targets", "targets"), "targets")):
        _target(c, c.table(t, f"targets[{i}]"), f"targets[{i}]")
    return top


def _entry(c: _Check, e: dict[str, Any], where: str) -> None:
    """One contender of a scenario: the keys :func:`~lmpc_cvx.experiments.benchtable.speed_table` reads."""
    c.text(c.key(e, "controller", f"{where}.controller"), f"{where}.controller")
    for key in ("backend", "method"):
        c.text(c.key(e, key, f"{where}.{key}"), f"{where}.{key}", optional=True)
    if "form" in e:  # bench/9 on
        c.text(e["form"], f"{where}.form", optional=True)
    times = c.table(c.key(e, "step_time_s", f"{where}.step_time_s"), f"{where}.step_time_s")
    c.number(c.key(times, "median", f"{where}.step_time_s.median"), f"{where}.step_time_s.median")
    for name, value in c.table(c.key(e, "phases_s", f"{where}.phases_s"), f"{where}.phases_s").items():
        c.number(value, f"{where}.phases_s.{name}")
    c.number(c.key(e, "speedup_vs_nmpc", f"{where}.speedup_vs_nmpc"), f"{where}.speedup_vs_nmpc", optional=True)
    c.number(e.get("speedup_vs_fastest_nmpc"), f"{where}.speedup_vs_fastest_nmpc", optional=True)
    c.number(c.key(e, "ratio_to_backstepping", f"{where}.ratio_to_backstepping"), f"{where}.ratio_to_backstepping")
    calls = e.get("solver_calls")
    if calls is not None:
        calls = c.table(calls, f"{where}.solver_calls")
        for key in ("bare", "cvxpy_floor"):
            c.number(calls.get(key), f"{where}.solver_calls.{key}", optional=True)


def _target(c: _Check, t: dict[str, Any], where: str) -> None:
    """One target: its scenario, name, ratio, requirement and verdict."""
    for key in ("scenario", "target"):
        c.text(c.key(t, key, f"{where}.{key}"), f"{where}.{key}")
    if "horizon" in t:  # bench/9 on: the target's horizon, null for one across horizons
        c.count(t["horizon"], f"{where}.horizon", optional=True)
    c.number(c.key(t, "ratio", f"{where}.ratio"), f"{where}.ratio", minimum=None)
    required = c.key(t, "required", f"{where}.required")
    if not (isinstance(required, str) and required.startswith((">=", "<="))):
        c.fail(f"{where}.required", f"must be a string '>= x' or '<= x', got {required!r}")
    if not isinstance(c.key(t, "met", f"{where}.met"), bool):
        c.fail(f"{where}.met", f"must be true or false, got {t['met']!r}")
