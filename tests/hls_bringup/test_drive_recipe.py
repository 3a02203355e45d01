"""The 10 kHz recipe of docs/ros2.md (config/drive_10khz.yaml): the design node, the controller
with its drive in the same process (``drive.plugin: simulated``) and the reference node, each
a process with ``--params-file drive_10khz.yaml``, run the paper's Case 2 loop in real time.

Checked: every period run reaches ``loop_samples`` in order (the ones not run are those the
node reports missed), the reference node's step is followed, the nodes stop at SIGINT
with exit 0 and no error, and the recorder's bag of the run gives ``hls report`` the step. How many periods are missed and how late the commands are is a
figure of ``python -m bench drive``, next to the same loop without ROS: it measures the host.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from hls_common.ament import package_config

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial]

RUN_S = 5.0
# The recipe steps at 0.5 s; here at 4 s, after the latest a reader may join (JOIN_S).
STEP_AT_S, STEP_M, START_M = 4.0, 1.0e-4, 0.05
#: A reader started before the nodes may still match the controller's loop_samples this late
#: into the loop [s]: the loop does not wait for readers, and a discovery announcement lost
#: costs Fast DDS's announcement period (3 s). Seen: the probe at 0.51 s in a fresh-clone
#: run, the recorder after 1.5 s in a local one.
JOIN_S = 3.5
PERIOD_S = 1.0e-4


def test_the_drive_recipe_runs_the_10khz_loop_and_records_every_period(
    node_processes, rclpy_context, tmp_path
):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from hls_common.qos import DATA_QOS
    from hls_interfaces.msg import LoopSamples

    recipe = str(package_config("hls_bringup", "drive_10khz.yaml"))
    probe = Node("drive_recipe_probe", namespace="/ballscrew", context=rclpy_context)
    messages = []
    probe.create_subscription(LoopSamples, "loop_samples", messages.append, DATA_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)

    def spin_until(predicate, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not predicate():
            executor.spin_once(timeout_sec=0.02)
            for proc in node_processes.procs:
                assert proc.poll() is None, node_processes.log_text(proc)
        return predicate()

    args = ["--ros-args", "--params-file", recipe]
    bag = tmp_path / "bag"
    try:
        node_processes.start("recorder", ["--ros-args", "-p", f"bag_path:={bag}"])
        for executable in ("design_node", "reference_node", "controller_node"):
            extra = ["-p", f"start_time_s:={STEP_AT_S}"] if executable == "reference_node" else []
            node_processes.start(executable, args + extra)
        assert spin_until(lambda: messages, 60.0), "no loop_samples within 60 s"
        assert spin_until(lambda: messages[-1].period[-1] * PERIOD_S >= RUN_S, 30.0)
    finally:
        executor.shutdown()
        probe.destroy_node()
    for proc in reversed(node_processes.procs):
        assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
        log = node_processes.log_text(proc)
        assert "[FATAL]" not in log and "Traceback" not in log and "[ERROR]" not in log, log

    period = np.concatenate([np.frombuffer(m.period, np.uint64) for m in messages]).astype(np.int64)
    # From its first message on the probe has every period that ran: the ones missing are
    # at most the loop's missed ones. It joined within JOIN_S of the loop's start (it was
    # created before the nodes; matching it is discovery's time, which the loop does not wait
    # for: a fresh-clone run's probe got period 5133 first).
    assert period[0] * PERIOD_S <= JOIN_S, f"the probe joined at {period[0] * PERIOD_S} s"
    assert np.all(np.diff(period) >= 1)
    due = int(period[-1] - period[0] + 1)
    assert messages[-1].missed_periods >= due - period.size
    column = {
        name: np.concatenate([np.frombuffer(getattr(m, name), np.float64) for m in messages])
        for name in ("reference_m", "true_position_m")
    }
    t = period * PERIOD_S
    before, after = t < STEP_AT_S - 0.01, t > STEP_AT_S + 0.5
    assert np.allclose(column["reference_m"][before], START_M)
    assert np.all(column["reference_m"][after] == START_M + STEP_M)
    assert abs(column["true_position_m"][-1] - (START_M + STEP_M)) < 10e-6
    # The recorder's bag of the run is a report's input like a lockstep run's: read from
    # loop_samples, labelled with the design it ran on.
    from hls_tools import report

    analysis = report.analyse_bag(bag)
    assert analysis.run.time_s[0] <= JOIN_S, f"the recorder joined at {analysis.run.time_s[0]} s"
    assert analysis.run.kind == "step" and analysis.run.label.startswith("Case 2")
    assert analysis.values["step"]["step_size_m"] == pytest.approx(STEP_M)
    assert analysis.values["step"]["step_start_s"] == pytest.approx(STEP_AT_S, abs=1e-3)
    values = analysis.values  # the bag too: every period from its first message on
    assert values["loop_periods_due"] - values["n_controller_updates"] <= values["loop_missed_periods"]
    print(
        f"\ndrive recipe: {period.size} of {due} periods run "
        f"({100 * (1 - period.size / due):.3f} % skipped), "
        f"{messages[-1].missed_periods} missed (skipped or late)"
    )
