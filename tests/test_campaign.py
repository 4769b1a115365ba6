"""Campaigns: the spec, the runs, the executors (local processes and a real Dask cluster), resuming."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmpc_cvx.campaign import Campaign, CampaignSpecError, parse_spec, status
from lmpc_cvx.campaign.executors import drive
from lmpc_cvx.campaign.run import METRICS
from lmpc_cvx.cli import main

#: the example of the campaign issue and the README, as written
DEMO_TOML = """\
[campaign]
name = "demo"
seed = 7
samples = 3
steps = 60

[base]
scenario = "paper-case1-disturbed"

[[controllers]]
controller = "backstepping"

[[controllers]]
controller = "lmpc"
backend = "daqp"

[grid]
hydro_error = [0.0, 0.3]

[random]
disturbance_magnitude = { uniform = [0.0, 200.0] }
disturbance_direction = { uniform = [0.0, 6.283185307179586] }
"""

#: what differs between two executions of the same run: wall-clock times
TIMES = ["step_time_median_s", "step_time_p95_s", "step_time_max_s", "wall_s"]


def _spec_file(tmp_path: Path, text: str = DEMO_TOML) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def _results(table: object) -> object:
    return table.drop(columns=TIMES).sort_values("run_key").reset_index(drop=True)  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def demo_inline(tmp_path_factory: pytest.TempPathFactory) -> tuple[Campaign, object]:
    """The demo campaign computed once, in this process."""
    out = tmp_path_factory.mktemp("demo-inline")
    spec = _spec_file(out)
    campaign = Campaign.from_file(spec)
    stats = campaign.run(out / "dir", workers=1, progress=False)
    assert (stats.total, stats.computed, stats.skipped, stats.failed) == (12, 12, 0, 0)
    return campaign, campaign.table(out / "dir")


def test_the_issues_demo_spec_works_as_written(demo_inline: tuple[Campaign, object]) -> None:
    campaign, table = demo_inline
    assert len(campaign.runs()) == 12  # 2 controllers x 2 model errors x 3 samples
    for column in ("run_key", "controller", "backend", "hydro_error", "sample", "mse_x", "mse_y", "mse_psi"):
        assert column in table.columns  # type: ignore[attr-defined]
    for column in ("fallbacks", "status", "disturbance_magnitude", "disturbance_direction"):
        assert column in table.columns  # type: ignore[attr-defined]
    assert len(table) == 12 and set(table["status"]) == {"ok"}  # type: ignore[arg-type, index]
    assert table["run_key"].is_unique  # type: ignore[index]
    assert sorted(set(table["hydro_error"])) == [0.0, 0.3]  # type: ignore[index]
    assert table["disturbance_magnitude"].between(0.0, 200.0).all()  # type: ignore[index]
    lmpc = table[table["controller"] == "lmpc"]  # type: ignore[index]
    assert (lmpc["backend"] == "daqp").all() and (lmpc["violations"] == 0).all()
    assert (lmpc["max_box_excess"] <= 0.0).all() and (lmpc["max_contraction_margin"] <= 1e-9).all()
    assert (table["steps_done"] == 60).all()  # type: ignore[index]


def test_every_controller_meets_the_same_draws_in_a_sample(demo_inline: tuple[Campaign, object]) -> None:
    """Common random numbers: a sample's disturbance is the same for backstepping and the LMPC."""
    _, table = demo_inline
    drawn = table.groupby(["hydro_error", "sample"])["disturbance_magnitude"].nunique()  # type: ignore[attr-defined]
    assert (drawn == 1).all()
    # and different samples draw differently
    assert table["disturbance_magnitude"].nunique() == 6  # type: ignore[index]


def test_run_keys_are_stable_and_depend_on_what_makes_the_run(tmp_path: Path) -> None:
    a = [r.key for r in Campaign.from_file(_spec_file(tmp_path)).runs()]
    b = [r.key for r in Campaign.from_file(_spec_file(tmp_path)).runs()]
    assert a == b and len(set(a)) == 12
    other_seed = [
        r.key for r in Campaign.from_file(_spec_file(tmp_path, DEMO_TOML.replace("seed = 7", "seed = 8"))).runs()
    ]
    assert not set(a) & set(other_seed)


def test_results_are_identical_in_a_process_pool_and_on_a_dask_cluster(
    demo_inline: tuple[Campaign, object], tmp_path: Path
) -> None:
    """The same per-run results whatever the executor, the workers and the order of completion."""
    pytest.importorskip("distributed", reason='the Dask executor needs pip install "lmpc-cvx[cluster]"')
    campaign, reference = demo_inline
    pool = campaign.run(tmp_path / "pool", workers=2, progress=False)
    assert pool.computed == 12
    assert _results(campaign.table(tmp_path / "pool")).equals(_results(reference))  # type: ignore[attr-defined]
    dask = campaign.run(tmp_path / "dask", scheduler="local", workers=2, progress=False)  # a real LocalCluster
    assert dask.computed == 12
    assert _results(campaign.table(tmp_path / "dask")).equals(_results(reference))  # type: ignore[attr-defined]


def test_an_interrupted_campaign_resumes_with_only_the_missing_runs(
    demo_inline: tuple[Campaign, object], tmp_path: Path
) -> None:
    """Kill the CLI mid-way, corrupt one finished file, rerun: only the missing and corrupt runs are computed."""
    spec = _spec_file(tmp_path, DEMO_TOML.replace("samples = 3", "samples = 8"))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "lmpc_cvx.cli", "campaign", "run", str(spec), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen([*cmd, "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    runs_dir = out / "runs"
    while time.monotonic() < deadline and proc.poll() is None:
        if runs_dir.is_dir() and len(list(runs_dir.glob("*.json"))) >= 6:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    finished = sorted(runs_dir.glob("*.json"))
    campaign = Campaign.from_file(spec)
    total = len(campaign.runs())
    assert 6 <= len(finished) < total, "the campaign was not interrupted mid-way"
    finished[0].write_text(finished[0].read_text()[:50])  # a truncated file: recomputed
    seen: list[str] = []
    stats = campaign.run(out, workers=1, progress=False, on_record=lambda r: seen.append(r["run_key"]))
    assert stats.computed == total - len(finished) + 1 and stats.skipped == len(finished) - 1
    assert len(seen) == len(set(seen)) and finished[0].stem in seen
    assert not {p.stem for p in finished[1:]} & set(seen)  # nothing finished was computed again
    whole = campaign.run(tmp_path / "whole", workers=1, progress=False)
    assert whole.computed == total
    assert _results(campaign.table(out)).equals(_results(campaign.table(tmp_path / "whole")))  # type: ignore[attr-defined]
    again = campaign.run(out, workers=1, progress=False)
    assert (again.computed, again.skipped) == (0, total)


def test_a_run_that_fails_is_recorded_and_does_not_stop_the_campaign(tmp_path: Path) -> None:
    campaign = Campaign.from_dict(
        {
            "campaign": {"name": "fails", "steps": 30},
            "base": {"scenario": "paper-case1"},
            "controllers": [{"controller": "backstepping"}],
            "grid": {"dt": [0.1, 4.0]},  # Euler at 4 s diverges
        }
    )
    stats = campaign.run(tmp_path, workers=1, progress=False)
    assert (stats.computed, stats.failed) == (2, 1)
    table = campaign.table(tmp_path).set_index("dt")
    assert table.loc[0.1, "status"] == "ok" and table.loc[4.0, "status"] == "failed"
    assert "SimulationError" in table.loc[4.0, "error"] and table.loc[4.0, "steps_done"] < 30
    record = json.loads((tmp_path / "runs" / f"{table.loc[4.0, 'run_key']}.json").read_text())
    assert record["status"] == "failed" and set(record["metrics"]) == set(METRICS)
    assert status(tmp_path) == {"name": "fails", "runs": 2, "finished": 2, "ok": 1, "failed": 1, "missing": 0}


def _bad(change: dict) -> dict:
    spec = {
        "campaign": {"name": "bad", "samples": 2},
        "base": {"scenario": "paper-case1"},
        "controllers": [{"controller": "lmpc", "backend": "daqp"}],
        "grid": {"hydro_error": [0.0]},
    }
    for key, value in change.items():
        table, _, field = key.partition(".")
        if field:
            if value is None:
                spec[table].pop(field)  # type: ignore[attr-defined]
            else:
                spec.setdefault(table, {})[field] = value  # type: ignore[index]
        else:
            spec[table] = value
    return spec


@pytest.mark.parametrize(
    "change, match",
    [
        ({"campaign.colour": 1}, r"campaign\.colour: unknown key; valid keys"),
        ({"extra": {}}, r"extra: unknown key"),
        ({"campaign.samples": -1}, r"campaign\.samples: must be an integer >= 1, got -1"),
        ({"campaign.samples": "3"}, r"campaign\.samples: must be an integer >= 1, got '3'"),
        ({"campaign.name": None}, r"campaign\.name: must be a non-empty string"),
        ({"grid.hydro_error": []}, r"grid\.hydro_error: must be a non-empty list"),
        ({"grid.hydro_error": [0.0, -1.5]}, r"grid\.hydro_error: must be > -1, got -1.5"),
        ({"grid.speed": [1.0]}, r"grid\.speed: unknown parameter; known: hydro_error"),
        ({"grid.horizon": [2.5]}, r"grid\.horizon: must be an integer >= 1, got 2.5"),
        ({"random.hydro_error": {"uniform": [0, 1]}}, r"random\.hydro_error: is also in \[grid\]"),
        ({"random.offset_x": {"gauss": [0, 1]}}, r"random\.offset_x: unknown distribution 'gauss'"),
        ({"random.offset_x": {"uniform": [1, 0]}}, r"random\.offset_x\.uniform: needs low < high"),
        ({"random.offset_x": {"normal": [0, 0]}}, r"random\.offset_x\.normal: needs a standard deviation > 0"),
        (
            {"random.offset_x": {"uniform": [-1.7e308, 1.7e308]}},
            r"random\.offset_x\.uniform: needs a finite high - low",
        ),
        ({"grid.steps": [100_000_000_000]}, r"grid\.steps: must be an integer from 1 to 10000000, got 100000000000"),
        ({"grid.horizon": [1001]}, r"grid\.horizon: must be an integer from 1 to 1000, got 1001"),
        ({"grid.dt": [1e9]}, r"grid\.dt: must be at most 60, got 1000000000.0"),
        ({"random.dt": {"uniform": [0.1, 1e3]}}, r"random\.dt\.uniform: must be at most 60, got 1000.0"),
        ({"campaign.steps": 100_000_000_000}, r"campaign\.steps: must be an integer from 1 to 10000000"),
        ({"campaign.samples": 100_000_000_000}, r"campaign\.samples: the campaign would have 100,000,000,000 runs"),
        (
            {"campaign.samples": 1, "grid.offset_x": list(range(3000)), "grid.offset_y": list(range(3000))},
            r"grid: the campaign would have 9,000,000 runs .* more than MAX_RUNS = 100,000",
        ),
        ({"controllers": [{"controller": "pid"}]}, r"controllers\[0\]\.controller: unknown controller 'pid'"),
        ({"controllers": [{"controller": "lmpc", "backend": "gurobi"}]}, r"controllers\[0\]\.backend: .*gurobi"),
        ({"controllers": [{"controller": "nmpc", "backend": "daqp"}]}, r"only the lmpc takes a QP backend"),
        ({"controllers": [{"controller": "lmpc", "options": {"horizn": 3}}]}, r"controllers\[0\]\.options: rejected"),
        ({"controllers": []}, r"controllers: must be a non-empty array"),
        ({"base.scenario": "paper-case3"}, r"base\.scenario: unknown scenario 'paper-case3'"),
    ],
)
def test_bad_specs_fail_before_any_run_naming_the_key(change: dict, match: str) -> None:
    with pytest.raises(CampaignSpecError, match=match):
        parse_spec(_bad(change))


def test_status_and_report_only_read(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    """On a folder where nothing can be written (a read-only file system), status and report still work."""
    import lmpc_cvx.campaign.store
    import lmpc_cvx.io
    from lmpc_cvx.errors import OutputFileError

    out = tmp_path / "demo"
    assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()

    def read_only(path: object) -> None:
        raise OutputFileError(f"cannot write into {path}: Read-only file system")

    monkeypatch.setattr(lmpc_cvx.campaign.store, "check_output_dir", read_only)
    monkeypatch.setattr(lmpc_cvx.io, "check_output_dir", read_only)
    assert main(["campaign", "status", str(out)]) == 0
    assert "4/4 runs finished" in capsys.readouterr().out
    assert main(["campaign", "report", str(out), "--no-figures"]) == 0
    assert "Read-only" not in capsys.readouterr().err
    assert main(["campaign", "report", str(out)]) == 2  # the figures would be written: refused before reading
    assert "Read-only file system" in capsys.readouterr().err


def test_a_tampered_run_file_is_no_run_for_status_report_and_run(tmp_path: Path, capsys) -> None:
    """A file with a negative MSE or another run's identity is not counted, not averaged, and computed again."""
    out = tmp_path / "demo"
    assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1", "--quiet"]) == 0
    first, second, *_ = sorted((out / "runs").glob("*.json"))
    record = json.loads(first.read_text())
    record["metrics"]["mse_x"] = -1.0
    first.write_text(json.dumps(record))
    record = json.loads(second.read_text())
    record["identity"]["sample"] = 999
    second.write_text(json.dumps(record))
    capsys.readouterr()
    assert main(["campaign", "status", str(out)]) == 0
    assert "2/4 runs finished (2 ok, 0 failed), 2 missing" in capsys.readouterr().out
    assert main(["campaign", "report", str(out), "--json", str(tmp_path / "r.json"), "--no-figures"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["runs"] == 2
    capsys.readouterr()
    assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1", "--quiet"]) == 0
    assert "2 computed" in capsys.readouterr().out
    assert json.loads(first.read_text())["metrics"]["mse_x"] >= 0.0


def test_resume_recomputes_a_corrupt_or_missing_trajectory(tmp_path: Path, capsys) -> None:
    """With ``save_trajectories``, a run whose trajectory file is corrupt or gone is not finished."""
    text = DEMO_TOML.replace("samples = 3", "samples = 1\nsave_trajectories = true").replace("steps = 60", "steps = 8")
    spec, out = _spec_file(tmp_path, text), tmp_path / "out"
    assert main(["campaign", "run", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    first, second, *_ = sorted((out / "trajectories").glob("*.json"))
    first.write_text("{garbage")
    second.unlink()
    capsys.readouterr()
    assert main(["campaign", "status", str(out)]) == 0
    assert "2/4 runs finished (2 ok, 0 failed), 2 missing" in capsys.readouterr().out
    assert main(["campaign", "run", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert "2 computed" in capsys.readouterr().out
    assert json.loads(first.read_text())["schema"] == "lmpc-cvx/simulation-result/3" and second.is_file()


def test_one_campaign_at_a_time_in_a_directory(tmp_path: Path, capsys) -> None:
    """While a campaign holds the directory, another (any spec) exits 2 naming it; after it, the directory is free."""
    from lmpc_cvx.campaign.store import CampaignStore

    out = tmp_path / "out"
    with CampaignStore(out).lock("first"):
        assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "is in use by campaign 'first' (process" in err, err
        assert not (out / "runs").exists()
    assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1", "--quiet"]) == 0


def test_drive_keeps_at_most_the_window_in_flight() -> None:
    """The submitting process holds only the runs in flight, whatever the campaign's size."""
    from concurrent.futures import ThreadPoolExecutor

    in_flight = 0
    peak = 0
    done: list[int] = []

    def work(i: int) -> dict:
        time.sleep(0.001)
        return {"i": i}

    with ThreadPoolExecutor(4) as pool:

        def submit(i: int):
            nonlocal in_flight, peak
            in_flight += 1
            peak = max(peak, in_flight)
            return pool.submit(work, i)

        def on_done(record: dict) -> None:
            nonlocal in_flight
            in_flight -= 1
            done.append(record["i"])

        drive(submit, iter(range(500)), 6, on_done)
    assert sorted(done) == list(range(500)) and peak <= 6


def test_cli_runs_a_builtin_campaign_with_a_sample_override_and_reports(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    assert main(["campaign", "run", "demo", "--out", str(out), "--samples", "1", "--workers", "1", "--quiet"]) == 0
    assert "4 computed" in capsys.readouterr().out  # 2 controllers x 2 model errors x 1 sample
    assert main(["campaign", "status", str(out)]) == 0
    assert "4/4 runs finished (4 ok, 0 failed), 0 missing" in capsys.readouterr().out
    assert main(["campaign", "report", str(out), "--json", str(tmp_path / "r.json"), "--no-figures"]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["schema"] == "lmpc-cvx/campaign-report/1" and report["runs"] == 4
    assert main(["campaign", "run", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert "cannot read the campaign spec" in capsys.readouterr().err
    assert main(["campaign", "status", str(tmp_path)]) == 2


def test_a_directory_holds_one_campaign(tmp_path: Path) -> None:
    Campaign.builtin("demo").with_samples(1).run(tmp_path, workers=1, progress=False)
    other = Campaign.builtin("demo").with_samples(1)
    other = Campaign(parse_spec({**other.spec.raw, "grid": {"hydro_error": [0.1]}}))
    with pytest.raises(Exception, match="holds the runs of another campaign"):
        other.run(tmp_path, workers=1, progress=False)


def test_the_robustness_campaign_is_the_tables_extended() -> None:
    campaign = Campaign.builtin("robustness")
    spec = campaign.spec
    assert spec.scenarios == ("paper-case1-disturbed", "paper-case2-disturbed")
    assert spec.grid["hydro_error"][0] == 0.0 and spec.grid["hydro_error"][-1] == 0.6
    assert {c.controller for c in spec.controllers} == {"backstepping", "lmpc", "nmpc"}
    assert spec.random["disturbance_magnitude"].args == (0.0, 200.0)
    assert len(campaign.runs()) == 2 * 5 * spec.samples * 3
    assert len(campaign.with_samples(2).runs()) == 2 * 5 * 2 * 3
    rng = np.random.default_rng(0)
    assert 0.0 <= spec.random["disturbance_direction"].draw(rng) <= 2 * np.pi


def test_the_report_is_recomputed_from_the_run_files(demo_inline: tuple[Campaign, object], tmp_path: Path) -> None:
    """Every group's statistics equal those computed directly from DIR/runs/*.json."""
    from lmpc_cvx.campaign.report import summarize

    campaign, table = demo_inline
    report = summarize(table, list(campaign.spec.grid))
    runs_dir = Path(campaign._last_dir or "") / "runs"  # the directory of the fixture's run
    records = [json.loads(p.read_text()) for p in sorted(runs_dir.glob("*.json"))]
    assert report["runs"] == len(records) == 12
    for group in report["groups"]:
        mine = [
            r
            for r in records
            if r["identity"]["label"] == group["label"]
            and r["params"]["hydro_error"] == group["condition"]["hydro_error"]
        ]
        assert group["runs"] == len(mine) == 3
        for axis in ("x", "y", "psi"):
            values = np.array([r["metrics"][f"mse_{axis}"] for r in mine])
            assert group["mse"][axis]["mean"] == pytest.approx(values.mean(), rel=1e-12)
            assert group["mse"][axis]["median"] == pytest.approx(np.median(values), rel=1e-12)
            assert group["mse"][axis]["p95"] == pytest.approx(np.percentile(values, 95), rel=1e-12)
            lo, hi = group["mse"][axis]["mean_ci"]
            assert lo <= values.mean() <= hi
        steps = sum(r["metrics"]["steps_done"] for r in mine)
        assert group["fallback_rate"] == pytest.approx(sum(r["metrics"]["fallbacks"] for r in mine) / steps)
        assert group["violations"] == sum(r["metrics"]["violations"] for r in mine)


def test_a_run_that_fails_at_its_first_step_is_recorded(tmp_path: Path) -> None:
    """A start the law overflows at fails before any step; the record keeps it and the campaign goes on."""
    campaign = Campaign.from_dict(
        {
            "campaign": {"name": "zero", "steps": 20},
            "base": {"scenario": "paper-case1"},
            "controllers": [{"controller": "backstepping"}],
            "grid": {"offset_x": [0.0, 1e308]},
        }
    )
    stats = campaign.run(tmp_path, workers=1, progress=False)
    table = campaign.table(tmp_path).set_index("offset_x")
    assert (stats.computed, stats.failed) == (2, 1)
    assert table.loc[1e308, "status"] == "failed" and table.loc[0.0, "status"] == "ok"


def test_keys_follow_the_draws_and_the_streams_are_per_parameter(tmp_path: Path) -> None:
    """Changing a distribution changes the runs; adding a random parameter changes no other's draws."""
    base = parse_spec(_bad({"random.offset_x": {"uniform": [0.0, 1.0]}}))
    wider = parse_spec(_bad({"random.offset_x": {"uniform": [0.0, 2.0]}}))
    assert not {r.key for r in base.runs()} & {r.key for r in wider.runs()}
    more = parse_spec(_bad({"random.offset_x": {"uniform": [0.0, 1.0]}, "random.offset_y": {"uniform": [0.0, 1.0]}}))
    assert [r.params["offset_x"] for r in base.runs()] == [r.params["offset_x"] for r in more.runs()]


def test_a_corrupt_campaign_file_beside_runs_is_refused(tmp_path: Path) -> None:
    campaign = Campaign.builtin("demo").with_samples(1)
    campaign.run(tmp_path, workers=1, progress=False)
    (tmp_path / "campaign.json").write_text("{not json")
    with pytest.raises(Exception, match="corrupt"):
        campaign.run(tmp_path, workers=1, progress=False)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"grid.horizon": [5, 5000]}, r"grid\.horizon: must be an integer from 1 to 1000, got 5000"),
        ({"random.dt": {"normal": [0.1, 0.05]}}, r"random\.dt: dt is bounded below by 0: use uniform or choice"),
        (
            {"campaign.steps": 20, "grid.steps": [10, 20]},
            r"campaign\.steps: is also a \[grid\] or \[random\] parameter",
        ),
        ({"controllers": [{"controller": "lmpc", "options": {"horizon": 7}}]}, r"options\.horizon: is a campaign"),
        ({"controllers": [{"controller": "lmpc", "options": {"dt": 0.2}}]}, r"options\.dt: is a campaign parameter"),
        ({"base.scenario": "supply-vessel-sine", "grid.R": [1e-4], "grid.hydro_error": None}, None),
    ],
)
def test_conflicts_and_values_the_controller_rejects_fail_at_the_spec(change: dict, match: str | None) -> None:
    if match is None:  # a scalar R is accepted for the 6-thruster vessel
        parse_spec(_bad(change))
        return
    with pytest.raises(CampaignSpecError, match=match):
        parse_spec(_bad(change))


def test_options_must_be_plain_values_and_fit_every_scenario() -> None:
    with pytest.raises(CampaignSpecError, match=r"options: must hold plain TOML/JSON values"):
        parse_spec(
            _bad({"controllers": [{"controller": "lmpc", "options": {"form": np.str_("sparse"), "x": np.ones(2)}}]})
        )
    vessel = {"base.scenario": "supply-vessel-sine"}
    parse_spec(
        _bad({**vessel, "controllers": [{"controller": "lmpc", "backend": "osqp", "options": {"form": "sparse"}}]})
    )
    match = r"rejected by lmpc \[daqp\] on supply-vessel-sine: form=.sparse. does not fit"
    with pytest.raises(CampaignSpecError, match=match):
        parse_spec(
            _bad({**vessel, "controllers": [{"controller": "lmpc", "backend": "daqp", "options": {"form": "sparse"}}]})
        )
    with pytest.raises(CampaignSpecError, match=r"rejected by nmpc on supply-vessel-sine: method must be one of"):
        parse_spec(_bad({**vessel, "controllers": [{"controller": "nmpc", "options": {"method": "newton"}}]}))


def test_report_of_a_directory_without_finished_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    campaign = Campaign.builtin("demo").with_samples(1)
    from lmpc_cvx.campaign.store import CampaignStore

    CampaignStore(tmp_path).bind(campaign.spec, len(campaign.runs()))
    assert main(["campaign", "report", str(tmp_path), "--no-figures"]) == 0
    assert main(["campaign", "status", str(tmp_path)]) == 0
    assert "0/4 runs finished" in capsys.readouterr().out
