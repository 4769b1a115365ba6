"""Output files (atomic, symlinks, permissions, refusal of non-regular files) and the lossless JSON encoding."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import stat

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lmpc_cvx import InvalidArgumentError, SimulationResult, StepRecord
from lmpc_cvx import io as lio
from lmpc_cvx.control.base import SolverInfo
from lmpc_cvx.errors import OutputFileError, ResultFileError
from lmpc_cvx.sim.result import RESULT_SCHEMA


def strict_loads(text: str):
    """json.loads that rejects the non-standard NaN/Infinity tokens, as strict parsers do."""

    def reject(token: str):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=reject)


@pytest.fixture
def umask():
    """Set the process umask for a test and restore it after."""
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(old)


def listing(path) -> list[str]:
    return sorted(p.name for p in path.iterdir())


# --- floats ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "value, encoded",
    [
        (1.5, 1.5),
        (-0.0, -0.0),
        (math.nan, "NaN"),
        (math.inf, "Infinity"),
        (-math.inf, "-Infinity"),
        (np.float32(2.0), 2.0),
        (np.float64("nan"), "NaN"),
    ],
)
def test_encode_float_and_back(value, encoded) -> None:
    out = lio.encode_float(value)
    assert out == encoded or (isinstance(encoded, float) and math.isnan(encoded))
    back = lio.decode_float(json.loads(json.dumps(out)))
    np.testing.assert_array_equal(back, float(value))
    assert math.copysign(1.0, back) == math.copysign(1.0, float(value))


@pytest.mark.parametrize("bad", ["nan", "inf", "1.5", True, None, [1.0], {"a": 1}])
def test_decode_float_rejects_anything_else(bad) -> None:
    with pytest.raises(ResultFileError, match="x.y: expected a number"):
        lio.decode_float(bad, "x.y")


def test_free_form_values_keep_strings_and_tag_non_finite_floats() -> None:
    value = {
        "s": "NaN",
        "i": "Infinity",
        "f": math.inf,
        "n": [math.nan, -math.inf, 1, None, True],
        "tag_like": {"$float": "NaN"},
        "dict_like": {"$dict": 3},
        "two": {"$float": 1, "b": 2},
        "np": np.array([1.0, np.nan]),
        "tuple": (1, 2),
    }
    encoded = lio.encode_value(value)
    text = lio.dumps(encoded)
    strict_loads(text)
    back = lio.decode_value(json.loads(text))
    assert back["s"] == "NaN" and back["i"] == "Infinity"
    assert back["f"] == math.inf and math.isnan(back["n"][0]) and back["n"][1:] == [-math.inf, 1, None, True]
    assert back["tag_like"] == {"$float": "NaN"} and back["dict_like"] == {"$dict": 3}
    assert back["two"] == {"$float": 1, "b": 2}
    assert back["np"][0] == 1.0 and math.isnan(back["np"][1]) and back["tuple"] == [1, 2]


def test_jsonable_writes_non_finite_schema_floats_as_strings(tmp_path) -> None:
    path = lio.write_json_atomic(
        tmp_path / "doc.json", {"a": np.array([np.nan, np.inf, -np.inf, 1.0]), "b": np.int64(3)}
    )
    data = strict_loads(path.read_text())
    assert data == {"a": ["NaN", "Infinity", "-Infinity", 1.0], "b": 3}


# --- the simulation result round trip ----------------------------------------------------------------
def make_result(values: np.ndarray, n: int) -> SimulationResult:
    """A result of ``n`` steps whose every float slot is filled from ``values`` (cycled)."""
    pool = np.resize(values, 64) if values.size else np.zeros(64)
    it = iter(np.resize(pool, 10_000).tolist())

    def take(k: int) -> np.ndarray:
        return np.array([next(it) for _ in range(k)])

    records = []
    for k in range(n):
        solver = SolverInfo(
            solver="daqp",
            status="solved",
            message="NaN",
            iterations=k,
            subproblems=1,
            objective=next(it),
            contraction_margin=next(it),
            contraction_satisfied=bool(k % 2),
            repaired=False,
            warm_started=True,
        )
        records.append(
            StepRecord(
                t=next(it),
                status="fallback" if k % 2 else "ok",
                fallback_reason="infeasible" if k % 2 else None,
                time_s=next(it),
                phases_s={"solve": next(it), "build": next(it)},
                solver=solver if k % 3 else None,
                info={"V2": next(it), "nested": {"list": [next(it), "Infinity"]}, "text": "NaN"},
            )
        )
    return SimulationResult(
        scenario="paper-case1",
        controller="lmpc",
        backend="daqp",
        dt=0.1,
        integrator="euler",
        t=take(n + 1),
        x=take(6 * (n + 1)).reshape(n + 1, 6),
        thrust=take(4 * n).reshape(n, 4),
        reference=take(3 * (n + 1)).reshape(n + 1, 3),
        records=records,
        mse={"x": next(it), "y": next(it), "psi": next(it)},
        max_abs_thrust=next(it),
        meta={"gain": next(it), "label": "-Infinity", "$float": next(it)},
    )


def assert_same(a: SimulationResult, b: SimulationResult) -> None:
    for name in ("t", "x", "thrust", "reference"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
        assert getattr(b, name).shape == getattr(a, name).shape
    np.testing.assert_array_equal([b.mse[k] for k in ("x", "y", "psi")], [a.mse[k] for k in ("x", "y", "psi")])
    np.testing.assert_array_equal(b.max_abs_thrust, a.max_abs_thrust)
    np.testing.assert_array_equal(b.dt, a.dt)
    assert (b.scenario, b.controller, b.backend, b.integrator) == (a.scenario, a.controller, a.backend, a.integrator)
    assert len(a.records) == len(b.records)
    for ra, rb in zip(a.records, b.records):
        np.testing.assert_array_equal([rb.t, rb.time_s], [ra.t, ra.time_s])
        assert (rb.status, rb.fallback_reason) == (ra.status, ra.fallback_reason)
        assert list(rb.phases_s) == list(ra.phases_s)
        np.testing.assert_array_equal(list(rb.phases_s.values()), list(ra.phases_s.values()))
        assert (ra.solver is None) == (rb.solver is None)
        if ra.solver is not None:
            sa, sb = ra.solver.to_dict(), rb.solver.to_dict()
            assert sa == sb  # the encoded forms: "NaN" == "NaN"
        np.testing.assert_array_equal(rb.info["V2"], ra.info["V2"])
        np.testing.assert_array_equal(rb.info["nested"]["list"][0], ra.info["nested"]["list"][0])
        assert rb.info["nested"]["list"][1] == "Infinity" and rb.info["text"] == "NaN"
    np.testing.assert_array_equal(b.meta["gain"], a.meta["gain"])
    np.testing.assert_array_equal(b.meta["$float"], a.meta["$float"])
    assert b.meta["label"] == "-Infinity"


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None)
@given(values=arrays(np.float64, st.integers(1, 40), elements=floats), n=st.integers(0, 4))
def test_every_float_round_trips_exactly(values: np.ndarray, n: int, tmp_path_factory) -> None:
    result = make_result(values, n)
    path = result.to_json(tmp_path_factory.mktemp("rt") / "run.json")
    strict_loads(path.read_text(encoding="utf-8"))  # standard JSON, no bare NaN/Infinity
    back = SimulationResult.from_json(path)
    assert_same(result, back)
    # and the sign of zero and of the infinities survives (a NaN is just NaN: its sign and payload are not kept)
    keep = ~np.isnan(result.x)
    np.testing.assert_array_equal(np.signbit(back.x)[keep], np.signbit(result.x)[keep])


def same(a, b) -> bool:
    """Equality of decoded JSON data in which NaN equals NaN and a float never equals an int."""
    if isinstance(a, float) or isinstance(b, float):
        return type(a) is type(b) and (a == b or (math.isnan(a) and math.isnan(b)))
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


keys = st.one_of(st.sampled_from(["$float", "$dict", "$x", "NaN", "a"]), st.text(max_size=4))
leaves = st.one_of(
    floats,
    st.integers(-(10**20), 10**20),
    st.booleans(),
    st.none(),
    st.sampled_from(["NaN", "Infinity", "-Infinity", "$float"]),
    st.text(max_size=5),
)
free_form = st.recursive(
    leaves,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(keys, inner, max_size=3)),
    max_leaves=12,
)


@settings(max_examples=200, deadline=None)
@given(info=st.dictionaries(keys, free_form, max_size=4))
def test_free_form_dictionaries_round_trip_exactly(info) -> None:
    text = lio.dumps(lio.encode_value(info))
    strict_loads(text)
    assert same(lio.decode_value(json.loads(text)), info)
    record = StepRecord(t=0.0, info=info)
    assert same(StepRecord.from_dict(json.loads(lio.dumps(record.to_dict()))).info, info)


def test_special_values_everywhere_round_trip(tmp_path) -> None:
    result = make_result(np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308]), 3)
    result.records[1].solver = SolverInfo(solver="osqp", objective=None, contraction_margin=np.nan)
    back = SimulationResult.from_json(result.to_json(tmp_path / "special.json"))
    assert_same(result, back)
    assert back.records[1].solver.objective is None and math.isnan(back.records[1].solver.contraction_margin)
    data = json.loads((tmp_path / "special.json").read_text())
    assert data["schema"] == RESULT_SCHEMA == "lmpc-cvx/simulation-result/3"


def test_nan_time_of_a_record_and_nan_phase_round_trip(tmp_path) -> None:
    result = make_result(np.array([1.0]), 2)
    result.records[0].t = math.nan
    result.records[1].phases_s["solve"] = math.nan
    back = SimulationResult.from_json(result.to_json(tmp_path / "r.json"))
    assert math.isnan(back.records[0].t) and math.isnan(back.records[1].phases_s["solve"])


def test_reads_a_schema_1_file_with_nulls_as_nan(tmp_path) -> None:
    data = make_result(np.array([1.0]), 2).to_dict()
    data["schema"] = "lmpc-cvx/simulation-result/1"
    del data["n_thrusters"]  # added by schema /3
    data["mse"]["x"] = None
    data["x"][1][2] = None
    data["steps"][0]["time_s"] = None
    data["steps"][0]["solver"] = None
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    back = SimulationResult.from_json(path)
    assert math.isnan(back.mse["x"]) and math.isnan(back.x[1, 2]) and math.isnan(back.records[0].time_s)


def test_reads_a_schema_2_file_and_keeps_the_thrust_width_of_an_empty_run(tmp_path) -> None:
    """/2 files have no n_thrusters (the width is the rows'); /3 keeps it for a run of no step."""
    data = make_result(np.array([1.0]), 2).to_dict()
    data["schema"] = "lmpc-cvx/simulation-result/2"
    del data["n_thrusters"]
    (tmp_path / "v2.json").write_text(json.dumps(data))
    assert SimulationResult.from_json(tmp_path / "v2.json").thrust.shape == (2, 4)
    data["n_thrusters"] = 4
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ResultFileError, match="n_thrusters"):
        SimulationResult.from_json(tmp_path / "bad.json")
    empty = make_result(np.array([1.0]), 2)
    empty = dataclasses.replace(
        empty, t=empty.t[:1], x=empty.x[:1], thrust=np.zeros((0, 6)), reference=empty.reference[:1], records=[]
    )
    back = SimulationResult.from_dict(json.loads(json.dumps(empty.to_dict())))
    assert back.thrust.shape == (0, 6)


# --- malformed files -------------------------------------------------------------------------------
def _valid() -> dict:
    return make_result(np.array([0.5, 1.0, -2.0]), 3).to_dict()


def _drop(key):
    def edit(d):
        del d[key]

    return edit


def _set(*path_and_value):
    *path, value = path_and_value

    def edit(d):
        target = d
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


@pytest.mark.parametrize(
    "edit, match",
    [
        (_drop("schema"), "no 'schema' key"),
        (_set("schema", "lmpc-cvx/simulation-result/9"), "schema: unsupported schema 'lmpc-cvx/simulation-result/9'"),
        (_set("schema", "lmpc-cvx/bench/1"), "unsupported schema 'lmpc-cvx/bench/1'"),
        (_drop("t"), "t: missing key"),
        (_drop("steps"), "steps: missing key"),
        (_set("dt", "fast"), "dt: expected a number"),
        (_set("t", 3), "t: expected a list"),
        (_set("t", 1, "x"), r"t\[1\]: expected a number"),
        (_set("x", 2, [1.0, 2.0]), r"x\[2\]: expected a list of 6 numbers"),
        (_set("thrust", [[0.0] * 4]), "t: has 4 rows for 1 thrusts"),
        (_set("controller", 7), "controller: expected a string"),
        (_set("mse", {"x": 1.0, "y": 1.0}), "mse.psi: missing key"),
        (_set("meta", [1]), "meta: expected an object"),
        (_set("extra", 1), r"unknown keys \['extra'\]"),
        (_set("steps", 2, "t", None), r"steps\[2\].t: expected a number"),
        (_set("steps", 1, "phases_s", "solve", "slow"), r"steps\[1\].phases_s.solve: expected a number"),
        (_set("steps", 1, "solver", {"status": "solved"}), r"steps\[1\].solver.solver: missing key"),
        (_set("steps", 1, "solver", "iterations", 1.5), r"steps\[1\].solver.iterations: expected an integer"),
        (_set("steps", 2, "solver", "bogus", 1), r"steps\[2\].solver: unknown SolverInfo fields \['bogus'\]"),
        (_set("steps", 0, "colour", 1), r"steps\[0\]: unknown StepRecord fields"),
        (_set("steps", 0, "info", {"v": {"$float": "nan"}}), r"steps\[0\].info.v.\$float: expected a number"),
        (_set("steps", 0, "status", None), r"steps\[0\].status: expected a string"),
    ],
)
def test_malformed_documents_raise_a_result_file_error_naming_file_and_key(edit, match, tmp_path) -> None:
    data = _valid()
    data["steps"][1]["solver"] = data["steps"][1]["solver"] or {"solver": "daqp"}
    data["steps"][2]["solver"] = data["steps"][2]["solver"] or {"solver": "daqp"}
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ResultFileError, match=match) as info:
        SimulationResult.from_json(path)
    assert str(info.value).startswith(f"{path}: ")
    assert isinstance(info.value, InvalidArgumentError) and info.value.path == str(path)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "empty"),
        (b'{"schema": "lmpc-cvx/simulation-result/2", "t": [0.0, ', "not valid JSON"),
        (b"hello", "not valid JSON"),
        (b"\xff\xfe\x00", "not UTF-8"),
        (b"[1, 2]", "expected a JSON object"),
    ],
)
def test_unreadable_files_raise_a_result_file_error(content: bytes, match: str, tmp_path) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(ResultFileError, match=match) as info:
        SimulationResult.from_json(path)
    assert str(path) in str(info.value)


def test_missing_file_and_directory_raise_a_result_file_error(tmp_path) -> None:
    with pytest.raises(ResultFileError, match="cannot read the file"):
        SimulationResult.from_json(tmp_path / "none.json")
    with pytest.raises(ResultFileError, match="cannot read the file"):
        SimulationResult.from_json(tmp_path)


def test_truncated_real_file(tmp_path) -> None:
    path = make_result(np.array([1.0]), 3).to_json(tmp_path / "r.json")
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ResultFileError, match=f"{path}: not valid JSON"):
        SimulationResult.from_json(path)


# --- writing ---------------------------------------------------------------------------------------
def test_symlink_is_written_through(tmp_path) -> None:
    real = tmp_path / "data" / "real.json"
    real.parent.mkdir()
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(os.path.relpath(real, tmp_path))
    lio.write_json_atomic(link, {"new": 1})
    assert link.is_symlink() and os.readlink(link) == os.path.relpath(real, tmp_path)
    assert json.loads(real.read_text()) == {"new": 1}
    assert listing(tmp_path) == ["data", "link.json"] and listing(real.parent) == ["real.json"]


def test_chain_of_symlinks_and_dangling_symlink(tmp_path) -> None:
    real = tmp_path / "real.json"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    b.symlink_to(real)  # dangling: its target does not exist yet
    a.symlink_to(b)
    lio.write_json_atomic(a, [1])
    assert a.is_symlink() and b.is_symlink() and json.loads(real.read_text()) == [1]


@pytest.mark.parametrize("kind", ["directory", "fifo", "devnull", "symlink-to-directory"])
def test_non_regular_targets_are_refused(kind: str, tmp_path) -> None:
    if kind == "directory":
        target = tmp_path / "dir"
        target.mkdir()
        match = "it is a directory"
    elif kind == "fifo":
        if not hasattr(os, "mkfifo"):
            pytest.skip("no FIFOs here")
        target = tmp_path / "fifo"
        os.mkfifo(target)
        match = "it is a FIFO"
    elif kind == "devnull":
        if not os.path.exists("/dev/null"):
            pytest.skip("no /dev/null")
        target = "/dev/null"
        match = "it is a character device"
    else:
        (tmp_path / "dir").mkdir()
        target = tmp_path / "link"
        target.symlink_to(tmp_path / "dir")
        match = "it is a directory"
    for check in (lio.check_output_path, lambda p: lio.write_json_atomic(p, {"a": 1})):
        with pytest.raises(OutputFileError, match=match):
            check(target)
    if kind != "devnull":
        assert not [p for p in tmp_path.rglob("*.tmp")]


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda d: "", "the output path is empty"),
        (lambda d: str(d) + os.sep, "ends with a separator"),
        (lambda d: d / "file.txt" / "x.json", "is not a directory"),
        (lambda d: d / "file.txt" / "deeper" / "x.json", "is not a directory"),
    ],
)
def test_bad_paths_are_refused(make, match, tmp_path) -> None:
    (tmp_path / "file.txt").write_text("x")
    path = make(tmp_path)
    with pytest.raises(OutputFileError, match=match):
        lio.check_output_path(path)
    with pytest.raises(OutputFileError, match=match):
        lio.write_json_atomic(path, {})
    assert (tmp_path / "file.txt").read_text() == "x"


def test_output_file_error_is_an_invalid_argument_and_an_os_error() -> None:
    assert issubclass(OutputFileError, InvalidArgumentError) and issubclass(OutputFileError, OSError)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_directory_is_refused(tmp_path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputFileError, match="no file can be created"):
            lio.check_output_path(locked / "x.json")
        with pytest.raises(OutputFileError):
            lio.write_json_atomic(locked / "sub" / "x.json", {})
    finally:
        locked.chmod(0o700)


def test_a_refused_file_creation_is_an_output_file_error(tmp_path, monkeypatch) -> None:
    def denied(directory, name):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(lio, "_create_temp", denied)
    with pytest.raises(OutputFileError, match="Permission denied"):
        lio.check_output_path(tmp_path / "x.json")
    with pytest.raises(OutputFileError, match="Permission denied"):
        lio.write_json_atomic(tmp_path / "x.json", {})


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002, 0o000])
def test_new_file_mode_honours_the_umask(mask: int, tmp_path, umask) -> None:
    umask(mask)
    path = lio.write_json_atomic(tmp_path / "new.json", {})
    reference = tmp_path / "plain.json"
    with open(reference, "w"):
        pass
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~mask == stat.S_IMODE(os.stat(reference).st_mode)


def test_existing_file_keeps_its_mode(tmp_path, umask) -> None:
    umask(0o022)
    path = tmp_path / "kept.json"
    path.write_text("{}")
    path.chmod(0o640)
    lio.write_json_atomic(path, {"a": 1})
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640
    link = tmp_path / "link.json"
    link.symlink_to(path)
    path.chmod(0o604)
    lio.write_json_atomic(link, {"a": 2})
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o604 and json.loads(path.read_text()) == {"a": 2}


def test_interrupt_during_the_write_removes_the_temporary_file(tmp_path, monkeypatch) -> None:
    path = tmp_path / "result.json"
    lio.write_json_atomic(path, {"ok": 1})

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(lio.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        lio.write_json_atomic(path, {"new": 2})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"ok": 1} and listing(tmp_path) == ["result.json"]


def test_failed_rename_removes_the_temporary_file(tmp_path, monkeypatch) -> None:
    path = tmp_path / "result.json"
    lio.write_json_atomic(path, {"ok": 1})

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(lio.os, "replace", refuse)
    with pytest.raises(OutputFileError, match="No space left on device"):
        lio.write_json_atomic(path, {"new": 2})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"ok": 1} and listing(tmp_path) == ["result.json"]


class _Boom:
    """An object whose serialization is interrupted halfway through the document."""


def test_exception_during_serialization_leaves_the_old_content(tmp_path) -> None:
    path = tmp_path / "result.json"
    lio.write_json_atomic(path, {"ok": 1})
    with pytest.raises(TypeError):
        lio.write_json_atomic(path, {"a": list(range(100)), "z": _Boom()})
    assert json.loads(path.read_text()) == {"ok": 1} and listing(tmp_path) == ["result.json"]


def test_keyboard_interrupt_during_serialization_leaves_the_old_content(tmp_path, monkeypatch) -> None:
    path = tmp_path / "result.json"
    lio.write_json_atomic(path, {"ok": 1})

    def interrupted(value):
        raise KeyboardInterrupt

    from lmpc_cvx import codec

    monkeypatch.setattr(codec, "jsonable", interrupted)  # interrupted while the document is encoded
    with pytest.raises(KeyboardInterrupt):
        lio.write_json_atomic(path, {"new": 2})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"ok": 1} and listing(tmp_path) == ["result.json"]


def test_temporary_file_is_in_the_target_directory_synced_then_renamed(tmp_path, monkeypatch) -> None:
    events: list[tuple[str, object]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.fstat(fd).st_size))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", (os.path.dirname(src), os.path.basename(str(src)), str(dst))))
        real_replace(src, dst)

    monkeypatch.setattr(lio.os, "fsync", fsync)
    monkeypatch.setattr(lio.os, "replace", replace)
    target = tmp_path / "sub" / "out.json"
    lio.write_json_atomic(target, {"a": [1, 2, 3]})
    kinds = [e[0] for e in events]
    assert kinds[:2] == ["fsync", "replace"]
    assert events[0][1] == target.stat().st_size  # the whole content was synced before the rename
    directory, name, dst = events[1][1]
    assert directory == str(target.parent) and name.startswith(".out.json.") and name.endswith(".tmp")
    assert dst == str(target)


def test_text_and_bytes_writes(tmp_path) -> None:
    lio.write_atomic(tmp_path / "t.md", "héllo\n")
    lio.write_atomic(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "t.md").read_text(encoding="utf-8") == "héllo\n"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_check_output_dir(tmp_path) -> None:
    (tmp_path / "file").write_text("x")
    assert lio.check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # nothing is created by a check
    with pytest.raises(OutputFileError, match="it is a regular file, not a directory"):
        lio.check_output_dir(tmp_path / "file")
    with pytest.raises(OutputFileError, match="is not a directory"):
        lio.check_output_dir(tmp_path / "file" / "sub")
    with pytest.raises(OutputFileError, match="empty"):
        lio.check_output_dir("")
    assert listing(tmp_path) == ["file"]


def test_check_output_path_leaves_nothing_behind(tmp_path) -> None:
    assert lio.check_output_path(tmp_path / "a" / "b.json") == tmp_path / "a" / "b.json"
    assert listing(tmp_path) == []


def test_odd_paths_and_data_are_the_library_errors(tmp_path) -> None:
    from lmpc_cvx.errors import InvalidArgumentError, OutputFileError
    from lmpc_cvx.io import check_output_path, write_atomic

    for bad in (str(tmp_path / "x\0y"),):
        with pytest.raises(OutputFileError, match="NUL"):
            write_atomic(bad, "z")
        with pytest.raises(OutputFileError, match="NUL"):
            check_output_path(bad)
    with pytest.raises(InvalidArgumentError, match="data must be text or bytes, got int"):
        write_atomic(tmp_path / "five.bin", 5)  # type: ignore[arg-type]
    assert not (tmp_path / "five.bin").exists()
    # a legal name of 252 bytes (63 four-byte characters): the temporary name next to it must fit too
    long = tmp_path / ("\U0001f600" * 63)
    check_output_path(long)
    write_atomic(long, "ok")
    assert long.read_text() == "ok"


def test_a_number_json_cannot_hold_is_a_result_file_error(tmp_path) -> None:
    from lmpc_cvx import ResultFileError, SimulationResult

    path = tmp_path / "huge.json"
    path.write_text('{"schema": "lmpc-cvx/simulation-result/2", "t": [' + "9" * 5000 + "]}")
    with pytest.raises(ResultFileError, match="huge.json"):
        SimulationResult.from_json(path)


def test_of_makes_the_records_the_constructors_make() -> None:
    """``SolverInfo.of`` and ``StepRecord.of`` (the per-step route) set every field as the constructors do."""
    # set by an SQP step, or with user constraints, only (dataclasses.replace)
    sqp = ("converged", "step_size", "merit_decrease", "constraints")
    values = {f.name: object() for f in dataclasses.fields(SolverInfo) if f.name not in sqp}
    info = SolverInfo.of(**values)
    assert info == SolverInfo(**values) and hash(info) == hash(SolverInfo(**values))
    assert all(getattr(info, name) is value for name, value in values.items())
    assert all(getattr(info, name) is None for name in sqp)
    assert SolverInfo._in_order(*values.values()) == info  # the per-step caller's order: the fields'
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.status = "changed"  # type: ignore[misc]
    names = [f.name for f in dataclasses.fields(StepRecord)]
    given = {name: object() for name in names if name != "info"}
    record = StepRecord.of(**given)
    assert list(given) == names[:-1] and record == StepRecord(**given)
    assert StepRecord._in_order(*given.values()) == record
    assert record.info == {} and record.info is not StepRecord.of(**given).info
