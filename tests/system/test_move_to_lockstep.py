"""MoveTo through the lockstep graph: ``hls run --axes x,y --scenario hold`` (every node a
process, the recorder recording), goals from a client in the test process.

The graph runs the 1 kHz configuration of the real-time recipe (config/realtime_1khz.yaml's
design and periods) in lockstep: a tenth of the paper's 10 kHz steps per second of motion.
It hunts against static friction for seconds before it is within the action's default 1 um
(a goal times out then, as one test shows); the other goals ask for 5 um. Axis x sends its
observation in batches of 10 steps (``observation_batch_steps``; 10 ms, as 100 steps are at
10 kHz), axis y per step: the server judges its goals on either. A batch reaches the server
up to its 10 ms late, within what the tests allow for a few periods of motion.

One graph for the module, the tests in order: the example client's three goals; goals on both
axes at once; a newer goal preempting a moving one; a cancel that holds where the set point
stopped; goals refused beyond the limits (the controller's travel, read from its parameters at
each goal, also after a change); then the bag, whose action topics decode with rosbags and
the definitions the bag holds. A goal aborted by a killed simulator is
tests/reliability/test_move_to_faults.py's: ``hls run`` stops every node when one dies.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.move_to_harness import MoveToClient
from tests.ros_harness import NodeProcesses

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(900)]

ROOT = Path(__file__).resolve().parents[2]
HLS = Path(sys.executable).parent / "hls"
#: The tolerance of the goals (module docstring).
LOOSE_M = 5e-6
#: The loop at 1 kHz: the real-time recipe's design and periods, in lockstep; axis x's
#: observation in batches.
PARAMS_1KHZ = """
/**/design_node:
  ros__parameters: {sample_time: 1.0e-3, q_sqrt: [1000.0, 12.5]}
/**/ballscrew_sim:
  ros__parameters: {control_period_s: 1.0e-3, substeps: 11}
/**/hls_controller:
  ros__parameters: {control_period_s: 1.0e-3}
/x/ballscrew_sim:
  ros__parameters: {observation_batch_steps: 10}
/x/hls_controller:
  ros__parameters: {observation_batch_steps: 10}
"""


@pytest.fixture(scope="module")
def graph(tmp_path_factory, rclpy_module_context):
    out = tmp_path_factory.mktemp("move_to") / "run"
    params = out.parent / "1khz.yaml"
    params.write_text(PARAMS_1KHZ)
    log = open(out.parent / "hls_run.log", "wb")
    proc = subprocess.Popen(
        [
            str(HLS),
            "run",
            "--case",
            "case2",
            "--scenario",
            "hold",
            "--axes",
            "x,y",
            "--duration",
            "600",
            "--params",
            str(params),
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    client = MoveToClient(rclpy_module_context, axes=("/x", "/y"))
    try:
        client.wait_for_servers(timeout=120.0)
        client.wait_for_loops(timeout=120.0)  # the servers are up before the loops run
        yield {"proc": proc, "out": out, "client": client, "log": out.parent / "hls_run.log"}
    finally:
        client.close()
        NodeProcesses.stop(proc, timeout=90.0)
        log.close()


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


def _result(client, run, **expect):
    result = client.wait(run)
    for name, value in expect.items():
        assert getattr(result, name) == value, (name, result)
    return result


def test_the_example_client_reaches_three_goals_and_says_so(graph):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "move_to_client.py"),
            "--axis",
            "/x",
            "--tolerance",
            str(LOOSE_M),
            "--timeout",
            "240",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == "3 of 3 goals reached"
    results = [line for line in lines if line.strip().startswith("result:")]
    assert len(results) == 3 and all("reached after" in r and r.endswith(": ok") for r in results)
    assert sum("in position" in line for line in lines) == 3
    assert any("moving" in line for line in lines) and any("settling" in line for line in lines)


def test_goals_on_both_axes_are_reached_within_their_tolerance(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    runs = {
        "/x": client.send("/x", 0.0515, tolerance_m=LOOSE_M),
        "/y": client.send("/y", 0.0492, tolerance_m=LOOSE_M),
    }
    for axis, run in runs.items():
        result = _result(client, run, outcome=MoveTo.Result.REACHED)
        assert abs(result.final_error_m) <= LOOSE_M, (axis, result)
        assert run.states[0] == MoveTo.Feedback.MOVING and run.states[-1] == MoveTo.Feedback.IN_POSITION
        last = run.feedback[-1]
        assert abs(last.error_m) <= LOOSE_M and last.reference_m == run.target_m
        # In position: the last 50 ms (the default settle time) of feedback were all inside.
        inside = [fb for fb in run.feedback if fb.elapsed_s >= last.elapsed_s - 0.05]
        assert all(abs(fb.error_m) <= LOOSE_M for fb in inside)
    assert runs["/y"].feedback[-1].position_m < 0.0495 < runs["/x"].feedback[-1].position_m


def test_a_newer_goal_preempts_the_moving_one(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    first = client.send("/x", 0.060, max_velocity_m_s=0.002, tolerance_m=LOOSE_M)
    assert client.spin_until(lambda: len(first.feedback) > 3, 60.0)
    second = client.send("/x", 0.0525, tolerance_m=LOOSE_M)
    old = _result(client, first, outcome=MoveTo.Result.ABORTED, abort_reason=MoveTo.Result.ABORT_PREEMPTED)
    assert "newer goal" in old.message and first.status == 6  # GoalStatus.STATUS_ABORTED
    new = _result(client, second, outcome=MoveTo.Result.REACHED)
    assert abs(new.final_error_m) <= LOOSE_M
    # The new profile went on from the moving set point (2 mm/s, turned round at 0.5 m/s^2):
    # its first set point is where the old one was, give or take a few periods of motion.
    assert abs(second.feedback[0].reference_m - first.feedback[-1].reference_m) < 5e-5


def test_a_cancel_stops_the_set_point_and_holds_where_it_stopped(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    start = _result(
        client, client.send("/y", 0.050, tolerance_m=LOOSE_M), outcome=MoveTo.Result.REACHED
    ).final_position_m
    run = client.send("/y", 0.058, max_velocity_m_s=0.002, max_acceleration_m_s2=0.1)
    assert client.spin_until(lambda: run.feedback and run.feedback[-1].reference_m > start + 5e-4, 120.0)
    accepted = client.cancel(run)
    assert len(accepted.goals_canceling) == 1
    result = _result(client, run, outcome=MoveTo.Result.CANCELED)
    assert run.status == 5  # GoalStatus.STATUS_CANCELED
    assert "holding there" in result.message
    stop = float(result.message.split("stopped at ")[1].split(" m")[0])
    # v = 2 mm/s braked at 0.1 m/s^2: 20 um further than the cancel found it, far from 58 mm.
    assert start + 5e-4 < stop < 0.0575
    # It holds there: a goal to where it stopped is reached without a move.
    hold = _result(client, client.send("/y", stop, tolerance_m=LOOSE_M), outcome=MoveTo.Result.REACHED)
    assert abs(hold.final_error_m) <= LOOSE_M


def test_a_goal_that_does_not_settle_times_out_and_says_how_far_it_is(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    # Between two encoder counts (0.1 um): never within 1 nm of the measured position.
    run = client.send("/x", 0.05130005, tolerance_m=1e-9, timeout_s=0.4)
    result = _result(client, run, outcome=MoveTo.Result.TIMED_OUT)
    assert run.status == 6 and "holding the target" in result.message
    assert result.elapsed_s > 0.4 and abs(result.final_error_m) >= 5e-8
    assert run.states[-1] == MoveTo.Feedback.SETTLING


def _set_parameter(client, node: str, name: str, value) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    service = client.node.create_client(SetParameters, f"{node}/set_parameters")
    assert client.spin_until(service.service_is_ready, 30.0)
    future = service.call_async(
        SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    )
    assert client.spin_until(future.done, 30.0) and future.result().results[0].successful
    client.node.destroy_client(service)


def test_goals_beyond_the_limits_are_refused_and_the_running_goal_goes_on(graph):
    client, MoveTo = graph["client"], graph["client"].MoveTo
    running = client.send("/x", 0.0505, max_velocity_m_s=0.001, tolerance_m=LOOSE_M)
    for target in (0.2, -0.01, math.nan):
        refused = _result(client, client.send("/x", target), outcome=MoveTo.Result.REFUSED)
        assert "target_position_m" in refused.message
    beyond = _result(client, client.send("/x", 0.2), outcome=MoveTo.Result.REFUSED)
    assert beyond.message == (
        "target_position_m = 0.2 m is outside [0.002, 0.098] m "
        "(/x/hls_controller's soft_limits.min_m, soft_limits.max_m)"
    )
    # Inside the stroke but beyond a soft limit: refused by the server, not left to the
    # controller to refuse the trajectory.
    assert (
        "outside [0.002, 0.098] m"
        in _result(client, client.send("/x", 0.099), outcome=MoveTo.Result.REFUSED).message
    )
    # The limits are read at every goal: narrowed on the controller, they refuse at once.
    _set_parameter(client, "/x/hls_controller", "soft_limits.max_m", 0.055)
    try:
        narrowed = _result(client, client.send("/x", 0.056), outcome=MoveTo.Result.REFUSED)
        assert "outside [0.002, 0.055] m" in narrowed.message
    finally:
        _set_parameter(client, "/x/hls_controller", "soft_limits.max_m", 0.098)
    assert running.result is None or running.result.outcome == MoveTo.Result.REACHED
    _result(client, running, outcome=MoveTo.Result.REACHED)


def test_the_bag_holds_the_action_topics_and_outside_readers_decode_them(graph):
    from rosbags.highlevel import AnyReader

    proc, client = graph["proc"], graph["client"]
    # Stopped with a goal running on each axis: the reference nodes stop cleanly all the same.
    running = [client.send(axis, 0.055, max_velocity_m_s=0.001) for axis in ("/x", "/y")]
    assert client.spin_until(lambda: all(len(r.feedback) > 2 for r in running), 60.0)
    proc.send_signal(signal.SIGINT)  # hls run stops the nodes; the recorder closes the bag
    assert proc.wait(120) == 130
    for log in sorted((graph["out"] / "logs").glob("*.log")):
        text = log.read_text(errors="replace")
        assert "Traceback" not in text and "FATAL" not in text, f"{log}:\n{text[-3000:]}"
    bag = graph["out"] / "bag"
    assert (bag / "metadata.yaml").is_file(), graph["log"].read_text()[-3000:]
    with AnyReader([bag]) as reader:  # no typestore: every definition from the bag itself
        feedback = [c for c in reader.connections if c.topic == "/x/move_to/_action/feedback"]
        status = [c for c in reader.connections if c.topic.endswith("/move_to/_action/status")]
        assert feedback and feedback[0].msgtype == "hls_interfaces/action/MoveTo_FeedbackMessage"
        assert sorted(c.topic for c in status) == ["/x/move_to/_action/status", "/y/move_to/_action/status"]
        assert all(c.msgtype == "action_msgs/msg/GoalStatusArray" for c in status)
        states = [
            reader.deserialize(raw, c.msgtype).feedback.state
            for c, _t, raw in reader.messages(connections=feedback)
        ]
        codes = {
            s.status
            for c, _t, raw in reader.messages(connections=status)
            for s in reader.deserialize(raw, c.msgtype).status_list
        }
    assert {0, 1, 2} <= set(states)  # moving, settling, in position
    assert {4, 5, 6} <= codes  # succeeded, canceled, aborted (preempted, refused)
