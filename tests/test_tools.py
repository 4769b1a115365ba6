"""bench, compare and reproduce end to end on short runs; their JSON has the documented keys.

No timing is asserted: machines are noisy. The full-length runs are the README's main job.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from lmpc_cvx.cli import main

pytest.importorskip("casadi", reason="bench and compare include the nonlinear reference: pip install 'lmpc-cvx[nmpc]'")

ENTRY_KEYS = {"controller", "backend", "step_time_s", "phases_s", "mse", "fallbacks", "iterations"}


def test_bench_pools_the_rounds_step_times() -> None:
    """Every round's steps after its first join the statistics; the first step is the first round's."""
    from lmpc_cvx import Backstepping, run_scenario, scenario
    from lmpc_cvx.experiments.summary import summarize

    sc = scenario("paper-case1")
    runs = [run_scenario(sc, Backstepping(sc.model, sc.trajectory), steps=6) for _ in range(3)]
    entry = summarize(runs[0], repeats=runs[1:])
    times = np.concatenate([runs[0].step_times()[1:]] + [r.step_times()[1:] for r in runs[1:]])
    assert entry["rounds"] == 3
    assert entry["step_time_s"]["median"] == float(np.median(times))
    assert entry["step_time_s"]["max"] == float(np.max(times))
    assert entry["step_time_s"]["first"] == float(runs[0].step_times()[0])
    assert entry["mse"] == dict(runs[0].mse)


def test_bench_json(tmp_path, capsys) -> None:
    path = tmp_path / "bench.json"
    assert (
        main(
            [
                "bench",
                "--scenario",
                "paper-case1-disturbed",
                "--steps",
                "12",
                "--backends",
                "clarabel,osqp",
                "--json",
                str(path),
                "--rounds",
                "2",
                "--quiet",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "benchmark on paper-case1-disturbed" in out
    data = json.loads(path.read_text())
    assert len(data["scenarios"]) == 1
    run = data["scenarios"][0]
    assert run["scenario"] == "paper-case1-disturbed" and run["steps"] == 12 and run["horizon"] == 5
    entries = run["controllers"]
    assert [(e["controller"], e["backend"], e["method"]) for e in entries] == [
        ("backstepping", None, None),
        ("lmpc", "clarabel", None),
        ("lmpc", "osqp", None),
        ("nmpc", None, "ipopt"),
        ("nmpc", None, "fatrop"),  # the default methods: IPOPT and fatrop
        ("nmpc-sqp", None, "sqpmethod"),
        ("lmpc-sqp", "clarabel", None),  # the LMPC's SQP on the first backend
    ]
    # the ratios to IPOPT and to the fastest NMPC (whichever method it is)
    nlps = [e for e in entries if e["controller"] in ("nmpc", "nmpc-sqp")]
    fastest = min(e["step_time_s"]["median"] for e in nlps)
    for e in entries:
        median = e["step_time_s"]["median"]
        assert e["speedup_vs_nmpc"] == pytest.approx(entries[3]["step_time_s"]["median"] / median)
        assert e["speedup_vs_fastest_nmpc"] == pytest.approx(fastest / median)
    assert entries[4]["fallbacks"] == 0 and entries[4]["iterations"]["median"] >= 1
    for e in entries:
        assert ENTRY_KEYS <= set(e)
        assert set(e["step_time_s"]) == {"median", "p95", "max", "first", "mean", "p99"}
        assert set(e["mse"]) == {"x", "y", "psi"}
        assert e["step_time_s"]["median"] > 0
        assert e["rounds"] == 2
    for lmpc in entries[1:3]:
        assert {"warm_start", "linearize", "build", "solve", "certify"} <= set(lmpc["phases_s"])
        calls = lmpc["solver_calls"]
        assert set(calls) == {"samples", "replayed", "form", "n", "m", "backend_solve", "bare", "cvxpy_floor", "rounds"}
        assert calls["rounds"] == [1, 2]  # timed during both rounds, in turns with the loops
        # a native backend's whole QP sequence replayed in each round: every step after the first timed
        assert calls["replayed"] is True and calls["samples"] == 2 * 11
        assert calls["form"] == "condensed" and (calls["n"], calls["m"]) == (20, 1)
        assert calls["backend_solve"] > 0 and calls["bare"] > 0 and calls["cvxpy_floor"] is None
    assert all({"scenario", "target", "ratio", "required", "met"} <= set(t) for t in data["targets"])
    assert data["targets"] == run["targets"]
    names = {t["target"] for t in data["targets"]}
    for backend in ("clarabel", "osqp"):
        assert f"LMPC {backend} step vs bare solver call" in names
        assert f"LMPC {backend} solve phase vs bare solver call" in names
    sqp = entries[-1]
    assert "solver_calls" not in sqp and sqp["subproblems"]["mean"] > 1.0 and entries[1]["subproblems"]["max"] == 1
    assert data["schema"] == "lmpc-cvx/bench/10" and data["rounds"] == 2 and data["peak_rss_mb"] > 10.0
    assert data["horizons"] is None and data["forms"] is None  # each scenario's own horizon, form="auto"
    assert [e["form"] for e in entries] == [None, "condensed", "condensed", None, None, None, "condensed"]
    assert all(t["horizon"] == 5 for t in data["targets"])
    assert {"python", "platform", "processor", "cpus", "versions"} <= set(data["machine"])
    # the README's speed table, regenerated from the file between its markers
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## Speed\n\n<!-- speed-table:start -->\nold\n<!-- speed-table:end -->\n\nrest\n")
    assert main(["bench-table", str(path), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "old" not in text and text.endswith("<!-- speed-table:end -->\n\nrest\n")
    assert "| lmpc | clarabel |" in text and "**paper-case1-disturbed** (12 steps)" in text
    assert (
        "| scenario | backend | SQP step [us] | QPs a step | per QP [us] | IPOPT [us] | sqpmethod [us] | fatrop [us] |"
        in text
    )
    assert "| vs IPOPT | vs fastest NMPC | vs backstepping |" in text and "| nmpc | fatrop |" in text
    assert main(["bench-table", str(path)]) == 0
    assert "| lmpc | osqp |" in capsys.readouterr().out


def test_bench_over_horizons(tmp_path, capsys) -> None:
    """``--horizons``: one entry per scenario and horizon, every contender at each; the table and the figure."""
    pytest.importorskip("matplotlib", reason="--plot needs matplotlib: pip install 'lmpc-cvx[plots]'")
    path, plot = tmp_path / "horizons.json", tmp_path / "horizons.png"
    args = ["bench", "--scenario", "paper-case1-disturbed", "--steps", "6", "--horizons", "3,8", "--rounds", "1"]
    args += ["--backends", "osqp,daqp", "--forms", "condensed,sparse", "--json", str(path), "--plot", str(plot)]
    assert main([*args, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "benchmark on paper-case1-disturbed (N = 3, 6 steps)" in out and "(N = 8, 6 steps)" in out
    data = json.loads(path.read_text())
    assert data["schema"] == "lmpc-cvx/bench/10" and data["horizons"] == [3, 8]
    assert data["forms"] == ["condensed", "sparse"]
    assert [(r["scenario"], r["horizon"]) for r in data["scenarios"]] == [("paper-case1-disturbed", h) for h in (3, 8)]
    for run in data["scenarios"]:
        h, entries = run["horizon"], run["controllers"]
        assert [(e["controller"], e["backend"], e["method"], e["form"]) for e in entries] == [
            ("backstepping", None, None, None),
            ("lmpc", "osqp", None, "condensed"),
            ("lmpc", "osqp", None, "sparse"),
            ("lmpc", "daqp", None, "condensed"),  # DAQP is dense only: no sparse contender
            ("nmpc", None, "ipopt", None),
            ("nmpc", None, "fatrop", None),
            ("nmpc-sqp", None, "sqpmethod", None),
            ("lmpc-sqp", "osqp", None, route_form(h)),
        ]
        # every LMPC's QP is of the run's horizon: 4 thrusts a stage condensed, 6 states and 4 thrusts sparse
        for e in entries[1:4]:
            n = e["solver_calls"]["n"]
            assert n == (4 * h if e["form"] == "condensed" else 10 * h), (e["backend"], e["form"], n)
        names = [t["target"] for t in run["targets"]]
        assert f"fastest native LMPC ({_fastest(entries)}) vs fatrop step" in names
        assert "LMPC osqp sparse step vs bare solver call" in names and "LMPC daqp step vs bare solver call" in names
        assert not any("backstepping" in name for name in names)  # the scenario's own horizon (5) only
        assert {t["horizon"] for t in run["targets"]} == {h}
    assert data["targets"] == [t for run in data["scenarios"] for t in run["targets"]]  # no N = 20 and 100
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    readme = tmp_path / "README.md"
    speed = "<!-- speed-table:start -->\nkept\n<!-- speed-table:end -->"
    readme.write_text(f"# x\n\n{speed}\n\n<!-- horizon-table:start -->\nold\n<!-- horizon-table:end -->\n")
    assert main(["bench-table", str(path), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert speed in text and "old" not in text  # the horizon table replaced, the speed table kept
    assert "| controller | backend | N = 3 | N = 8 |" in text and "| lmpc | osqp sparse |" in text
    assert "--horizons 3,8 --steps 6 --backends osqp,daqp --rounds 1 --forms condensed,sparse`" in text
    assert "HPIPM's library" not in text  # no HPIPM run
    from lmpc_cvx.experiments.horizontable import horizon_table

    for run in data["scenarios"]:  # an HPIPM run on the faster BLASFEO names it in the table's first line
        for e in run["controllers"]:
            e["backend"] = "hpipm" if e["backend"] == "osqp" else e["backend"]
    data["machine"]["versions"]["hpipm"] = "3.8.2; BLASFEO X64_INTEL_HASWELL (comma-deps-acados 0.2.2.post92)"
    first = horizon_table(data).splitlines()[0]
    assert first.endswith("HPIPM's library: BLASFEO X64_INTEL_HASWELL (comma-deps-acados 0.2.2.post92).")


def route_form(horizon: int) -> str:
    from lmpc_cvx.control.route import auto_form

    return auto_form(horizon, 4, "osqp")  # the Falcon's four thrusters


def _fastest(entries: list[dict]) -> str:
    from lmpc_cvx.experiments.summary import backend_label

    natives = [e for e in entries if e["controller"] == "lmpc"]
    return backend_label(min(natives, key=lambda e: e["step_time_s"]["median"]), entries)


def test_the_scaling_target_follows_the_fastest_lmpc_from_100_back_to_20() -> None:
    from lmpc_cvx.experiments.targets import TARGET_SCALING, horizon_targets

    def run(h: int, steps: dict[str, float]) -> dict:
        rows = [{"controller": "lmpc", "backend": b, "step_time_s": {"median": t}} for b, t in steps.items()]
        rows.append({"controller": "nmpc", "backend": None, "step_time_s": {"median": 1.0}})
        rows.append({"controller": "lmpc", "backend": "cvxpy-osqp", "step_time_s": {"median": 1e-9}})  # not native
        return {"scenario": "s", "horizon": h, "controllers": rows}

    runs = [run(5, {"daqp": 1e-5}), run(20, {"daqp": 2e-4, "hpipm": 5e-4}), run(100, {"daqp": 9e-3, "hpipm": 1.5e-3})]
    (t,) = horizon_targets(runs)
    assert t["scenario"] == "s" and t["horizon"] is None and t["required"] == f"<= {TARGET_SCALING:g}"
    # the fastest at N = 100 is hpipm: its own step at N = 20, not daqp's (the fastest there)
    assert t["ratio"] == pytest.approx(1.5e-3 / 5e-4) and t["met"] is (1.5e-3 / 5e-4 <= TARGET_SCALING)
    assert t["target"] == "fastest native LMPC (hpipm) step at N = 100 vs its step at N = 20"
    assert horizon_targets(runs[:2]) == []  # without N = 100
    slow = [*runs[:2], run(100, {"daqp": 9e-3, "hpipm": 5e-3})]
    assert horizon_targets(slow)[0]["met"] is False  # 5e-3 / 5e-4 = 10 > 6


def test_compare_json(tmp_path, capsys) -> None:
    path = tmp_path / "compare.json"
    assert (
        main(
            [
                "compare",
                "--scenario",
                "paper-case2-disturbed",
                "--steps",
                "20",
                "--stride",
                "5",
                "--backends",
                "clarabel,osqp,daqp",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    data = json.loads(path.read_text())
    assert [r["backend"] for r in data["backends"]] == ["clarabel", "osqp", "daqp"]
    for row in data["backends"]:
        assert row["qps"] == 4 and row["solved"] == 4
        # each backend's first thrust agrees with Clarabel at 1e-10 to its tolerance (< 0.05 N)
        assert row["u0_max_abs_diff_N"] < 0.05
        assert row["primal_residual_max"] < 1e-5
    gap = data["nonlinear_gap"]
    assert gap["states"] == 4 and set(gap["nmpc_mse"]) == {"x", "y", "psi"}
    # the NLP optimum can be no worse than the LMPC plan on the nonlinear model (IPOPT tol 1e-8)
    assert gap["objective_rel_gap"]["min"] > -1e-6
    # one row per NLP method (the default: IPOPT and fatrop), IPOPT's the gap's
    rows = data["nmpc"]
    assert [(r["controller"], r["method"]) for r in rows] == [("nmpc", "ipopt"), ("nmpc", "fatrop")]
    ipopt, fatrop = rows
    assert gap == {key: ipopt[key] for key in gap}
    assert ipopt["u0_max_abs_diff_vs_ipopt_N"] == 0.0 and ipopt["objective_max_rel_diff_vs_ipopt"] == 0.0
    assert fatrop["states"] == 4 and fatrop["statuses"] == {"Success": 4} and fatrop["fallbacks"] == 0
    # the same optimum as IPOPT's (tests/test_fatrop.py: 1e-5 of the half-width, 5e-3 N on the Falcon)
    assert fatrop["u0_max_abs_diff_vs_ipopt_N"] < 5e-3 and fatrop["objective_max_rel_diff_vs_ipopt"] < 1e-7
    for axis in ("x", "y", "psi"):
        assert fatrop["nmpc_mse"][axis] == pytest.approx(ipopt["nmpc_mse"][axis], rel=0.03)
    assert fatrop["step_time_s"]["median"] > 0 and fatrop["iterations"]["median"] >= 1
    out = capsys.readouterr().out
    assert "solver comparison on paper-case2-disturbed: 4 QPs (every 5th step of 20)" in out
    assert "NMPC fatrop" in out and "NMPC ipopt" in out


def test_reproduce_writes_tables_figures_and_runs(tmp_path) -> None:
    pytest.importorskip("matplotlib", reason="figures need matplotlib: pip install 'lmpc-cvx[plots]'")
    from lmpc_cvx.experiments.reproduce import reproduce

    lines: list[str] = []
    data = reproduce(tmp_path, backend="clarabel", progress=False, steps=10, echo=lines.append)
    assert data["backend"] == "clarabel"
    assert set(data["scenarios"]) == {"paper-case1", "paper-case2", "paper-case1-disturbed", "paper-case2-disturbed"}
    table1 = data["scenarios"]["paper-case1-disturbed"]
    assert table1["table"] == "I"
    for row in table1["rows"]:
        assert {"axis", "backstepping", "lmpc", "improvement_pct", "paper"} <= set(row)
    loaded = json.loads((tmp_path / "tables.json").read_text())
    assert loaded["schema"] == "lmpc-cvx/tables/1" and len(loaded["figures"]) == 10
    for name in loaded["figures"]:
        assert (tmp_path / name).stat().st_size > 10_000
    assert (tmp_path / "tables.md").read_text().count("| x [m^2]") == 4
    assert (tmp_path / "paper-case2-disturbed-lmpc.json").exists()
    assert any("Table II" in line for line in lines)


# --- arguments and output files are checked before any run ---------------------------------------------
@pytest.fixture
def no_runs(monkeypatch):
    import lmpc_cvx.experiments.bench
    import lmpc_cvx.experiments.compare
    import lmpc_cvx.experiments.reproduce

    def forbidden(*args, **kwargs):
        raise AssertionError("a closed loop was started although the arguments are invalid")

    for module in (lmpc_cvx.experiments.reproduce, lmpc_cvx.experiments.bench, lmpc_cvx.experiments.compare):
        monkeypatch.setattr(module, "run_scenario", forbidden)


@pytest.mark.parametrize(
    "function, kwargs, error, match",
    [
        ("bench", {"steps": 0}, "InvalidArgumentError", "steps must be an integer >= 1"),
        ("bench", {"steps": 10**12}, "InvalidArgumentError", "steps must be an integer from 1"),
        ("bench", {"backends": ["nope"]}, "UnknownBackendError", "unknown backend 'nope'"),
        ("bench", {"backends": "osqp"}, "InvalidArgumentError", "not the string"),
        ("bench", {"backends": []}, "InvalidArgumentError", "at least one"),
        ("compare", {"stride": 0}, "InvalidArgumentError", "stride must be an integer >= 1"),
        ("compare", {"stride": -1}, "InvalidArgumentError", "stride must be an integer >= 1"),
        ("compare", {"stride": 1.5}, "InvalidArgumentError", "stride"),
        ("compare", {"steps": -1}, "InvalidArgumentError", "steps"),
        ("compare", {"backends": ["nope"]}, "UnknownBackendError", "nope"),
        ("bench", {"methods": ["snopt"]}, "UnknownNameError", "methods must be one of .*fatrop"),
        ("bench", {"methods": "fatrop"}, "InvalidArgumentError", "not the string"),
        ("bench", {"methods": []}, "InvalidArgumentError", "at least one NMPC method"),
        ("bench", {"horizons": "5,10"}, "InvalidArgumentError", "not the string"),
        ("bench", {"horizons": []}, "InvalidArgumentError", "at least one horizon"),
        ("bench", {"horizons": [5, True]}, "InvalidArgumentError", "horizons: each must be an integer .* got True"),
        ("bench", {"horizons": [5, 2000]}, "InvalidArgumentError", "from 1 to 1000, got 2000"),
        ("bench", {"horizons": [10, 10]}, "InvalidArgumentError", "10 is given more than once"),
        ("bench", {"forms": "sparse"}, "InvalidArgumentError", "not the string"),
        ("bench", {"forms": []}, "InvalidArgumentError", "at least one form"),
        ("bench", {"forms": ["auto"]}, "UnknownNameError", "forms must be one of"),
        ("compare", {"methods": ["snopt"]}, "UnknownNameError", "methods must be one of"),
    ],
)
def test_bench_and_compare_check_their_arguments_first(function, kwargs, error, match, no_runs) -> None:
    import lmpc_cvx.errors
    import lmpc_cvx.experiments.bench
    import lmpc_cvx.experiments.compare

    call = lmpc_cvx.experiments.bench.bench if function == "bench" else lmpc_cvx.experiments.compare.compare
    with pytest.raises(getattr(lmpc_cvx.errors, error), match=match):
        call(**kwargs)


def test_reproduce_refuses_bad_outputs_before_running(tmp_path, no_runs) -> None:
    from lmpc_cvx.errors import OutputFileError
    from lmpc_cvx.experiments.reproduce import reproduce

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputFileError, match="not a directory"):
        reproduce(tmp_path / "file", backend="clarabel", progress=False, figures=False, echo=lambda s: None)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "tables.json").mkdir()  # a directory where the tables go
    with pytest.raises(OutputFileError, match="tables.json.*it is a directory"):
        reproduce(tmp_path / "out", backend="clarabel", progress=False, figures=False, echo=lambda s: None)
    (tmp_path / "out" / "tables.json").rmdir()
    (tmp_path / "out" / "fig02_case1_plane.png").mkdir()
    with pytest.raises(OutputFileError, match="fig02_case1_plane.png"):
        reproduce(tmp_path / "out", backend="clarabel", progress=False, figures=True, echo=lambda s: None)


def test_reproduce_writes_every_file_atomically_and_standard_json(tmp_path) -> None:
    from lmpc_cvx.experiments.reproduce import reproduce

    def reject(token):
        raise ValueError(token)

    reproduce(
        tmp_path,
        backend="clarabel",
        progress=False,
        steps=3,
        figures=False,
        scenarios=["paper-case1"],
        echo=lambda s: None,
    )
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["paper-case1-backstepping.json", "paper-case1-lmpc.json", "tables.json", "tables.md"]
    for name in names:
        if name.endswith(".json"):
            json.loads((tmp_path / name).read_text(), parse_constant=reject)


def test_the_probes_share_the_pairs_among_the_rounds() -> None:
    from lmpc_cvx.experiments.bench import _share

    assert _share(7, 0, 3) + _share(7, 1, 3) + _share(7, 2, 3) == [0, 3, 6, 1, 4, 2, 5]
    assert _share(4, 0, 1) == [0, 1, 2, 3]


def test_the_probe_replays_the_run_so_that_every_solver_starts_where_the_loop_did() -> None:
    """A native backend's probe solves the run's whole QP sequence in order, on the backend and on the bare solver.

    OSQP's step size carries over from solve to solve, so its iterations on a QP depend on every
    QP before it: a replay that starts each QP where the closed loop started it takes, step by
    step, the closed loop's iterations (exactly: the same QPs on the readable route, the same
    deterministic solver), on a new backend and on the bare native solver alike.
    """
    pytest.importorskip("osqp", reason="pip install 'lmpc-cvx[osqp]'")
    from lmpc_cvx import LMPC, run_scenario, scenario
    from lmpc_cvx.experiments.probe import SolverProbe

    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend="osqp")
    result = run_scenario(sc, ctrl, steps=12)
    loop = [r.solver.iterations for r in result.records]
    assert len(set(loop)) > 1  # the iterations vary along the run

    probe = SolverProbe(ctrl, result)
    assert probe.replayed and probe.items == 12 and not probe.pairs
    fresh, bare = [], []
    solve = probe._fresh.solve

    def counted(qp, warm_start=None):
        answer = solve(qp, warm_start=warm_start)
        fresh.append(answer.iterations)
        return answer

    probe._fresh.solve = counted
    for rnd in (1, 2):  # every round replays the sequence from its start
        fresh.clear()
        bare.clear()
        for k in range(probe.items):
            probe.measure(k, rnd)
            bare.append(probe._other._native.info.iter)
        assert fresh == loop and bare == loop
    summary = probe.summary()
    assert summary["replayed"] and summary["samples"] == 2 * 11 and summary["rounds"] == [1, 2]
    assert summary["backend_solve"] > 0 and summary["bare"] > 0


def test_the_turns_put_the_loops_a_ratio_compares_side_by_side() -> None:
    from lmpc_cvx.experiments.bench import _turn_order

    contenders = [("backstepping", None, {}), ("lmpc", "daqp", {}), ("lmpc", "osqp", {}), ("nmpc", "ipopt", {})]
    assert _turn_order(contenders) == [0, 3, 1, 2]  # the NMPC next to the backstepping and the fastest LMPC


def test_the_replay_leaves_out_the_steps_that_solved_no_qp() -> None:
    """A step whose warm start diverged (a fallback before any solve) has no QP to replay: it is left out."""
    pytest.importorskip("osqp", reason="pip install 'lmpc-cvx[osqp]'")
    from lmpc_cvx import LMPC, run_scenario, scenario
    from lmpc_cvx.experiments.probe import SolverProbe

    sc = scenario("paper-case1-disturbed")
    ctrl = LMPC(sc.model, sc.trajectory, backend="osqp")
    result = run_scenario(sc, ctrl, steps=8)
    rollout = ctrl.warm_start_trajectory
    calls = []

    def diverging(x, ref, guess, h_sat):
        calls.append(ref.t[0])
        if len(calls) == 4:  # step 3's warm start
            raise ArithmeticError("the warm start diverged")
        return rollout(x, ref, guess, h_sat)

    ctrl.warm_start_trajectory = diverging
    probe = SolverProbe(ctrl, result)
    assert len(calls) == 8 and probe.items == 7
    for k in range(probe.items):
        probe.measure(k, 1)
    assert probe.summary()["samples"] == 6


def test_the_targets_leave_the_retired_cvxpy_vs_ipopt_one_out() -> None:
    """A cvxpy LMPC is held to cvxpy's floor, not to a speed-up over IPOPT (its floor is IPOPT's step)."""
    from lmpc_cvx.experiments.targets import evaluate_targets

    def entry(controller: str, backend: str | None, median: float, **more: object) -> dict:
        mse = {"x": 1.0, "y": 1.0, "psi": 1.0}
        return {"controller": controller, "backend": backend, "step_time_s": {"median": median}, "mse": mse, **more}

    entries = [
        entry("nmpc", None, 2e-3),
        entry("lmpc", "osqp", 1e-4, phases_s={"solve": 6e-5}, solver_calls={"bare": 5e-5}),
        entry("lmpc", "cvxpy-osqp", 2.2e-3, phases_s={"solve": 2.1e-3}, solver_calls={"cvxpy_floor": 2e-3}),
    ]
    names = [t["target"] for t in evaluate_targets(entries, "s")]
    assert "LMPC cvxpy-osqp step vs cvxpy floor + native non-solve" in names
    assert "fastest native LMPC (osqp) vs IPOPT step" in names
    assert not any("cvxpy" in name and "IPOPT" in name for name in names)
