"""MoveTo in lockstep when the simulator is killed: the simulator (lockstep, 2 ms), the
controller (sim time, gains from a design file) and the reference node as processes.

``hls run`` stops every node as soon as one dies, so this graph is started node by node, as
the reliability tests start theirs. In lockstep the controller's watchdog is off (sim time
stops with the simulator), and sim time stops too: the reference node sees no measurement
for ``move_to.fault_timeout_s`` on its steady clock and aborts the goal as a fault.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from tests.move_to_harness import MoveToClient

from .graph import DESIGN_SET_B, controller_params, design_json, sim_params, start_node

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def test_killing_the_lockstep_simulator_aborts_the_goal_as_a_fault(node_processes, rclpy_context, tmp_path):
    design = tmp_path / "design.json"
    design.write_text(design_json(tuple(DESIGN_SET_B["q_sqrt"])))
    start_node(
        node_processes,
        tmp_path,
        "controller_node",
        "hls_controller",
        controller_params(design, use_sim_time=True),
    )
    reference = start_node(
        node_processes,
        tmp_path,
        "reference_node",
        "reference_node",
        {"profile": "step", "amplitude_m": 0.0, "move_to.fault_timeout_s": 1.0},
    )
    sim = start_node(node_processes, tmp_path, "sim_node", "ballscrew_sim", sim_params(mode="lockstep"))
    client = MoveToClient(rclpy_context)
    try:
        client.wait_for_servers(60.0)
        client.wait_for_loops(60.0)
        MoveTo = client.MoveTo
        run = client.send("/ballscrew", 0.056, max_velocity_m_s=0.002)
        assert client.spin_until(lambda: len(run.feedback) > 5, 60.0)
        sim.send_signal(signal.SIGKILL)
        sim.wait(10)
        killed = time.monotonic()
        result = client.wait(run, timeout=60.0)
        assert (result.outcome, result.abort_reason) == (MoveTo.Result.ABORTED, MoveTo.Result.ABORT_FAULT), (
            result
        )
        assert "no measurement for" in result.message and "fault_timeout_s 1 s" in result.message
        assert time.monotonic() - killed < 10.0  # 1 s after the last measurement it took
        assert result.final_error_m > 1e-4 and run.status == 6  # ABORTED
        # A goal now cannot start: nothing measures.
        late = client.wait(client.send("/ballscrew", 0.05), timeout=60.0)
        assert late.outcome == MoveTo.Result.ABORTED and "the loop is not running" in late.message
    finally:
        client.close()
    assert node_processes.stop(reference) == 0
    text = Path(reference.log_path).read_text()
    assert "Traceback" not in text and "FATAL" not in text
