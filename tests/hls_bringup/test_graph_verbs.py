"""``hls topic``, ``hls param`` and ``hls lifecycle``: the ros2cli verbs the docs' recipes
use, for the venv.

Each verb runs as a user runs it, ``hls ...`` in a process of its own, against nodes in the
test process (spun while the command runs): a message published with ``hls topic pub``
arrives at a subscriber, one published here is printed by ``hls topic echo`` (whole, and a
field of it), ``hls param get|set|describe|list`` read and change a declared parameter and
its descriptor, ``hls lifecycle get|set`` read and move a managed node's state, and a refused
value or transition, an unknown field, type or node each exit non-zero with a message that
names it.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hls_bringup.cli", *args],
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def _spin_while(executor, proc: subprocess.Popen, timeout_s: float = 60.0, each=None):
    """Spin ``executor`` until ``proc`` ends (calling ``each()`` every turn); its output."""
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if each is not None:
            each()
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate(timeout=10)
    return proc.returncode, out, err


def _node(context, name: str):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node(name, namespace="/verbs", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return node, executor


def test_a_message_published_with_hls_topic_pub_arrives(rclpy_context):
    from sensor_msgs.msg import JointState

    node, executor = _node(rclpy_context, "listener")
    received = []
    node.create_subscription(JointState, "/verbs/joint_states", received.append, 10)
    code, out, err = _spin_while(
        executor,
        _start(
            "topic",
            "pub",
            "/verbs/joint_states",
            "sensor_msgs/msg/JointState",
            "{header: {stamp: {sec: 7}}, name: [ballscrew], position: [0.051]}",
            "--once",
        ),
    )
    _spin_while(executor, _start("--help"))  # a little longer for the message in flight
    assert code == 0, err
    assert "publishing #1" in out
    assert len(received) == 1
    message = received[0]
    assert message.header.stamp.sec == 7 and list(message.name) == ["ballscrew"]
    assert list(message.position) == [0.051]


@pytest.mark.parametrize(
    "extra, expected",
    [
        (
            [],
            "header:\n  stamp: {sec: 3, nanosec: 0}\n  frame_id: ''\nname: [ballscrew]\n"
            "position: [0.05]\nvelocity: []\neffort: []\n",
        ),
        (["--field", "position"], "[0.05]\n"),
    ],
)
def test_hls_topic_echo_prints_what_is_published(rclpy_context, extra, expected):
    from sensor_msgs.msg import JointState

    node, executor = _node(rclpy_context, "talker")
    publisher = node.create_publisher(JointState, "/verbs/joint_states", 10)
    message = JointState(name=["ballscrew"], position=[0.05])
    message.header.stamp.sec = 3

    def publish() -> None:
        if publisher.get_subscription_count():
            publisher.publish(message)

    code, out, err = _spin_while(
        executor,
        _start(
            "topic",
            "echo",
            "/verbs/joint_states",
            "sensor_msgs/msg/JointState",
            "--once",
            "--timeout",
            "30",
            *extra,
        ),
        each=publish,
    )
    assert code == 0, err
    assert out == expected


def test_hls_topic_list_shows_the_graphs_topics_with_types(rclpy_context):
    from std_msgs.msg import Float64

    node, executor = _node(rclpy_context, "talker")
    node.create_publisher(Float64, "/verbs/reference", 10)
    code, out, err = _spin_while(executor, _start("topic", "list", "-t", "--wait", "5"))
    assert code == 0, err
    assert "/verbs/reference [std_msgs/msg/Float64]" in out.splitlines()


def test_hls_param_gets_sets_and_describes_a_declared_parameter(rclpy_context):
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult

    node, executor = _node(rclpy_context, "design_node")
    node.declare_parameter("q_sqrt", [4000.0, 50.0], ParameterDescriptor(description="Q^1/2 [A/m, A s/m]"))
    node.declare_parameter(
        "gamma_factor",
        1.1,
        ParameterDescriptor(
            description="gamma / gamma_min",
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=2.0)],
        ),
    )

    def refuse_negative(parameters):
        for parameter in parameters:
            if parameter.name == "q_sqrt" and min(parameter.value) <= 0.0:
                return SetParametersResult(
                    successful=False, reason="q_sqrt: must be > 0, got a negative entry"
                )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(refuse_negative)
    target = "/verbs/design_node"

    code, out, err = _spin_while(executor, _start("param", "get", target, "q_sqrt"))
    assert (code, out) == (0, "[4000.0, 50.0]\n"), err
    code, out, err = _spin_while(executor, _start("param", "set", target, "q_sqrt", "[800.0, 10.0]"))
    assert code == 0 and "successful" in out, err
    assert list(node.get_parameter("q_sqrt").value) == [800.0, 10.0]
    # Refused by the node: exit 1 with its reason; the value stays.
    code, out, err = _spin_while(executor, _start("param", "set", target, "q_sqrt", "[-1.0, 10.0]"))
    assert code == 1 and "q_sqrt: must be > 0" in err
    assert list(node.get_parameter("q_sqrt").value) == [800.0, 10.0]
    code, out, err = _spin_while(executor, _start("param", "describe", target, "gamma_factor"))
    assert code == 0, err
    assert "Type: double" in out and "Description: gamma / gamma_min" in out
    assert "Floating point range: [1, 2]" in out and "Read only: false" in out
    code, out, err = _spin_while(executor, _start("param", "list", target))
    assert code == 0 and {"gamma_factor", "q_sqrt"} <= {line.strip() for line in out.splitlines()}
    code, out, err = _spin_while(executor, _start("param", "get", target, "q_sqrtt"))
    assert code == 2 and "q_sqrtt: is not a parameter of /verbs/design_node" in err


@pytest.mark.parametrize(
    "args, code, words",
    [
        (
            ["topic", "pub", "/verbs/x", "std_msgs/msg/Nope", "{data: 1.0}"],
            2,
            "type: message type 'std_msgs/msg/Nope' is not installed",
        ),
        (
            ["topic", "pub", "/verbs/x", "std_msgs/msg/Float64", "{dta: 1.0}"],
            2,
            "dta: is not a field of Float64 (its fields: data)",
        ),
        (
            ["topic", "pub", "/verbs/x", "std_msgs/msg/Float64", "{data: fast}"],
            2,
            "data: 'fast' does not fit double",
        ),
        (
            ["param", "--timeout", "1", "get", "/verbs/nobody", "q_sqrt"],
            1,
            "/verbs/nobody: its parameter services did not answer within 1 s",
        ),
    ],
)
def test_bad_input_exits_non_zero_naming_what_is_wrong(args, code, words):
    done = subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", *args], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == code, done.stderr
    assert words in done.stderr


def test_the_verbs_are_listed_by_hls_help():
    done = subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0
    commands = {line.split()[0] for line in done.stdout.splitlines() if line.startswith("  ")}
    assert {"topic", "param"} <= commands


def test_hls_lifecycle_gets_the_state_and_triggers_a_transition(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    from hls_common.managed_node import ManagedNode  # the simulator's and controller's base

    node = ManagedNode("managed", namespace="/verbs", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    target = "/verbs/managed"
    code, out, err = _spin_while(executor, _start("lifecycle", "get", target))
    assert (code, out) == (0, "unconfigured [1]\n"), err
    # Not a transition of 'unconfigured': refused, and the node stays where it was.
    code, out, err = _spin_while(executor, _start("lifecycle", "set", target, "activate"))
    assert code == 1 and "refused activate" in err
    code, out, err = _spin_while(executor, _start("lifecycle", "set", target, "configure"))
    assert code == 0 and "successful" in out, err
    code, out, err = _spin_while(executor, _start("lifecycle", "get", target))
    assert out == "inactive [2]\n"
    code, out, err = _spin_while(executor, _start("lifecycle", "set", target, "fly"))
    assert code == 2 and "transition: expects one of configure" in err
