"""The command line: every user error exits 2 with one line on stderr, before any long run."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import lmpc_cvx.experiments.bench
import lmpc_cvx.experiments.compare
import lmpc_cvx.experiments.reproduce
import lmpc_cvx.factory
from lmpc_cvx import SimulationError, SimulationResult, run_scenario
from lmpc_cvx import io as lio
from lmpc_cvx.cli import main
from lmpc_cvx.sim import MAX_STEPS


@pytest.fixture
def places(tmp_path):
    """Paths of every kind: a directory, a regular file, a FIFO."""
    (tmp_path / "dir").mkdir()
    (tmp_path / "file.txt").write_text("keep me")
    out = {"dir": str(tmp_path / "dir"), "file": str(tmp_path / "file.txt")}
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo")
        out["fifo"] = str(tmp_path / "fifo")
    return out


@pytest.fixture
def no_runs(monkeypatch):
    """Make any closed-loop run fail the test: errors must be found before the computation."""

    def forbidden(*args, **kwargs):
        raise AssertionError("a closed loop was started although the arguments are invalid")

    for module in (
        lmpc_cvx.factory,
        lmpc_cvx.experiments.reproduce,
        lmpc_cvx.experiments.bench,
        lmpc_cvx.experiments.compare,
    ):
        monkeypatch.setattr(module, "run_scenario", forbidden)


def run(argv: list[str], capsys) -> tuple[int, list[str]]:
    code = main(argv)
    err = capsys.readouterr().err
    return code, err.splitlines()


SIM = ["simulate", "--scenario", "paper-case1", "--steps", "2", "--quiet"]

CASES = [
    # (argv with {dir}/{file}/{fifo} placeholders, substrings the one line must contain)
    ([*SIM, "--json", "{dir}"], ["--json", "{dir}", "is a directory"]),
    ([*SIM, "--json", "{file}/x.json"], ["--json", "{file}", "is not a directory"]),
    ([*SIM, "--json", "{file}/deeper/x.json"], ["--json", "{file}", "is not a directory"]),
    ([*SIM, "--json", ""], ["--json", "empty"]),
    ([*SIM, "--json", "{dir}/"], ["--json", "ends with a separator"]),
    ([*SIM, "--json", "/dev/null"], ["--json", "/dev/null", "character device"]),
    ([*SIM, "--json", "{fifo}"], ["--json", "{fifo}", "FIFO"]),
    (
        ["simulate", "--scenario", "paper-case1", "--steps", "1000000000000", "--quiet"],
        ["--steps", "1000000000000", f"1 to {MAX_STEPS}"],
    ),
    (["simulate", "--scenario", "paper-case1", "--steps", str(MAX_STEPS + 1), "--quiet"], ["--steps"]),
    (["simulate", "--scenario", "paper-case1", "--steps", "0", "--quiet"], ["--steps", "'0'"]),
    (["simulate", "--scenario", "paper-case1", "--steps", "-5", "--quiet"], ["--steps", "'-5'"]),
    (["simulate", "--scenario", "paper-case1", "--steps", "2.5", "--quiet"], ["--steps", "'2.5'"]),
    (["simulate", "--scenario", "nope", "--quiet"], ["unknown scenario 'nope'"]),
    (["reproduce", "--out", "{file}", "--quiet"], ["--out", "{file}", "not a directory"]),
    (["reproduce", "--out", "{file}/sub", "--quiet"], ["--out", "{file}", "not a directory"]),
    (["reproduce", "--out", "", "--quiet"], ["--out", "empty"]),
    (["reproduce", "--out", "{dir}", "--backend", "gurobi", "--quiet"], ["unknown backend 'gurobi'"]),
    (["compare", "--stride", "0", "--quiet"], ["--stride", "'0'"]),
    (["compare", "--stride", "-1", "--quiet"], ["--stride", "'-1'"]),
    (["compare", "--steps", "0", "--quiet"], ["--steps", "'0'"]),
    (["compare", "--backends", "nope", "--quiet"], ["--backends", "unknown backend 'nope'"]),
    (["compare", "--json", "{dir}", "--quiet"], ["--json", "{dir}", "is a directory"]),
    (["bench", "--steps", "0", "--quiet"], ["--steps", "'0'"]),
    (["bench", "--steps", "-2", "--quiet"], ["--steps", "'-2'"]),
    (["bench", "--backends", "nope", "--quiet"], ["--backends", "unknown backend 'nope'"]),
    (["bench", "--backends", "osqp,,daqp", "--quiet"], ["--backends", "empty backend name"]),
    (["bench", "--backends", "", "--quiet"], ["--backends", "empty backend name"]),
    (["bench", "--json", "{file}/x.json", "--quiet"], ["--json", "{file}", "is not a directory"]),
    (["bench", "--scenario", "nope", "--quiet"], ["unknown scenario 'nope'"]),
    (["bench", "--methods", "snopt", "--quiet"], ["--methods", "methods must be one of", "fatrop"]),
    (["bench", "--horizons", "5,x", "--quiet"], ["--horizons", "each horizon must be an integer, got 'x'"]),
    (["bench", "--horizons", "0", "--quiet"], ["--horizons", "from 1 to 1000, got 0"]),
    (["bench", "--horizons", "5,20,5", "--quiet"], ["--horizons", "5 is given more than once"]),
    (["bench", "--forms", "dense", "--quiet"], ["--forms", "forms must be one of", "'dense'"]),
    (["bench", "--forms", "sparse,", "--quiet"], ["--forms", "empty form name"]),
    (["bench", "--plot", "{file}/x.png", "--quiet"], ["--plot", "{file}", "is not a directory"]),
    (["compare", "--methods", "ipopt,,fatrop", "--quiet"], ["--methods", "empty method name"]),
    ([*SIM, "--method", "fatrop"], ["--method applies to --controller nmpc"]),
    ([*SIM, "--controller", "nmpc", "--method", "snopt"], ["--method", "method must be one of", "fatrop"]),
]


@pytest.mark.parametrize("argv, expected", CASES, ids=[" ".join(c[0][:1] + c[0][-3:]) for c in CASES])
def test_user_errors_exit_2_with_one_line_naming_the_option(argv, expected, places, no_runs, capsys) -> None:
    if any("{fifo}" in a for a in argv) and "fifo" not in places:
        pytest.skip("no FIFOs here")
    argv = [a.format(**places) for a in argv]
    code, lines = run(argv, capsys)
    assert code == 2
    assert len(lines) == 1, lines
    for text in expected:
        assert text.format(**places) in lines[0], lines[0]
    assert "Traceback" not in lines[0]
    assert open(places["file"]).read() == "keep me"


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_json_location(tmp_path, no_runs, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, lines = run([*SIM, "--json", str(locked / "x.json")], capsys)
    finally:
        locked.chmod(0o700)
    assert code == 2 and len(lines) == 1 and "--json" in lines[0] and "no file can be created" in lines[0]


def test_unwritable_json_location_as_seen_by_any_user(tmp_path, no_runs, monkeypatch, capsys) -> None:
    """The operating system's refusal to create a file (as for a read-only place) is caught before the run."""

    def denied(directory, name):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(lio, "_create_temp", denied)
    code, lines = run([*SIM, "--json", str(tmp_path / "x.json")], capsys)
    assert code == 2 and len(lines) == 1
    assert "--json" in lines[0] and "Permission denied" in lines[0] and str(tmp_path) in lines[0]


@pytest.mark.parametrize(
    "exc, expected",
    [
        (MemoryError("Unable to allocate 7.28 TiB for an array with shape (1000000000001,)"), "out of memory: Unable"),
        (MemoryError(), "out of memory"),
        (OSError(28, "No space left on device"), "No space left on device"),
        (PermissionError(13, "Permission denied", "/somewhere"), "Permission denied"),
        (ValueError("first line\nsecond line"), "first line second line"),
    ],
)
def test_memory_and_os_errors_exit_2_with_one_line(exc, expected, monkeypatch, capsys) -> None:
    def failing(*args, **kwargs):
        raise exc

    monkeypatch.setattr(lmpc_cvx.factory, "run_scenario", failing)
    code, lines = run(SIM, capsys)
    assert code == 2 and len(lines) == 1 and expected in lines[0], lines
    assert lines[0].startswith("lmpc-cvx simulate: error: ")


def test_keyboard_interrupt_exits_130(monkeypatch, capsys) -> None:
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lmpc_cvx.factory, "run_scenario", interrupted)
    code, lines = run(SIM, capsys)
    assert code == 130 and lines == ["lmpc-cvx simulate: interrupted"]


def test_failure_after_the_run_writing_the_json_is_one_line(tmp_path, monkeypatch, capsys) -> None:
    target = tmp_path / "out.json"

    def disk_full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(lio.os, "replace", disk_full)
    code, lines = run([*SIM, "--json", str(target)], capsys)
    assert code == 2 and len(lines) == 1 and "--json" in lines[0] and "No space left" in lines[0]
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_simulation_error_writes_the_partial_result(tmp_path, monkeypatch, capsys) -> None:
    partial = run_scenario("paper-case1", "backstepping", steps=3)

    def failing(*args, **kwargs):
        raise SimulationError("plant state became non-finite at t = 0.4 s", partial)

    monkeypatch.setattr(lmpc_cvx.factory, "run_scenario", failing)
    target = tmp_path / "partial.json"
    code, lines = run([*SIM, "--json", str(target)], capsys)
    assert code == 2 and len(lines) == 1
    assert "non-finite" in lines[0] and f"the 3 steps before it are in {target}" in lines[0]
    back = SimulationResult.from_json(target)
    np.testing.assert_array_equal(back.x, partial.x)


def test_json_written_through_a_symlink(tmp_path, capsys) -> None:
    real = tmp_path / "real.json"
    real.write_text("{}")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert main([*SIM, "--json", str(link)]) == 0
    assert link.is_symlink() and json.loads(real.read_text())["schema"] == "lmpc-cvx/simulation-result/3"
    assert f"wrote {link}" in capsys.readouterr().out


def test_help_exits_0(capsys) -> None:
    assert main(["--help"]) == 0
    assert "lmpc-cvx" in capsys.readouterr().out


def _bench_file() -> dict:
    """A minimal benchmark object that ``bench-table`` reads (one scenario, one contender, one target)."""
    entry = {
        "controller": "lmpc",
        "backend": "osqp",
        "method": None,
        "form": "condensed",
        "step_time_s": {"median": 1e-4},
        "phases_s": {"solve": 5e-5},
        "speedup_vs_nmpc": 20.0,
        "ratio_to_backstepping": 5.0,
        "solver_calls": {"bare": 4e-5, "cvxpy_floor": None},
    }
    target = {"scenario": "s", "horizon": 5, "target": "LMPC osqp step vs bare solver call", "ratio": 2.5}
    return {
        "schema": lmpc_cvx.experiments.bench.BENCH_SCHEMA,
        "machine": {},
        "horizons": None,
        "scenarios": [{"scenario": "s", "horizon": 5, "steps": 3, "controllers": [entry]}],
        "targets": [{**target, "required": "<= 3", "met": True}],
    }


@pytest.mark.parametrize("schema", ["lmpc-cvx/bench/3", "lmpc-cvx/bench/8"])
def test_older_bench_files_are_read(tmp_path, capsys, schema) -> None:
    """A file from before bench/9 (no horizons, no forms) still makes the speed table."""
    data = _bench_file()
    del data["horizons"], data["scenarios"][0]["horizon"], data["targets"][0]["horizon"]
    del data["scenarios"][0]["controllers"][0]["form"]
    path = tmp_path / "old.json"
    path.write_text(json.dumps({**data, "schema": schema}))
    assert main(["bench-table", str(path)]) == 0
    out = capsys.readouterr().out
    assert "| lmpc | osqp | 100 | 50 | 40 | 2.5 | 20.0x | - | 5.0 |" in out and "**s** (3 steps)" in out


def _spoil(data: dict, path: tuple, value: object) -> dict:
    obj = data
    for key in path[:-1]:
        obj = obj[key]
    if value is KeyError:
        del obj[path[-1]]
    else:
        obj[path[-1]] = value
    return data


@pytest.mark.parametrize(
    "path, value, where",
    [
        (("scenarios",), KeyError, "scenarios: missing key 'scenarios'"),
        (("scenarios",), "x", "scenarios: must be a list"),
        (("scenarios", 0, "controllers", 0, "step_time_s", "median"), None, "step_time_s.median: must be a finite"),
        (("scenarios", 0, "controllers", 0, "step_time_s", "median"), [1], "step_time_s.median: must be a finite"),
        (("scenarios", 0, "controllers", 0, "step_time_s", "median"), "1e-4", "step_time_s.median: must be a finite"),
        (("scenarios", 0, "controllers", 0, "step_time_s", "median"), -1e-4, "step_time_s.median: must be >= 0"),
        (("scenarios", 0, "controllers", 0, "phases_s", "solve"), float("nan"), "phases_s.solve: must be a finite"),
        (("scenarios", 0, "controllers", 0, "solver_calls", "bare"), "4e-5", "solver_calls.bare: must be a finite"),
        (("targets", 0, "ratio"), "2.5", "targets[0].ratio: must be a finite number"),
        (("targets", 0, "met"), "yes", "targets[0].met: must be true or false"),
        (("scenarios", 0, "horizon"), KeyError, "scenarios[0].horizon: missing key 'horizon'"),
        (("scenarios", 0, "horizon"), 0, "scenarios[0].horizon: must be an integer >= 1"),
        (("scenarios", 0, "horizon"), 5.0, "scenarios[0].horizon: must be an integer >= 1"),
        (("targets", 0, "horizon"), "5", "targets[0].horizon: must be an integer >= 1 or null"),
        (("scenarios", 0, "controllers", 0, "form"), 1, "controllers[0].form: must be a string or null"),
    ],
)
def test_a_bad_bench_file_is_one_line_naming_the_key(tmp_path, capsys, path, value, where) -> None:
    assert main(["bench-table", str(tmp_path / "ok.json")]) == 2  # missing: one line, no traceback
    good = tmp_path / "good.json"
    good.write_text(json.dumps(_bench_file()))
    assert main(["bench-table", str(good)]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_spoil(_bench_file(), path, value)))
    assert main(["bench-table", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(bad) in err and where in err, err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_is_refused_not_read(tmp_path, capsys) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert main(["bench-table", str(fifo)]) == 2  # returns: nothing opens the FIFO
    assert "not a regular file" in capsys.readouterr().err
    assert main(["campaign", "run", str(fifo), "--out", str(tmp_path / "out")]) == 2
    assert "not a regular file" in capsys.readouterr().err


def test_bench_rounds_are_capped(no_runs, capsys) -> None:
    assert main(["bench", "--rounds", "1000000000", "--quiet"]) == 2
    assert "rounds must be an integer from 1 to 100" in capsys.readouterr().err


def test_progress_bars_stay_out_of_logs(capsys) -> None:
    """Where stderr is not a terminal (here: captured), the progress bars write nothing."""
    from lmpc_cvx.campaign import _progress
    from lmpc_cvx.experiments.reproduce import progress_factory

    wrap = progress_factory(True)("paper-case1", 3)
    assert wrap is not None and list(wrap(range(3))) == [0, 1, 2]
    bar = _progress(3, "demo")
    bar.update(3)
    bar.close()
    assert capsys.readouterr().err == ""
