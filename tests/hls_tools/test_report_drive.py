"""``hls report`` on a bag of a loop in one process with its drive (``loop_samples`` only).

The periods come from the controller's own :class:`~hls_controller.realtime_loop.RealtimeLoop`
with the simulated drive, the paper's Case 2 gains and a 0.1 mm step, run on a stepped clock
(no waiting, none missed); they are published as the node publishes them
(``hls_interfaces/LoopSamples``, 1000 periods a message, rclpy's serialisation) into a bag.
The report's metrics must equal those of the offline loop (:mod:`hls_tools.closed_loop`)
given the same references: the drive loop and the offline loop run the same kernels, so the
only thing under test is how the report reads the bag.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest

from hls_tools.bag import BagWriter

TOPIC = "/ballscrew/loop_samples"
RUN_S, STEP_AT_S, STEP_M = 1.5, 0.05, 1.0e-4
PERIODS_PER_MESSAGE = 1000


class SteppedClock:
    """A monotonic clock [ns] that advances 2 us per reading and by each sleep exactly."""

    def __init__(self) -> None:
        self.now_ns = 1_000_000_000

    def read(self) -> int:
        self.now_ns += 2_000
        return self.now_ns

    def sleep(self, seconds: float) -> None:
        self.now_ns += int(seconds * 1e9)


@pytest.fixture(scope="module")
def drive_run():
    """``(gains, plant parameters, the loop's columns)`` of the step."""
    from ballscrew_sim.drive import simulated_drive
    from hls_controller.gains import ControllerGains
    from hls_controller.realtime_loop import LoopSamples, RealtimeLoop
    from hls_controller.runtime import ControllerRuntime
    from hls_design.design import design_from_params

    gains = ControllerGains.from_design(design_from_params({"weight.preset": "case2"}), revision=1)
    period_s = gains.sample_time_s
    drive = simulated_drive(control_period_s=period_s)
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=period_s)
    runtime.set_gains(gains)
    n, first = int(round(RUN_S / period_s)), int(round(STEP_AT_S / period_s))
    samples = LoopSamples(n)
    clock = SteppedClock()
    loop = RealtimeLoop(drive, runtime, samples, threading.Lock(), clock_ns=clock.read, sleep_s=clock.sleep)
    stop = threading.Event()
    loop.run(stop, max_periods=first)
    runtime.set_reference(runtime.reference_m + STEP_M)
    loop.run(stop, max_periods=n - first, first_period=loop.next_period)
    assert loop.timing.missed_periods == 0
    return gains, drive.plant.params, samples.take()


def _drive_bag(path: Path, columns, period_s: float) -> Path:
    from rclpy.serialization import serialize_message

    from hls_interfaces.msg import LoopSamples

    with BagWriter(path) as writer:
        connection = writer.add_topic(TOPIC, "hls_interfaces/msg/LoopSamples")
        for start in range(0, columns["period"].size, PERIODS_PER_MESSAGE):
            msg = LoopSamples(period_s=period_s, joint_name="ballscrew", missed_periods=0)
            msg.header.stamp.sec = 1_700_000_000  # the node's clock: wall time
            for name, values in columns.items():
                setattr(msg, name, values[start : start + PERIODS_PER_MESSAGE].tolist())
            writer.write(connection, 1_700_000_000 * 10**9 + start * 100_000, serialize_message(msg))
    return path


def test_a_drive_bag_gives_the_metrics_of_the_offline_loop_on_the_same_references(tmp_path, drive_run):
    from hls_tools import report
    from hls_tools.closed_loop import simulate_closed_loop

    gains, plant, columns = drive_run
    bag = _drive_bag(tmp_path / "drive_step" / "bag", columns, gains.sample_time_s)
    analysis = report.analyse_bag(bag)
    run, values = analysis.run, analysis.values

    # Read from loop_samples: the true state of the simulated drive, every period.
    assert run.kind == "step"
    assert run.sources["position"] == f"{TOPIC} true_position_m"
    assert values["n_controller_updates"] == values["loop_periods_due"] == columns["period"].size
    assert values["loop_missed_periods"] == 0
    np.testing.assert_array_equal(run.time_s, columns["period"] * gains.sample_time_s)

    offline = simulate_closed_loop(gains, plant, columns["reference_m"])
    np.testing.assert_allclose(offline["true_position_m"], columns["true_position_m"], rtol=0, atol=1e-12)
    reference_run = report.RunSignals(
        label=run.label,
        name=run.name,
        bag=run.bag,
        kind="step",
        time_s=offline["t_s"],
        position_m=offline["true_position_m"],
        velocity_m_s=offline["true_velocity_m_s"],
        reference_m=offline["reference_m"],
        current_time_s=offline["t_s"],
        current_a=offline["command_a"],
        encoder_position_m=offline["position_m"],
    )
    expected = report.signal_metrics(reference_run)
    for key in ("step", "current", "hold_current_p2p_a"):
        assert json.dumps(values[key], sort_keys=True) == json.dumps(
            report.evaluation._finite_or_none(expected[key]), sort_keys=True
        ), key
    # And the table got there: Case 2 settles into the 2 % band and ends within 1 um.
    step = values["step"]
    assert step["step_size_m"] == pytest.approx(STEP_M) and step["step_start_s"] == STEP_AT_S
    assert 0.0 < step["settling_time_s"] < RUN_S - STEP_AT_S, step
    assert abs(step["steady_state_error_m"]) < 1e-6, step


def test_hls_report_writes_the_drive_runs_figures_and_metrics(tmp_path, drive_run):
    from hls_tools import report

    gains, _, columns = drive_run
    bag = _drive_bag(tmp_path / "drive_step" / "bag", columns, gains.sample_time_s)
    out = tmp_path / "report"
    assert report.main([str(bag.parent), "--out", str(out), "--jobs", "1"]) == 0
    metrics = json.loads((out / "drive_step" / "metrics.json").read_text())
    assert metrics["sources"]["current"] == f"{TOPIC} command_a"
    assert metrics["n_samples"] == columns["period"].size
    assert (out / "step_position.png").stat().st_size > 10_000
    text = (out / "report.md").read_text()
    periods = columns["period"].size
    assert f"| loop periods due | {periods} |" in text and "| loop periods missed | 0 |" in text
    assert f"| simulation steps | {periods} |" in text
