"""hls regress without ROS: the tolerances file and its errors, the verdict of each metric,
signals aligned by stamp, what a path names, baselines, the table and the JUnit XML.

The golden bags (tests/data/golden/) are the runs; a changed metrics.json (a run directory
of hls report) stands in for a candidate that regressed. A design change through the graph
is tests/system/test_regression_workflow.py's."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hls_tools.regress import (
    RegressError,
    Tolerance,
    ToleranceError,
    compare,
    compare_metrics,
    load_tolerances,
    write_baseline,
)
from hls_tools.regress.cli import main as regress_main
from hls_tools.regress.metric_names import known_metrics, metric_values
from hls_tools.regress.runs import find_runs
from hls_tools.regress.signals import compare_signal
from hls_tools.regress.tolerances import SignalBand, Tolerances, parse_tolerances
from hls_tools.report import ReportOptions, SIGNAL_METRICS

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"
OPTIONS = ReportOptions(transient_s=0.1)


def _tolerances(metrics, **kwargs) -> Tolerances:
    return Tolerances(metrics=metrics, **kwargs)


@pytest.fixture(scope="module")
def golden_metrics(tmp_path_factory) -> Path:
    """The golden runs as hls report writes them: <run>/metrics.json (no bag)."""
    from hls_tools.report import analyse_bag

    out = tmp_path_factory.mktemp("golden_metrics")
    for name in ("case2_step", "case1_ramp"):
        (out / name).mkdir()
        values = analyse_bag(GOLDEN / name / "bag", options=OPTIONS).values
        (out / name / "metrics.json").write_text(json.dumps(values))
    return out


# -- tolerances ---------------------------------------------------------------------------


def test_the_shipped_tolerances_cover_every_metric_of_metrics_json():
    """Every metric the report can write has an entry in the defaults (so a user who copies
    them judges everything): a metric added to the report must get a tolerance there."""
    tolerances = load_tolerances()
    missing = [name for name in known_metrics() if name not in tolerances.metrics]
    assert missing == [], f"config/regress_tolerances.yaml has no entry for {missing}"
    assert set(SIGNAL_METRICS) <= set(known_metrics())
    assert set(tolerances.signals) == {"position_m", "reference_m", "current_a"}
    assert tolerances.unlisted == "report" and tolerances.improvement == "pass"


@pytest.mark.parametrize(
    "text, key, words",
    [
        (
            "metrics: {overshot_pct: {abs: 0.1}}",
            "metrics.overshot_pct",
            "is not a metric of metrics.json (did you mean 'overshoot_pct'?)",
        ),
        ("metrics: {overshoot_pct: {abs: -1}}", "metrics.overshoot_pct.abs", "must be >= 0, got -1"),
        ("metrics: {overshoot_pct: {abs: .inf}}", "metrics.overshoot_pct.abs", "must be finite, got inf"),
        (
            "metrics: {overshoot_pct: {abs: true}}",
            "metrics.overshoot_pct.abs",
            "must be a number, got bool True",
        ),
        (
            "metrics: {overshoot_pct: {rel: 0.1, worse: up}}",
            "metrics.overshoot_pct.worse",
            "higher|lower|either|magnitude",
        ),
        ("metrics: {overshoot_pct: {worse: higher}}", "metrics.overshoot_pct", "neither abs nor rel"),
        (
            "metrics: {overshoot_pct: {abs: 1, bound: 2}}",
            "metrics.overshoot_pct.bound",
            "is not a tolerance key",
        ),
        ("metrics: {overshoot_pct: 0.05}", "metrics.overshoot_pct", "must be a mapping"),
        ("metric: {}", "metric", "did you mean 'metrics'"),
        ("version: 2", "version", "must be 1"),
        ("unlisted: fail", "unlisted", "report|exact"),
        ("extends: mine", "extends", "must be one of default"),
        ("signals: {position: {abs: 1.0e-6}}", "signals.position", "did you mean 'position_m'"),
        ("signals: {position_m: {}}", "signals.position_m", "has no abs"),
    ],
)
def test_a_bad_tolerances_file_is_refused_naming_the_key(tmp_path, text, key, words):
    path = tmp_path / "tol.yaml"
    path.write_text(text + "\n")
    with pytest.raises(ToleranceError) as info:
        load_tolerances(path)
    assert info.value.parameter.startswith(f"{path}:")
    assert key in str(info.value) and words in str(info.value)


def test_unreadable_and_non_yaml_files_are_refused_naming_the_file(tmp_path):
    with pytest.raises(ToleranceError, match="cannot read the tolerances file"):
        load_tolerances(tmp_path / "none.yaml")
    (tmp_path / "bad.yaml").write_text("metrics: [\n")
    with pytest.raises(ToleranceError, match="bad.yaml: is not valid YAML"):
        load_tolerances(tmp_path / "bad.yaml")


def test_extends_default_overrides_some_entries_and_keeps_the_rest(tmp_path):
    path = tmp_path / "tol.yaml"
    path.write_text(
        "extends: default\nimprovement: fail\nmetrics:\n"
        "  settling_time_s: {abs: 1.0e-2, worse: higher}\n  iae: ignore\n"
    )
    mine, shipped = load_tolerances(path), load_tolerances()
    assert mine.metrics["settling_time_s"] == Tolerance(abs=0.01, worse="higher")
    assert mine.metrics["iae"].ignore and not shipped.metrics["iae"].ignore
    assert mine.metrics["overshoot_pct"] == shipped.metrics["overshoot_pct"]
    assert mine.improvement == "fail" and mine.signals == shipped.signals
    assert mine.source == str(path)


def test_a_metric_seen_in_the_runs_may_be_named_though_the_report_does_not_list_it():
    document = {"metrics": {"jerk_peak_m_s3": {"abs": 1e-7, "worse": "higher"}}}
    with pytest.raises(ToleranceError, match="jerk_peak_m_s3: is not a metric"):
        parse_tolerances(document, "tol.yaml")
    assert parse_tolerances(document, "tol.yaml", known=["jerk_peak_m_s3"]).metrics


# -- the verdict per metric ---------------------------------------------------------------


@pytest.mark.parametrize(
    "worse, baseline, candidate, verdict",
    [
        ("higher", 1.0, 1.2, "ok"),
        ("higher", 1.0, 1.3, "regressed"),
        ("higher", 1.0, 0.7, "improved"),
        ("lower", 1.0, 0.7, "regressed"),
        ("lower", 1.0, 1.3, "improved"),
        ("either", 1.0, 1.3, "regressed"),
        ("either", 1.0, 0.7, "regressed"),
        ("either", 1.0, 1.2, "ok"),
        ("magnitude", -1.0, -1.3, "regressed"),
        ("magnitude", -1.0, 1.3, "regressed"),
        ("magnitude", -1.0, 0.7, "improved"),
        ("magnitude", 1.0, -1.2, "ok"),
    ],
)
def test_the_direction_decides_what_is_worse(worse, baseline, candidate, verdict):
    # bound 0.05 + 20 % of |baseline| = 0.25
    tol = _tolerances({"iae": Tolerance(abs=0.05, rel=0.2, worse=worse)})
    (row,) = compare_metrics({"iae": baseline}, {"iae": candidate}, tol)
    assert row.verdict == verdict and row.failed == (verdict == "regressed")
    assert row.bound == pytest.approx(0.25) and row.difference == pytest.approx(candidate - baseline)


def test_improvement_fail_fails_an_improvement_and_a_new_value():
    tol = _tolerances(
        {"iae": Tolerance(abs=0.1, worse="higher"), "settling_time_s": Tolerance(abs=0.1, worse="higher")},
        improvement="fail",
    )
    rows = {
        r.name: r
        for r in compare_metrics(
            {"iae": 1.0, "settling_time_s": None}, {"iae": 0.5, "settling_time_s": 0.3}, tol
        )
    }
    assert rows["iae"].verdict == "improved" and rows["iae"].failed
    assert rows["settling_time_s"].verdict == "new" and rows["settling_time_s"].failed


def test_a_value_lost_or_a_missing_entry_is_a_regression_and_a_newer_metric_is_not():
    tol = _tolerances({name: Tolerance(abs=1.0) for name in ("iae", "rise_time_s", "overshoot_pct")})
    base = {"iae": 1.0, "rise_time_s": 0.1, "stick_slip_events": None}
    cand = {
        "iae": None,
        "overshoot_pct": 3.0,
        "stick_slip_events": None,
        "notes": ["tracking metrics: too short"],
    }
    rows = {r.name: r for r in compare_metrics(base, cand, tol)}
    assert rows["iae"].verdict == "regressed" and "too short" in rows["iae"].reason
    assert rows["rise_time_s"].verdict == "regressed" and "no such entry" in rows["rise_time_s"].reason
    assert rows["overshoot_pct"].verdict == "new" and not rows["overshoot_pct"].failed
    assert "stick_slip_events" not in rows  # no value on either side: does not apply


def test_a_metric_with_no_tolerance_is_shown_unless_unlisted_exact_holds_it_to_equality():
    base, cand = {"iae": 1.0, "hunting": True}, {"iae": 1.0 + 1e-12, "hunting": False}
    rows = compare_metrics(base, cand, _tolerances({}))
    assert [(r.name, r.verdict, r.failed) for r in rows] == [
        ("iae", "unchecked", False),
        ("hunting", "unchecked", False),
    ]
    exact = {r.name: r for r in compare_metrics(base, cand, _tolerances({}, unlisted="exact"))}
    assert exact["iae"].failed and exact["hunting"].failed
    assert exact["hunting"].difference == -1.0  # booleans count as 0 and 1


def test_a_named_state_is_compared_for_equality_and_other_strings_are_no_metrics():
    tol = _tolerances({"positioning_state": Tolerance(abs=0.0)})
    base = {"positioning_state": "settled", "label": "Case 2", "reference_kind": "step"}
    (same,) = compare_metrics(base, dict(base), tol)
    assert same.verdict == "ok" and not same.failed
    (changed,) = compare_metrics(base, {**base, "positioning_state": "hunting", "label": "x"}, tol)
    assert changed.failed and changed.reason == "changed from 'settled' to 'hunting'"
    (shown,) = compare_metrics(base, {**base, "positioning_state": "stuck"}, _tolerances({}))
    assert shown.verdict == "unchecked" and not shown.failed
    (lost,) = compare_metrics(base, {"positioning_state": None}, tol)
    assert lost.verdict == "regressed"


def test_ignored_metrics_are_not_judged():
    (row,) = compare_metrics({"iae": 1.0}, {"iae": 9.0}, _tolerances({"iae": Tolerance(ignore=True)}))
    assert row.verdict == "ignored" and not row.failed


def test_only_scalar_entries_are_metrics():
    values = metric_values(
        {
            "label": "Case 2",
            "iae": 1.0,
            "n_samples": 3,
            "options": {"a": 1},
            "notes": [],
            "settling_time_s": None,
            "flag": True,
            "x": float("nan"),
            "y": np.float64(2.5),
        }
    )
    assert values == {"iae": 1.0, "n_samples": 3, "settling_time_s": None, "flag": True, "x": None, "y": 2.5}


# -- signals ------------------------------------------------------------------------------


def test_signals_aligned_by_stamp_compare_samples_of_the_same_stamp():
    t = np.arange(1000) * 1e-4
    y = np.sin(t)
    band = SignalBand(abs=1e-6)
    same = compare_signal("position_m", (t, y), (t[5:], y[5:]), band)
    assert same.alignment == "stamp" and same.samples == 995 and same.max_abs_difference == 0.0
    bumped = y.copy()
    bumped[400] += 2e-6
    worse = compare_signal("position_m", (t, y), (t, bumped), band)
    assert worse.failed and worse.outside == 1 and worse.at_s == pytest.approx(0.04)


def test_signals_on_other_stamps_are_interpolated_or_aligned_on_the_motion_start():
    t = np.linspace(0.0, 1.0, 1001)
    shifted = t + 3.3e-4  # another run's stamps, overlapping
    interp = compare_signal("position_m", (t, 2 * t), (shifted, 2 * shifted), SignalBand(1e-9))
    assert interp.alignment == "interpolated" and not interp.failed
    later = t + 100.0  # a real-time run at another time of day: no overlap
    aligned = compare_signal(
        "position_m",
        (t, np.maximum(t - 0.1, 0)),
        (later, np.maximum(later - 100.2, 0)),
        SignalBand(1e-9),
        motion_start_s=(0.1, 100.2),
    )
    assert aligned.alignment == "motion start" and aligned.max_abs_difference < 1e-12
    none = compare_signal("position_m", (t, t), (later, later), SignalBand(1e-9))
    assert none.failed and "do not overlap" in none.reason


# -- paths, runs, the CLI ------------------------------------------------------------------


def test_a_path_names_one_run_or_a_directory_of_runs(golden_metrics, tmp_path):
    assert find_runs(GOLDEN / "case2_step") == find_runs(GOLDEN / "case2_step" / "bag")
    many, runs = find_runs(GOLDEN)
    assert many and [r.name for r in runs] == ["case1_ramp", "case2_step"]
    assert all(r.bag is not None for r in runs)
    many, runs = find_runs(golden_metrics)
    assert many and all(r.metrics_file is not None and r.bag is None for r in runs)
    with pytest.raises(RegressError, match="does not exist"):
        find_runs(tmp_path / "nothing")
    with pytest.raises(RegressError, match="no run in"):
        find_runs(tmp_path)


def test_a_run_against_itself_passes_and_the_junit_file_parses(tmp_path, capsys):
    junit = tmp_path / "regress.xml"
    code = regress_main([str(GOLDEN / "case2_step"), str(GOLDEN / "case2_step"), "--junit", str(junit)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "hls regress: passed" in out and "settling_time_s" in out
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites" and root.get("failures") == "0" and root.get("errors") == "0"
    (suite,) = root.findall("testsuite")
    names = [case.get("name") for case in suite.findall("testcase")]
    assert "settling_time_s" in names and "overshoot_pct" in names
    assert int(suite.get("tests")) == len(names) > 15


def _regressed_copy(source: Path, target: Path, **changes) -> Path:
    target.mkdir(parents=True)
    values = json.loads((source / "metrics.json").read_text())
    values.update(changes)
    (target / "metrics.json").write_text(json.dumps(values))
    return target


def test_a_metric_past_its_tolerance_fails_naming_the_metric(golden_metrics, tmp_path, capsys):
    base = golden_metrics / "case2_step"
    step = json.loads((base / "metrics.json").read_text())
    cand = _regressed_copy(
        base, tmp_path / "cand" / "case2_step", settling_time_s=step["settling_time_s"] + 0.01
    )
    shutil.copytree(golden_metrics / "case1_ramp", tmp_path / "cand" / "case1_ramp")
    junit = tmp_path / "out" / "regress.xml"
    code = regress_main(
        [
            str(golden_metrics),
            str(tmp_path / "cand"),
            "--junit",
            str(junit),
            "--transient-s",
            "0.1",
            "--failures-only",
        ]
    )
    out = capsys.readouterr().out
    assert code == 1
    assert "FAILED, 1 regression(s) in 2 run(s)" in out
    assert "case2_step: settling_time_s: higher by 0.01 >" in out
    assert "overshoot_pct" not in out  # --failures-only: the rows that are ok are left out
    root = ET.parse(junit).getroot()
    failures = [
        (suite.get("name"), case.get("name"))
        for suite in root.findall("testsuite")
        for case in suite.findall("testcase")
        if case.find("failure") is not None
    ]
    assert failures == [("case2_step", "settling_time_s")] and root.get("failures") == "1"
    assert cand.is_dir()


def test_runs_missing_on_one_side_or_of_another_kind_are_failures(golden_metrics, tmp_path):
    only_step = tmp_path / "cand"
    shutil.copytree(golden_metrics / "case2_step", only_step / "case2_step")
    result = compare(golden_metrics, only_step, options=OPTIONS)
    assert not result.passed
    assert result.failures == [
        f"case1_ramp: in the baseline ({golden_metrics / 'case1_ramp'}) but not in the candidate"
    ]
    kinds = compare(golden_metrics / "case2_step", golden_metrics / "case1_ramp", options=OPTIONS)
    assert not kinds.passed and "reference is a step, the candidate's a ramp" in kinds.failures[0]


def test_metrics_of_other_options_are_not_compared(golden_metrics):
    with pytest.raises(RegressError, match=r"other metric options \(transient_s\)"):
        compare(golden_metrics / "case1_ramp", golden_metrics / "case1_ramp")  # default 1.0 s


def test_bad_inputs_exit_2_naming_the_path_or_the_key(tmp_path, capsys):
    assert regress_main([str(tmp_path / "none"), str(GOLDEN)]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "tol.yaml").write_text("metrics: {overshot_pct: {abs: 1}}\n")
    assert (
        regress_main(
            [
                str(GOLDEN / "case2_step"),
                str(GOLDEN / "case2_step"),
                "--tolerances",
                str(tmp_path / "tol.yaml"),
            ]
        )
        == 2
    )
    assert "tol.yaml:metrics.overshot_pct: is not a metric" in capsys.readouterr().err
    assert regress_main(["--default-tolerances"]) == 0
    assert "overshoot_pct:" in capsys.readouterr().out


def test_a_baseline_written_from_a_run_compares_with_its_signals(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(GOLDEN / "case2_step", run)
    baseline = write_baseline(run, tmp_path / "baselines" / "case2_step")
    assert sorted(p.name for p in baseline.iterdir()) == ["bag", "metrics.json", "run.json"]
    assert json.loads((baseline / "metrics.json").read_text())["settling_time_s"] == 0.047
    result = compare(baseline, run, signals=True)
    assert result.passed, result.table()
    assert {s.name: s.alignment for s in result.runs[0].signals} == {
        "position_m": "stamp",
        "reference_m": "stamp",
        "current_a": "stamp",
    }
    write_baseline(run, baseline)  # again: replaced whole, nothing left of the old one
    assert sorted(p.name for p in baseline.parent.iterdir()) == ["case2_step"]
    with pytest.raises(RegressError, match="not one run with a bag"):
        write_baseline(GOLDEN, tmp_path / "b2")
