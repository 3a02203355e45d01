"""``hls report`` on small synthetic bags written with rosbags in the test."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from hls_tools import report
from hls_tools.report import ReportOptions

from .synthetic import ramp_with_stops, second_order_step, write_run_bag

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    zeta1, zeta2 = 0.3, 0.95
    step1 = second_order_step(zeta1, 250.0, 1e-3, 0.01, 1e-4, 0.3)
    step2 = second_order_step(zeta2, 250.0, 1e-3, 0.01, 1e-4, 0.3)
    stops = {0.3: 0.01, 0.6: 0.02, 0.9: 0.005}
    ramp1 = ramp_with_stops(1e-4, 0.01, 1e-4, 1.2, stops, lag_m=1e-6)
    ramp2 = ramp_with_stops(1e-4, 0.01, 1e-4, 1.2, {}, lag_m=2e-7)
    pid = second_order_step(0.6, 250.0, 1e-3, 0.01, 1e-4, 0.3)
    return {
        "root": root,
        "zeta": (zeta1, zeta2),
        "stops": stops,
        "ramp_speed_m_s": 1e-4,
        "case1_step": write_run_bag(root / "case1_step" / "bag", step1, preset="case1"),
        "case2_step": write_run_bag(root / "case2_step" / "bag", step2, preset="case2"),
        "case1_ramp": write_run_bag(root / "case1_ramp" / "bag", ramp1, preset="case1"),
        "case2_ramp": write_run_bag(
            root / "case2_ramp" / "bag", ramp2, preset="case2", with_controller_state=False
        ),
        # PID: the design node serves Case 2, but the controller ran on its own gains.
        "pid_step": write_run_bag(root / "pid_step" / "bag", pid, preset="case2", design_revision=0),
    }


@pytest.fixture(scope="module")
def generated(bags):
    out = bags["root"] / "report"
    names = ["case1_step", "case2_step", "case1_ramp", "case2_ramp", "pid_step"]
    code = report.main([*(str(bags[n]) for n in names), "--out", str(out), "--transient-s", "0.05"])
    assert code == 0
    return out, {n: json.loads((out / n / "metrics.json").read_text()) for n in names}


@pytest.mark.slow
def test_metrics_json_per_bag_with_the_required_keys(generated, bags):
    _out, runs = generated
    required = {
        "overshoot_pct",
        "settling_time_s",
        "steady_state_error_m",
        "iae",
        "peak_current_a",
        "stick_slip_events",
        "tracking_error_p2p_m",
        "dominant_frequency_rad_s",
        "residual_error_counts",
        "time_within_tolerance_s",
        "breakaway_peak_current_a",
        "n_sim_steps",
    }
    for values in runs.values():
        assert required <= set(values)
    zeta1, zeta2 = bags["zeta"]
    for name, zeta in (("case1_step", zeta1), ("case2_step", zeta2)):
        expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
        assert runs[name]["reference_kind"] == "step"
        assert runs[name]["overshoot_pct"] == pytest.approx(expected, rel=2e-2)
        assert runs[name]["stick_slip_events"] is None  # a ramp metric
        assert runs[name]["n_sim_steps"] == 3001
        assert runs[name]["peak_current_a"] == pytest.approx(0.5, rel=1e-3)
        assert runs[name]["bag_metadata"]["storage_id"] == "mcap"
        assert runs[name]["bag_metadata"]["version"] == 9
    assert runs["case1_step"]["settling_time_s"] > runs["case2_step"]["settling_time_s"]
    # The hold: the second half of the record after the step at 10 ms (0.155 s to 0.3 s).
    step1 = second_order_step(zeta1, 250.0, 1e-3, 0.01, 1e-4, 0.3)
    half = step1.time_s >= 0.01 + 0.5 * (0.3 - 0.01) - 1e-9
    assert runs["case1_step"]["hold_current_p2p_a"] == pytest.approx(
        np.ptp(step1.current_a[half]), rel=1e-2
    )  # one boundary sample either way
    assert runs["case1_step"]["hold"]["start_s"] == pytest.approx(0.155, abs=1e-4)
    assert runs["case1_ramp"]["hold_current_p2p_a"] is None  # the ramp moves to the end
    ramp1, ramp2 = runs["case1_ramp"], runs["case2_ramp"]
    assert ramp1["reference_kind"] == ramp2["reference_kind"] == "ramp"
    # A stop counts when the reference outruns the table by >= min_lag_m (1 um) meanwhile.
    speed = bags["ramp_speed_m_s"]
    counted = sorted(s for s, dwell in bags["stops"].items() if dwell * speed >= ReportOptions().min_lag_m)
    assert 0 < len(counted) < len(bags["stops"])  # the data has stops on both sides of it
    assert ramp1["stick_slip_events"] == len(counted)
    assert [round(e["stop_s"], 4) for e in ramp1["stick_slip"]] == counted
    assert ramp2["stick_slip_events"] == 0
    assert ramp1["overshoot_pct"] is None
    # Lag of 1 µm plus the catch-up of each stop (dwell x speed).
    assert ramp1["tracking_error_p2p_m"] == pytest.approx(max(bags["stops"].values()) * 1e-4, rel=2e-2)
    assert ramp1["residual_error_counts"] == 10 and ramp2["residual_error_counts"] == 2
    assert ramp2["sources"]["reference"].startswith("/ballscrew/reference")
    assert ramp2["sources"]["current"].startswith("/ballscrew/current_command")
    assert ramp1["dominant_frequency_rad_s"] is not None and ramp1["dominant_frequency_rad_s"] > 0


@pytest.mark.slow
def test_labels_come_from_the_design_preset_or_the_run_name(generated):
    _out, runs = generated
    assert runs["case1_step"]["label"] == "Case 1"
    assert runs["case2_step"]["label"] == "Case 2"
    assert runs["pid_step"]["label"] == "pid_step"


@pytest.mark.slow
def test_figures_and_report_md(generated):
    out, _runs = generated
    text = (out / "report.md").read_text()
    for kind in ("step", "ramp"):
        for what in ("position", "current"):
            png = out / f"{kind}_{what}.png"
            assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    assert (out / "ramp_velocity.png").exists()
    for link in re.findall(r"\]\(([^)]+)\)", text):
        assert (out / link).exists(), link
    assert "| overshoot [%] |" in text and "| stick-slip events |" in text
    assert "| hold current p-p [A] |" in text
    step_section = text.split("## Step response")[1].split("## Ramp response")[0]
    assert "Case 1" in step_section and "Case 2" in step_section and "pid_step" in step_section
    assert "Current while holding (peak to peak over the hold window): Case 1 " in step_section


def test_report_errors_exit_2_with_the_reason(bags, tmp_path, capsys):
    assert report.main([str(tmp_path / "nope"), "--out", str(tmp_path / "out")]) == 2
    assert "nope" in capsys.readouterr().err
    assert report.main([str(bags["case1_step"]), "--out", str(tmp_path / "o"), "--labels", "a", "b"]) == 2
    assert "--labels" in capsys.readouterr().err


def test_report_finds_the_bag_of_a_run_directory_and_the_runs_of_a_directory(bags, tmp_path, capsys):
    run_dir = bags["case2_step"].parent
    assert report.find_bags(run_dir) == [bags["case2_step"]]
    assert report.find_bags(bags["case2_step"]) == [bags["case2_step"]]
    # A directory of runs (hls demo's runs/<timestamp>): every <run>/bag, in name order;
    # directories without a bag (report/, design/) are passed over.
    (bags["root"] / "design").mkdir(exist_ok=True)
    found = report.find_bags(bags["root"])
    names = ["case1_ramp", "case1_step", "case2_ramp", "case2_step", "pid_step"]
    assert found == [bags["root"] / n / "bag" for n in names]
    out = tmp_path / "from_run_dir"
    assert report.main([str(run_dir), "--out", str(out)]) == 0
    assert json.loads((out / "case2_step" / "metrics.json").read_text())["label"] == "Case 2"
    capsys.readouterr()
    empty = tmp_path / "empty_run"
    (empty / "bag").mkdir(parents=True)
    assert report.main([str(empty), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert str(empty) in err and "no bag" in err


def test_bad_option_names_the_metric_parameter(bags, tmp_path, capsys):
    code = report.main([str(bags["case1_step"]), "--out", str(tmp_path / "o"), "--settling-band", "-1"])
    assert code == 2
    assert "settling_band" in capsys.readouterr().err


@pytest.mark.slow
def test_same_label_twice_gets_run_names_and_encoder_fallback(tmp_path):
    from hls_tools.bag import read_bag

    run = second_order_step(0.5, 250.0, 1e-3, 0.01, 1e-4, 0.1)
    a = write_run_bag(tmp_path / "a", run, preset="case2")
    b = write_run_bag(tmp_path / "b", run, preset="case2")
    out = tmp_path / "out"
    assert report.main([str(a), str(b), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "Case 2 (a)" in text and "Case 2 (b)" in text
    assert (out / "a" / "metrics.json").exists() and (out / "b" / "metrics.json").exists()
    # Without /ballscrew/true_state the encoder position is analysed.
    data = read_bag(a)
    from dataclasses import replace

    signals = report.run_signals(replace(data, true_state=None))
    assert signals.sources["position"] == "/ballscrew/joint_states"
    values = report.run_metrics(signals, data)
    exact = report.run_metrics(report.run_signals(data), data)
    assert values["overshoot_pct"] == pytest.approx(exact["overshoot_pct"], abs=0.05)


@pytest.mark.slow
def test_a_bag_with_two_design_revisions_lists_both_with_their_times(tmp_path):
    from hls_tools.bag import read_bag

    run = second_order_step(0.5, 250.0, 1e-3, 0.01, 1e-4, 0.3)
    # Case 1 from the start; Case 2 published at 0.15 s, in force from the next update.
    bag = write_run_bag(
        tmp_path / "interactive" / "bag", run, preset="case1", later_designs=[(0.15, "case2", 2)]
    )
    revisions = report.design_revisions(read_bag(bag))
    assert [(r.revision, r.label) for r in revisions] == [(1, "Case 1"), (2, "Case 2")]
    assert revisions[0].effective_s == pytest.approx(0.0)
    assert revisions[1].published_s == pytest.approx(0.15)
    assert revisions[1].effective_s == pytest.approx(0.15)
    out = tmp_path / "out"
    assert report.main([str(bag.parent), "--out", str(out)]) == 0
    values = json.loads((out / "interactive" / "metrics.json").read_text())
    assert values["label"] == "interactive (2 designs)"  # not one case for the whole run
    assert [r["revision"] for r in values["design_revisions"]] == [1, 2]
    text = (out / "report.md").read_text()
    section = text.split("## Design revisions")[1]
    rows = [line for line in section.splitlines() if line.startswith("| [interactive]")]
    assert len(rows) == 2
    assert "| 1 | Case 1 |" in rows[0] and rows[0].rstrip().endswith("| 0.0000 | 0.0000 |")
    assert "| 2 | Case 2 |" in rows[1] and rows[1].rstrip().endswith("| 0.1500 | 0.1500 |")
    assert "Dotted verticals: a design revision taking effect" in text


@pytest.mark.slow
def test_a_pid_run_lists_the_served_design_as_not_used(generated):
    out, runs = generated
    assert runs["pid_step"]["design_revisions"][0]["effective_s"] is None
    rows = [
        line
        for line in (out / "report.md").read_text().splitlines()
        if line.startswith("| [pid_step]") and "Case 2" in line
    ]
    assert len(rows) == 1, rows
    assert "| Case 2, served but not used: the controller ran on its own gains |" in rows[0]
    assert rows[0].rstrip().endswith("| – |")
    case2 = next(
        line
        for line in (out / "report.md").read_text().splitlines()
        if line.startswith("| [case2_step]") and "Case 2" in line
    )
    assert "| Case 2 |" in case2 and "not used" not in case2


@pytest.mark.slow
def test_the_report_draws_the_design_figures_of_the_designs_in_force(tmp_path):
    run = second_order_step(0.5, 250.0, 1e-3, 0.01, 1e-4, 0.2)
    bag = write_run_bag(tmp_path / "case1_step" / "bag", run, preset="case1", with_inputs=True)
    out = tmp_path / "out"
    assert report.main([str(bag), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    designs = text.split("## Designs")[1]
    assert "### Case 1 (case1_step r1)" in designs
    for name in ("sensitivity.png", "ncf_margin.png", "nyquist.png"):
        png = out / "design" / "case_1" / name
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000
        assert f"(design/case_1/{name})" in designs


def _tree(root):
    """``{relative path: bytes}`` of every file below ``root``."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_parallel_and_pre_analysed_reports_are_the_serial_report(tmp_path):
    step = second_order_step(0.5, 250.0, 1e-3, 0.01, 1e-4, 0.2)
    ramp = ramp_with_stops(1e-4, 0.01, 1e-4, 0.6, {0.3: 0.01}, lag_m=1e-6)
    bags = [
        write_run_bag(tmp_path / "case1_step" / "bag", step, preset="case1", with_inputs=True),
        write_run_bag(tmp_path / "case2_ramp" / "bag", ramp, preset="case2"),
    ]
    serial = report.write_report(bags, tmp_path / "serial", jobs=1)
    parallel = report.write_report(bags, tmp_path / "parallel", jobs=2)
    analyses = {report.analysis_key(bag, "/ballscrew"): report.analyse_bag(bag) for bag in bags}
    given = report.write_report(bags, tmp_path / "given", jobs=1, analyses=analyses)
    expected = _tree(tmp_path / "serial")
    assert any(name.startswith("design/") and name.endswith(".png") for name in expected)
    assert sum(name.endswith(".png") for name in expected) == 3 + 2 + 3  # design, step, ramp
    for other in ("parallel", "given"):
        got = _tree(tmp_path / other)
        assert sorted(got) == sorted(expected)
        # metrics.json and report.md name the same bags; every figure has the same bytes.
        assert got == expected, other
    assert [Path(p).name for p in parallel["figures"]] == [Path(p).name for p in serial["figures"]]
    assert given["runs"] == serial["runs"]


@pytest.mark.slow
def test_design_figures_are_copied_only_from_a_design_with_the_same_inputs(tmp_path):
    step = second_order_step(0.5, 250.0, 1e-3, 0.01, 1e-4, 0.2)
    bag = write_run_bag(tmp_path / "case1_step" / "bag", step, preset="case1", with_inputs=True)
    names = [name for name, _ in report.DESIGN_FIGURES]
    plots = tmp_path / "design"
    for stem, inputs in (("same", {"weight.preset": "case1"}), ("other", {"weight.preset": "case2"})):
        (plots / stem).mkdir(parents=True)
        (plots / f"{stem}.json").write_text(json.dumps({"inputs": inputs}))
        for name in names:
            (plots / stem / name).write_bytes(f"{stem} {name}".encode())
    report.write_report([bag], tmp_path / "copied", design_plots=plots)
    for name in names:
        assert (tmp_path / "copied" / "design" / "case_1" / name).read_bytes() == f"same {name}".encode()
    # Without a design of the same inputs (nor with a figure missing) they are drawn.
    (plots / "same" / names[-1]).unlink()
    report.write_report([bag], tmp_path / "drawn", design_plots=plots)
    for name in names:
        assert (tmp_path / "drawn" / "design" / "case_1" / name).read_bytes()[:8] == PNG_MAGIC


def test_read_bag_reads_only_the_series_asked_for(bags):
    from hls_tools.bag import read_bag

    full = read_bag(bags["case1_step"])
    some = read_bag(bags["case1_step"], series=("true_state", "controller_state"))
    assert some.clock is None and some.current_command is None and some.joint_states is None
    assert full.clock is not None and full.current_command is not None
    np.testing.assert_array_equal(some.true_state.position_m, full.true_state.position_m)
    np.testing.assert_array_equal(some.controller_state["command_a"], full.controller_state["command_a"])
    assert some.design == full.design
    with pytest.raises(ValueError, match="clocks"):
        read_bag(bags["case1_step"], series=("clocks",))


def test_the_report_skips_the_topics_a_typed_controller_state_holds(bags):
    from dataclasses import replace

    from hls_tools.bag import read_bag_metadata

    legacy = read_bag_metadata(bags["case1_step"])  # Float64MultiArray controller state
    assert {"current_command", "reference"} <= set(report.document._report_series(legacy))
    types = dict(
        legacy.message_types, **{"/ballscrew/controller_state": "hls_interfaces/msg/ControllerState"}
    )
    typed = replace(legacy, message_types=types)
    assert set(report.document._report_series(typed)) == {"joint_states", "true_state", "controller_state"}
    empty = replace(typed, message_counts=dict(typed.message_counts, **{"/ballscrew/controller_state": 0}))
    assert "current_command" in report.document._report_series(empty)


def _collect_garbage(job: int) -> int:
    """A worker's job: run the collector (as drawing a figure does, sooner or later)."""
    import gc

    gc.collect()
    return job


@pytest.mark.ros
def test_forked_report_workers_do_not_finalise_the_callers_rclpy_objects(rclpy_context):
    """A caller that used ROS before the report (a test, a notebook) may leave an rclpy node
    for the collector; finalised in a forked worker, against DDS threads that the fork did
    not copy, it crashed the worker (BrokenProcessPool in a full-suite run)."""
    import gc

    from rclpy.node import Node

    for index in range(3):
        node = Node(f"left_for_the_collector_{index}", context=rclpy_context)
        node.cycle = node  # only the collector can free it
    del node
    assert report.pool.map_jobs([(_collect_garbage, job) for job in range(4)], 2) == [0, 1, 2, 3]
    assert gc.get_freeze_count() == 0  # the caller's collector works as before
    gc.freeze()  # a caller that froze its start-up heap (hls_common.realtime) keeps it frozen
    try:
        frozen = gc.get_freeze_count()
        assert report.pool.map_jobs([(_collect_garbage, job) for job in range(2)], 2) == [0, 1]
        assert gc.get_freeze_count() >= frozen
    finally:
        gc.unfreeze()
