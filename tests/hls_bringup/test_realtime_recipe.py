"""The node-by-node real-time recipe of docs/ros2.md runs at 1 kHz (config/realtime_1khz.yaml) and
the controller answers its measurements.

The graph of the recipe (design node, simulator, controller, reference node, each with
``--params-file realtime_1khz.yaml``) runs for a few seconds of wall time. Over the last
``WINDOW_S``, by the simulator's own counters (its ``/diagnostics``), the controller must
answer at least ``MIN_ANSWERED`` of the measurements (commands received per measurement),
and no node may log an error or a traceback in the window or exit uncleanly at SIGINT.

What separates the recipe from the failure it fixed is the answered fraction: the 10 kHz
defaults answered 59 to 61 % (26,512 commands for 44,702 measurements in one run). The
real-time factor (steps per wall second over the rate) is printed, not bounded: it measures
the host. The 10 kHz defaults kept 0.4x to 0.89x, while the recipe ran at 0.9996 to 1.0002x
on an idle 2-core machine and at 0.64x, 0.82x and 0.90x in CI runs whose host was slow (the slowest
run also failed other real-time tests). How fast the loop is (latency, late periods) is a
figure of ``python -m bench realtime``, next to its transport floor. A probe in the test
process could not count 2000 messages per second itself without losing some from the
publishers' 0.1 s history.
"""

from __future__ import annotations

import time

import pytest

from hls_common.ament import package_config

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial]

PERIOD_S = 1.0e-3
WARM_UP_S = 1.5
WINDOW_S = 4.0
#: About halfway between the 10 kHz defaults (59 to 61 % answered: this bound fails them)
#: and the recipe (100 % on an idle machine, 96.3 % on a slow host).
MIN_ANSWERED = 0.8


def test_the_recipe_runs_and_the_controller_answers(node_processes, rclpy_context):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    recipe = str(package_config("hls_bringup", "realtime_1khz.yaml"))
    args = ["--ros-args", "--params-file", recipe]
    for executable in ("design_node", "sim_node", "controller_node"):
        node_processes.start(executable, args)
    node_processes.start("reference_node", [*args, "-p", "amplitude_m:=1.0e-4"])

    probe = Node("recipe_probe", context=rclpy_context)
    sim, controller = {}, {}

    def on_diagnostics(msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith("/ballscrew/ballscrew_sim"):
                sim.update(values, at=time.monotonic())
            elif status.name.startswith("/ballscrew/hls_controller"):
                controller.update(values)

    # Diagnostics only: a subscriber to the 1 kHz topics would be one more reader for the
    # loop's publishers to serve.
    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def snapshot():
        sim.clear()
        while "step_count" not in sim:
            spin_for(0.05)
        return sim["at"], int(sim["step_count"]), int(sim["commands_received"])

    try:
        deadline = time.monotonic() + 60.0
        while controller.get("has_gains") != "true" and time.monotonic() < deadline:
            spin_for(0.1)
            for proc in node_processes.procs:
                assert proc.poll() is None, node_processes.log_text(proc)
        assert controller.get("has_gains") == "true", f"no gains within 60 s: {controller}"
        spin_for(WARM_UP_S)
        t0, steps0, answers0 = snapshot()
        window_start_wall = time.time()
        spin_for(WINDOW_S)
        t1, steps1, answers1 = snapshot()
        window_end_wall = time.time()
    finally:
        executor.shutdown()
        probe.destroy_node()
    steps, answers, wall = steps1 - steps0, answers1 - answers0, t1 - t0
    # Diagnostics are published once a second of wall time: the window is what they span.
    factor = steps * PERIOD_S / wall
    assert steps > 0, f"the simulator did not step in {wall:.2f} s of wall time"
    assert answers >= MIN_ANSWERED * steps, (
        f"{answers} commands for {steps} measurements ({factor:.3f} x real time)"
    )
    print(
        f"\nrecipe: {steps} steps in {wall:.2f} s ({factor:.4f} x real time), "
        f"{answers} commands ({100 * answers / steps:.2f} %)"
    )
    # Downstream first, so that no node sees its input vanish (the controller's watchdog
    # would rightly log an ERROR if the simulator stopped before it).
    for proc in reversed(node_processes.procs):
        assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
        log = node_processes.log_text(proc)
        assert "[FATAL]" not in log and "Traceback" not in log, log
        for line in log.splitlines():
            if "[ERROR]" not in line:
                continue
            # The warm-up is not claimed to be real time: a 2-core CI machine once stalled the
            # simulator for 0.3 s a second after the gains came, and the watchdog rightly said
            # so. Within the measured window, and for anything but the watchdog, an ERROR fails.
            stamp = float(line.split("[")[2].split("]")[0])
            in_window = window_start_wall - 1.0 <= stamp <= window_end_wall
            assert "watchdog: no measurement" in line and not in_window, log
            print(f"\nduring the warm-up (tolerated): {line}")
