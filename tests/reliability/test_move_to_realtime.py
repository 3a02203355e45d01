"""MoveTo in real time: the simulator (2 ms, wall clock), the controller (gains from a design
file for 2 ms, watchdog on) and the reference node as processes, goals from the test process.

One graph for the module, the tests in order: a goal reached within its tolerance, a goal
preempted by a newer one, a cancel that holds where the set point stopped, goals refused
beyond the controller's travel, and a goal aborted when the simulator is killed (the
controller's watchdog raises an ERROR diagnostic, or the measurements stop). The 2 ms design
can stay stuck against static friction 10 um or more short for seconds, so the goals ask for
25 um and give themselves time; a goal that follows the one a test is about may also end
TIMED_OUT, which is as right an end as REACHED for what is tested there.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest

from tests.move_to_harness import MoveToClient
from tests.ros_harness import NodeProcesses

from .graph import DESIGN_SET_B, controller_params, design_json, sim_params, start_node

pytestmark = [pytest.mark.ros, pytest.mark.serial, pytest.mark.timeout(300)]

TOLERANCE_M = 2.5e-5
TIMEOUT_S = 8.0


@pytest.fixture(scope="module")
def rclpy_module_context():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)
        context.destroy()


@pytest.fixture(scope="module")
def graph(tmp_path_factory, rclpy_module_context):
    tmp = tmp_path_factory.mktemp("move_to_realtime")
    design = tmp / "design.json"
    design.write_text(design_json(tuple(DESIGN_SET_B["q_sqrt"])))
    procs = NodeProcesses(tmp)
    client = MoveToClient(rclpy_module_context)
    try:
        start_node(procs, tmp, "controller_node", "hls_controller", controller_params(design))
        start_node(procs, tmp, "reference_node", "reference_node", {"profile": "step", "amplitude_m": 0.0})
        sim = start_node(procs, tmp, "sim_node", "ballscrew_sim", sim_params())
        client.wait_for_servers(60.0)
        client.wait_for_loops(60.0)
        yield {"client": client, "procs": procs, "sim": sim}
    finally:
        client.close()
        procs.stop_all()


def _logs(graph) -> str:
    """The tail of each node's log: what a failure message carries."""
    return "\n".join(
        f"--- {Path(proc.log_path).name}\n" + "\n".join(NodeProcesses.log_text(proc).splitlines()[-15:])
        for proc in graph["procs"].procs
    )


def _result(client, run, **expect):
    result = client.wait(run, timeout=120.0)
    for name, value in expect.items():
        assert getattr(result, name) == value, (name, result)
    return result


def _start_at(graph, position_m: float) -> None:
    """Bring the table near ``position_m`` first, so that a test does not depend on where
    the one before it left the table."""
    client = graph["client"]
    result = _result(client, _goal(client, position_m))
    assert abs(result.final_error_m) <= 2 * TOLERANCE_M, (result, _logs(graph))


def _goal(client, target, **fields):
    return client.send("/ballscrew", target, **{"tolerance_m": TOLERANCE_M, "timeout_s": TIMEOUT_S, **fields})


def test_a_goal_is_reached_within_its_tolerance_in_real_time(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    run = _goal(client, 0.0505)
    result = _result(client, run, outcome=MoveTo.Result.REACHED)
    assert abs(result.final_error_m) <= TOLERANCE_M and run.status == 4  # SUCCEEDED
    assert run.states[0] == MoveTo.Feedback.MOVING and run.states[-1] == MoveTo.Feedback.IN_POSITION
    # Stamps of the simulator's wall-clock samples: the elapsed time is real time here.
    assert 0.05 <= result.elapsed_s <= TIMEOUT_S


def test_a_newer_goal_preempts_a_moving_one_in_real_time(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    _start_at(graph, 0.0505)
    first = _goal(client, 0.056, max_velocity_m_s=0.002)
    assert client.spin_until(lambda: first.feedback and first.feedback[-1].reference_m > 0.0506, 30.0), (
        first.result,
        first.feedback[-3:],
        _logs(graph),
    )
    second = _goal(client, 0.0508)
    _result(client, first, outcome=MoveTo.Result.ABORTED, abort_reason=MoveTo.Result.ABORT_PREEMPTED)
    assert _result(client, second).outcome in (MoveTo.Result.REACHED, MoveTo.Result.TIMED_OUT)
    assert abs(second.feedback[-1].reference_m - 0.0508) < 1e-12  # the newer goal's target


def test_a_cancel_holds_where_the_set_point_stopped_in_real_time(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    _start_at(graph, 0.0505)
    run = _goal(client, 0.056, max_velocity_m_s=0.002, max_acceleration_m_s2=0.1)
    assert client.spin_until(lambda: run.feedback and run.feedback[-1].reference_m > 0.0513, 30.0), (
        run.result,
        run.feedback[-3:],
        _logs(graph),
    )
    client.cancel(run)
    result = _result(client, run, outcome=MoveTo.Result.CANCELED)
    assert run.status == 5  # CANCELED
    stop = float(result.message.split("stopped at ")[1].split(" m")[0])
    assert 0.0513 < stop < 0.0520, (result, run.feedback[-3:], _logs(graph))
    # It holds there, not at 56 mm: a goal to where it stopped finds the table near it.
    hold = _result(client, _goal(client, stop))
    assert hold.outcome in (MoveTo.Result.REACHED, MoveTo.Result.TIMED_OUT)
    assert abs(hold.final_error_m) <= 2 * TOLERANCE_M


def test_a_goal_beyond_the_travel_is_refused_in_real_time(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    result = _result(client, _goal(client, 0.11), outcome=MoveTo.Result.REFUSED)
    assert "outside [0.002, 0.098] m" in result.message and "soft_limits.max_m" in result.message


def test_killing_the_simulator_aborts_the_goal_as_a_fault(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    _start_at(graph, 0.0505)
    run = _goal(client, 0.056, max_velocity_m_s=0.002, timeout_s=0.0)
    assert client.spin_until(lambda: len(run.feedback) > 5, 30.0), (run.result, run.feedback, _logs(graph))
    graph["sim"].send_signal(signal.SIGKILL)
    graph["sim"].wait(10)
    killed = time.monotonic()
    result = _result(client, run, outcome=MoveTo.Result.ABORTED, abort_reason=MoveTo.Result.ABORT_FAULT)
    # The controller's watchdog (50 ms) says so at its next diagnostics, or 1 s of silence.
    assert time.monotonic() - killed < 5.0
    assert "watchdog" in result.message or "no measurement" in result.message, result.message
    assert math.isfinite(result.final_position_m) and result.final_error_m > 1e-4
    procs: NodeProcesses = graph["procs"]
    for proc in list(procs.procs):
        if proc is not graph["sim"]:
            assert NodeProcesses.stop(proc) == 0
    text = Path(graph["procs"].log_dir / "reference_node.log").read_text()
    assert "Traceback" not in text and "FATAL" not in text
