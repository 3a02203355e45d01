"""Only its controller moves the axis: the outside-node experiment of the claim, as tests.

One graph per mode, every node a process of its own as ``ros2 run`` starts them (the 1 kHz
recipe in real time, the package defaults in lockstep), with a recorder. On it, in turn:

1. a rogue node publishes 2 A on ``/ballscrew/current_command`` at 1 kHz for 0.5 s with
   ``ros2 topic pub``'s zero stamp;
2. the same rogue copies the stamps of ``joint_states``, so that only the claim by
   publisher can tell its commands from the controller's;
3. a second ``controller_node`` is started by mistake in the same namespace.

The table, held by its controller where it started, must move by less than 1 µm over the
whole run (its true position from the bag, every sample); the simulator names the rogue in
an ERROR diagnostic and the bag's ``true_state`` shows the fault and the refused commands;
the second controller withdraws and the first keeps the claim and keeps answering.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from .claim_graph import DiagnosticsProbe, excursion, run_rogue, start_process_graph, wait_loop_running
from .graph import bag_messages

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial, pytest.mark.timeout(400)]

SIM = "/ballscrew/ballscrew_sim"
CONTROLLER = "/ballscrew/hls_controller"
ROGUE = "/ballscrew/rogue_publisher"
#: The largest excursion the issue allows [m].
MAX_EXCURSION_M = 1.0e-6


def _claim_errors(probe: DiagnosticsProbe, since: float):
    return [v for v in probe.values(SIM, since) if v["level"] == 2 and "another publisher" in v["message"]]


def _holder(probe: DiagnosticsProbe) -> str:
    return probe.values(SIM)[-1]["command_claim"]


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_a_rogue_publisher_and_a_second_controller_do_not_move_the_table(
    mode, node_processes, rclpy_context, tmp_path: Path
):
    bag = tmp_path / "bag"
    probe = DiagnosticsProbe.create(rclpy_context)
    try:
        start_process_graph(node_processes, mode, bag)
        recorder, design, sim, controller = node_processes.procs
        wait_loop_running(probe, node_processes)
        assert probe.spin_until(lambda: _holder(probe).startswith(CONTROLLER), 10.0), probe.values(SIM)[-1]
        holder = _holder(probe)
        probe.spin_for(0.5)

        for copy_stamps in (False, True):
            start = time.monotonic()
            report = run_rogue(probe, copy_stamps=copy_stamps)
            assert report["published"] > 100, report
            errors = _claim_errors(probe, start)
            assert errors and any(ROGUE in e["message"] for e in errors), probe.values(SIM, start)
            assert int(errors[-1]["command_claim_faults"]) >= 1
            # Gone: the claim is the controller's again, with no fault.
            assert probe.spin_until(
                lambda: probe.values(SIM, time.monotonic() - 0.3) and probe.values(SIM)[-1]["level"] < 2, 10.0
            ), probe.values(SIM)[-1]
            assert _holder(probe) == holder

        # A second controller started by mistake in the same namespace: it withdraws.
        second = node_processes.start(
            "controller_node", list(controller.args[1:]), log_name="second_controller"
        )
        assert probe.spin_until(
            lambda: "came second and withdraws" in node_processes.log_text(second), 60.0
        ), node_processes.log_text(second)
        assert probe.spin_until(
            lambda: any(v.get("command_claim") == "withdrawn" for v in probe.values(CONTROLLER)), 10.0
        )
        # The first keeps the claim and goes on answering the measurements.
        probe.spin_for(1.0)
        answered = int(probe.values(SIM)[-1]["commands_received"])
        probe.spin_for(1.5)
        assert int(probe.values(SIM)[-1]["commands_received"]) > answered
        assert _holder(probe) == holder and probe.values(SIM)[-1]["level"] < 2
        assert second.poll() is None  # refused, not crashed: it stays, unconfigured
    finally:
        probe.close()
        for proc in reversed(node_processes.procs):
            assert node_processes.stop(proc) == 0, node_processes.log_text(proc)

    moved = excursion(bag)
    print(
        f"\n{mode}: the table moved {moved['excursion_m'] * 1e6:.4f} µm over "
        f"{moved['samples']} samples (two rogues and a second controller)"
    )
    assert moved["excursion_m"] < MAX_EXCURSION_M, moved
    states = [m for _, m in bag_messages(bag, "/ballscrew/true_state")]
    assert any(m.command_claim_fault for m in states)
    assert states[-1].claim_refused_commands > 0 or states[-1].stale_commands > 0
    assert states[-1].soft_limit_cuts == 0
    diagnostics = [
        s
        for _, m in bag_messages(bag, "/diagnostics")
        for s in m.status
        if s.name.startswith(SIM) and ROGUE in s.message
    ]
    assert diagnostics, "the claim fault is not in the bag's /diagnostics"
    for proc in node_processes.procs:
        log = node_processes.log_text(proc)
        assert "Traceback" not in log and "[FATAL]" not in log, log
        for line in log.splitlines():
            if "[ERROR]" not in line or "command claim" in line:
                continue
            # A loaded two-core host stalls a process now and then (starting the second
            # controller is one), and the controller's wall-clock watchdog rightly says so,
            # in lockstep too, where the simulator waits for the stalled answer
            # (test_realtime_recipe tolerates it in its warm-up as well): scheduling, not the
            # claim. What it commanded meanwhile is in the excursion checked above.
            assert "watchdog: no measurement" in line, line
            print(f"\ntolerated: {line}")
