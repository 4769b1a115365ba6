"""The statistics, text report and figures of a campaign table (lmpc_cvx.campaign.report).

The tables are synthetic (no simulation): every statistic is recomputed here with numpy from
the table and compared with the report.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

pd = pytest.importorskip("pandas")

from lmpc_cvx.campaign.report import (  # noqa: E402
    REPORT_SCHEMA,
    bootstrap_ci,
    format_report,
    p95,
    summarize,
    write_figures,
)
from lmpc_cvx.errors import InvalidArgumentError  # noqa: E402
from lmpc_cvx.io import dumps  # noqa: E402

LABELS = {"backstepping": ("backstepping", None), "lmpc [daqp]": ("lmpc", "daqp"), "nmpc": ("nmpc", np.nan)}


def _table(conditions, samples=12, *, seed=1, fail=lambda cond, label, s: False, scenarios=("case1",)):
    """A campaign table: ``conditions`` is a list of dicts of grid values."""
    rng = np.random.default_rng(seed)
    rows = []
    for scenario, cond, (label, (controller, backend)), s in itertools.product(
        scenarios, conditions, LABELS.items(), range(samples)
    ):
        failed = fail(cond, label, s)
        scale = 1.0 + 10 * cond.get("hydro_error", 0.0)
        mse = {f"mse_{a}": np.nan if failed else scale * rng.lognormal(0.0, 0.5) for a in ("x", "y", "psi")}
        rows.append(
            {
                "run_key": f"{scenario}-{cond}-{label}-{s}",
                "scenario": scenario,
                "controller": controller,
                "backend": backend,
                "label": label,
                "sample": s,
                **cond,
                "disturbance_magnitude": rng.uniform(0, 1),
                "status": "failed" if failed else "ok",
                "error": "SimulationError: boom" if failed else None,
                **mse,
                "fallbacks": int(rng.integers(0, 5)),
                "steps_done": int(rng.integers(1, 40)) if failed else 200,
                "max_box_excess": float(rng.uniform(-2.0, -0.1)),
                "max_contraction_margin": np.nan if controller == "backstepping" else float(rng.uniform(-1, 0)),
                "violations": 0,
                "step_time_median_s": float(rng.uniform(1e-4, 2e-4)),
                "step_time_p95_s": float(rng.uniform(2e-4, 4e-4)),
                "step_time_max_s": float(rng.uniform(4e-4, 1e-3)),
                "wall_s": 1.0,
            }
        )
    return pd.DataFrame(rows)


HYDRO = [{"hydro_error": h} for h in (0.0, 0.1, 0.2)]


def _rows(table, group, grid):
    mask = (table["scenario"] == group["scenario"]) & (table["label"] == group["label"])
    for name in grid:
        mask &= table[name] == group["condition"][name]
    return table[mask]


def _close(a, b):
    if a is None or b is None:
        return a is b
    return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=0.0)


def test_statistics_equal_the_values_recomputed_from_the_table() -> None:
    fail = lambda cond, label, s: label == "nmpc" and s % 4 == 0  # noqa: E731
    table = _table(HYDRO, fail=fail)
    table.loc[3, "violations"] = 2  # reported, not asserted
    table.loc[5, "max_box_excess"] = 0.25
    report = summarize(table, ["hydro_error"], resamples=300)
    assert report["schema"] == REPORT_SCHEMA and report["level"] == 0.95
    assert report["runs"] == len(table) and report["failed"] == int((table["status"] == "failed").sum()) == 9
    assert len(report["groups"]) == 3 * 3
    for g in report["groups"]:
        rows = _rows(table, g, ["hydro_error"])
        ok = rows[rows["status"] == "ok"]
        assert (g["runs"], g["ok"]) == (len(rows), len(ok))
        assert g["success_rate"] == len(ok) / len(rows)
        assert (g["controller"], g["backend"]) == (
            LABELS[g["label"]][0],
            LABELS[g["label"]][1] if g["label"] == "lmpc [daqp]" else None,
        )
        for axis in ("x", "y", "psi"):
            v = ok[f"mse_{axis}"].to_numpy(dtype=float)
            stats = g["mse"][axis]
            assert _close(stats["mean"], float(np.mean(v)))
            assert _close(stats["median"], float(np.median(v)))
            assert _close(stats["p95"], float(np.percentile(v, 95)))
            assert stats["mean_ci"] == list(bootstrap_ci(v, np.mean, resamples=300))
            assert stats["median_ci"] == list(bootstrap_ci(v, np.median, resamples=300))
            assert stats["p95_ci"] == list(bootstrap_ci(v, p95, resamples=300))
        assert _close(g["fallback_rate"], ok["fallbacks"].sum() / ok["steps_done"].sum())
        assert _close(g["worst_box_excess"], float(rows["max_box_excess"].max()))
        margin = rows["max_contraction_margin"].to_numpy(dtype=float)
        if g["controller"] == "backstepping":
            assert g["worst_contraction_margin"] is None
        else:
            assert _close(g["worst_contraction_margin"], float(np.nanmax(margin)))
        assert g["violations"] == int(rows["violations"].sum())
        assert _close(g["step_time_s"]["median"], float(np.median(rows["step_time_median_s"])))
        assert _close(g["step_time_s"]["run_p95_median"], float(np.median(rows["step_time_p95_s"])))
        assert _close(g["step_time_s"]["max"], float(rows["step_time_max_s"].max()))
    assert sum(g["violations"] for g in report["groups"]) == 2
    assert max(g["worst_box_excess"] for g in report["groups"]) == 0.25


def test_groups_are_sorted_by_scenario_condition_and_label() -> None:
    table = _table(HYDRO[::-1], samples=3, scenarios=("b-case", "a-case")).sample(frac=1.0, random_state=0)
    groups = summarize(table, ["hydro_error"], resamples=50)["groups"]
    keys = [(g["scenario"], g["condition"]["hydro_error"], g["label"]) for g in groups]
    assert keys == sorted(keys) and len(keys) == 2 * 3 * 3
    assert list(groups[0]) == [
        "scenario", "condition", "label", "controller", "backend", "runs", "ok", "success_rate", "mse",
        "fallback_rate", "worst_box_excess", "worst_contraction_margin", "violations", "step_time_s",
    ]  # fmt: skip
    assert list(groups[0]["mse"]["x"]) == ["mean", "median", "p95", "mean_ci", "median_ci", "p95_ci"]


def test_a_grid_with_two_parameters_has_one_group_per_combination_in_numeric_order() -> None:
    conditions = [{"hydro_error": h, "current": c} for h in (0.2, 0.05, 0.1) for c in ("weak", "strong")]
    table = _table(conditions, samples=4)
    report = summarize(table, ["hydro_error", "current"], resamples=50)
    groups = report["groups"]
    assert len(groups) == 3 * 2 * 3
    seen = [(g["condition"]["hydro_error"], g["condition"]["current"]) for g in groups[::3]]
    assert seen == [(h, c) for h in (0.05, 0.1, 0.2) for c in ("strong", "weak")]  # 0.05 < 0.1: numbers, not text
    for g in groups:
        assert set(g["condition"]) == {"hydro_error", "current"} and g["runs"] == 4
        rows = _rows(table, g, ["hydro_error", "current"])
        assert _close(g["mse"]["y"]["mean"], float(rows["mse_y"].mean()))
    assert "hydro_error=0.05,current=strong" in format_report(report)


def test_the_ci_contains_the_estimate_and_shrinks_with_more_runs() -> None:
    rng = np.random.default_rng(7)
    widths = []
    for n in (20, 2000):
        values = rng.normal(5.0, 1.0, n)
        for statistic in (np.mean, np.median, p95):
            lo, hi = bootstrap_ci(values, statistic)
            assert lo <= float(statistic(values)) <= hi
        lo, hi = bootstrap_ci(values, np.mean)
        widths.append(hi - lo)
        assert hi - lo == pytest.approx(2 * 1.96 / math.sqrt(n), rel=0.35)  # the normal-theory width
    assert widths[1] < widths[0] / 5
    small, large = (summarize(_table([{}], samples=n), [], resamples=500)["groups"][1] for n in (10, 400))
    for axis in ("x", "y", "psi"):
        for name in ("mean", "median", "p95"):
            for g in (small, large):
                lo, hi = g["mse"][axis][f"{name}_ci"]
                assert lo <= g["mse"][axis][name] <= hi
            width = lambda g: g["mse"][axis][f"{name}_ci"][1] - g["mse"][axis][f"{name}_ci"][0]  # noqa: E731
            assert width(large) < width(small)


def test_the_bootstrap_is_reproducible_and_follows_its_arguments() -> None:
    values = np.random.default_rng(3).lognormal(size=50)
    assert bootstrap_ci(values, np.median, seed=4) == bootstrap_ci(values, np.median, seed=4)
    assert bootstrap_ci(values, np.median, seed=4) != bootstrap_ci(values, np.median, seed=5)
    lo90, hi90 = bootstrap_ci(values, np.mean, level=0.9)
    lo99, hi99 = bootstrap_ci(values, np.mean, level=0.99)
    assert lo99 < lo90 < hi90 < hi99
    # the same resamples, whether the statistic takes ``axis`` or not; NaN and inf are dropped
    noisy = np.concatenate([values, [np.nan, np.inf, -np.inf]])
    assert bootstrap_ci(noisy, lambda v: np.percentile(v, 95)) == bootstrap_ci(values, p95)
    assert all(math.isnan(b) for b in bootstrap_ci([1.0, np.nan], np.mean) + bootstrap_ci([], np.mean))
    assert bootstrap_ci([2.0, 2.0, 2.0], np.mean) == (2.0, 2.0)
    table = _table(HYDRO, samples=8)
    assert summarize(table, ["hydro_error"], seed=9) == summarize(table, ["hydro_error"], seed=9)
    assert summarize(table, ["hydro_error"], seed=9) != summarize(table, ["hydro_error"], seed=10)
    for bad in (0, 1, 1.5, True, "0.9"):
        with pytest.raises(InvalidArgumentError, match="level"):
            bootstrap_ci(values, np.mean, level=bad)
    with pytest.raises(InvalidArgumentError, match="resamples"):
        summarize(table, ["hydro_error"], resamples=0)
    with pytest.raises(InvalidArgumentError, match="seed"):
        bootstrap_ci(values, np.mean, seed=-1)


def test_failed_runs_are_counted_and_left_out_of_the_mse_statistics() -> None:
    fail = lambda cond, label, s: (label == "lmpc [daqp]" and s < 3) or (label == "nmpc" and cond["hydro_error"] > 0.15)  # noqa: E731
    table = _table(HYDRO, samples=10, fail=fail)
    table.loc[table["status"] == "failed", "mse_x"] = 1e9  # a partial MSE of a failed run must not count
    report = summarize(table, ["hydro_error"], resamples=100)
    assert report["failed"] == 3 * 3 + 10
    by = {(g["condition"]["hydro_error"], g["label"]): g for g in report["groups"]}
    g = by[(0.0, "lmpc [daqp]")]
    assert (g["runs"], g["ok"], g["success_rate"]) == (10, 7, 0.7)
    ok = _rows(table, g, ["hydro_error"]).query("status == 'ok'")
    assert g["mse"]["x"]["mean"] == pytest.approx(ok["mse_x"].mean()) and g["mse"]["x"]["p95_ci"][1] < 1e3
    dead = by[(0.2, "nmpc")]  # every run failed
    assert (dead["runs"], dead["ok"], dead["success_rate"]) == (10, 0, 0.0)
    for axis in ("x", "y", "psi"):
        stats = dead["mse"][axis]
        assert all(math.isnan(stats[k]) for k in ("mean", "median", "p95"))
        assert all(math.isnan(b) for k in ("mean_ci", "median_ci", "p95_ci") for b in stats[k])
    assert math.isnan(dead["fallback_rate"])  # no ok run, no steps
    assert dead["worst_contraction_margin"] is not None  # margins of failed runs still count
    lines = format_report(report).splitlines()
    assert len(lines) == 3 + len(report["groups"])  # title, header, the groups, the legend
    assert lines[-1].startswith("fallback: ") and "viol: the steps whose applied thrust left the box" in lines[-1]
    assert any("0/10" in line and "nmpc" in line for line in lines)


def test_the_report_round_trips_through_json() -> None:
    table = _table(HYDRO, samples=6, fail=lambda cond, label, s: label == "nmpc" and cond["hydro_error"] == 0.2)
    report = summarize(table, ["hydro_error"], resamples=100)
    text = json.dumps(report, allow_nan=True)
    back = json.loads(text)
    assert json.dumps(back, allow_nan=True) == text
    assert back["groups"][0]["backend"] is None and back["groups"][0]["worst_contraction_margin"] is None
    strict = json.loads(dumps(report))  # the library's writer: NaN as the string "NaN"
    assert strict["groups"][-1]["mse"]["x"]["mean"] == "NaN"
    assert format_report(strict) == format_report(back) == format_report(report)


def test_format_report_has_one_line_per_group() -> None:
    table = _table(HYDRO, samples=5)
    report = summarize(table, ["hydro_error"], resamples=100)
    text = format_report(report)
    lines = text.splitlines()
    assert lines[0].startswith(f"{REPORT_SCHEMA}: {len(table)} runs, 0 failed")
    assert lines[1].split()[:4] == ["scenario", "condition", "label", "ok/runs"]
    assert len(lines) == 3 + 9 and all("5/5" in line for line in lines[2:-1])  # and the legend
    g = report["groups"][1]
    us = f"{g['step_time_s']['median'] * 1e6:.0f}"
    assert lines[3].split()[-1] == us and f"{g['fallback_rate']:.2%}" in lines[3]
    assert f"{g['mse']['psi']['mean']:.3g} [{g['mse']['psi']['mean_ci'][0]:.3g}," in lines[3]


def test_an_empty_table_and_bad_arguments() -> None:
    empty = _table(HYDRO).iloc[:0]
    report = summarize(empty, ["hydro_error"])
    assert (report["runs"], report["failed"], report["groups"]) == (0, 0, [])
    assert len(format_report(report).splitlines()) == 3  # title, header, legend
    table = _table(HYDRO, samples=2)
    with pytest.raises(InvalidArgumentError, match="hydro"):
        summarize(table, "hydro_error")
    with pytest.raises(InvalidArgumentError, match="lacks"):
        summarize(table, ["wave_height"])
    with pytest.raises(InvalidArgumentError, match="lacks"):
        summarize(table.drop(columns=["steps_done"]), ["hydro_error"])
    with pytest.raises(InvalidArgumentError):
        summarize(table, ["label"])


def _pngs(paths):
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return sorted(p.name for p in paths)


def test_figures_with_hydro_error_include_a_group_where_every_run_failed(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    fail = lambda cond, label, s: label == "nmpc" and cond["hydro_error"] == 0.2  # noqa: E731
    table = _table(HYDRO, samples=6, fail=fail, scenarios=("case 1/a", "case2"))
    paths = write_figures(table, ["hydro_error"], tmp_path / "figs")
    assert [p.parent for p in paths] == [(tmp_path / "figs").resolve()] * len(paths)
    assert _pngs(paths) == sorted(
        ["mse_vs_hydro_error_case_1_a.png", "boxplots_case_1_a.png", "mse_vs_hydro_error_case2.png"]
        + ["boxplots_case2.png", "success_rate.png"]
    )


def test_figures_without_hydro_error_and_with_a_single_condition(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    table = _table([{"current": "weak"}, {"current": "strong"}], samples=3)
    assert _pngs(write_figures(table, ["current"], tmp_path / "a")) == ["boxplots_case1.png", "success_rate.png"]
    single = _table([{"hydro_error": 0.1}], samples=1, fail=lambda cond, label, s: label == "nmpc")
    names = _pngs(write_figures(single, ["hydro_error"], tmp_path / "b", level=0.9, seed=3))
    assert names == ["boxplots_case1.png", "mse_vs_hydro_error_case1.png", "success_rate.png"]
    two = _table([{"hydro_error": h, "current": c} for h in (0.0, 0.2) for c in ("weak", "strong")], samples=3)
    assert len(write_figures(two, ["current", "hydro_error"], tmp_path / "c")) == 3
    assert _pngs(write_figures(_table([{}], samples=2), [], tmp_path / "d")) == [
        "boxplots_case1.png",
        "success_rate.png",
    ]
    all_failed = _table(HYDRO, samples=2, fail=lambda cond, label, s: True)
    assert len(write_figures(all_failed, ["hydro_error"], tmp_path / "e")) == 3
