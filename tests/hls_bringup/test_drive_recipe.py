"""The README's 10 kHz recipe (config/drive_10khz.yaml): the design node, the controller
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

RUN_S = 2.5
STEP_AT_S, STEP_M, START_M = 0.5, 1.0e-4, 0.05


def test_the_drive_recipe_runs_the_10khz_loop_and_records_every_period(node_processes,
                                                                       rclpy_context, tmp_path):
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
            node_processes.start(executable, args)
        assert spin_until(lambda: messages, 60.0), "no loop_samples within 60 s"
        assert spin_until(lambda: messages[-1].period[-1] * 1e-4 >= RUN_S, 30.0)
    finally:
        executor.shutdown()
        probe.destroy_node()
    for proc in reversed(node_processes.procs):
        assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
        log = node_processes.log_text(proc)
        assert "[FATAL]" not in log and "Traceback" not in log and "[ERROR]" not in log, log

    period = np.concatenate([np.frombuffer(m.period, np.uint64) for m in messages]).astype(np.int64)
    # The probe joined before the loop ran (the nodes start after it), so it has the first
    # message: the periods before its first one are missed ones (a loaded machine's loop
    # may skip period 0 itself, seen in a fresh-clone run), not messages the probe lost.
    assert period[0] <= messages[0].missed_periods and np.all(np.diff(period) >= 1)
    due = int(period[-1] + 1)
    assert messages[-1].missed_periods >= due - period.size
    column = {name: np.concatenate([np.frombuffer(getattr(m, name), np.float64) for m in messages])
              for name in ("reference_m", "true_position_m")}
    t = period * 1e-4
    before, after = t < STEP_AT_S - 0.01, t > STEP_AT_S + 0.5
    assert np.allclose(column["reference_m"][before], START_M)
    assert np.all(column["reference_m"][after] == START_M + STEP_M)
    assert abs(column["true_position_m"][-1] - (START_M + STEP_M)) < 10e-6
    # The recorder's bag of the run is a report's input like a lockstep run's: read from
    # loop_samples, labelled with the design it ran on.
    from hls_tools import report

    analysis = report.analyse_bag(bag)
    assert analysis.run.kind == "step" and analysis.run.label.startswith("Case 2")
    assert analysis.values["step"]["step_size_m"] == pytest.approx(STEP_M)
    assert analysis.values["step"]["step_start_s"] == pytest.approx(STEP_AT_S, abs=1e-3)
    assert analysis.values["n_controller_updates"] >= period.size - 1000  # less the first message, if missed
    print(f"\ndrive recipe: {period.size} of {due} periods run "
          f"({100 * (1 - period.size / due):.3f} % skipped), "
          f"{messages[-1].missed_periods} missed (skipped or late)")
