"""The live view (``foxglove_bridge``) as the Foxglove app sees it, through a WebSocket client.

The client (``tests/hls_tools/foxglove_client.py``, ``websockets``) connects with the
``foxglove.sdk.v1`` subprotocol, checks the advertised channels and their ``ros2msg``
schemas (the text the recorder writes into MCAP), decodes the binary CDR frames with
rosbags from the advertised schema alone, measures what decimation lets through, and sets
design-node parameters through Foxglove parameter requests.
"""
from __future__ import annotations

import os
import sys
import time

import pytest

from tests.hls_tools.foxglove_client import FoxgloveClient, live_view_port
from tests.ros_harness import NodeProcesses, wait_until

pytestmark = pytest.mark.ros

DESIGN = "/ballscrew/design_node"
CONTROLLER = "/ballscrew/hls_controller"
#: The error level of a Foxglove status message.
ERROR = 2


def bridge_command():
    """``foxglove_bridge`` as ``make venv`` installs it (like every node in the suite);
    ``HLS_LIVE_BRIDGE_MODULE=1`` runs the module instead, for a checkout whose venv was made
    before the console script existed."""
    if os.environ.get("HLS_LIVE_BRIDGE_MODULE"):
        return [sys.executable, "-m", "hls_tools.live.bridge_node"]
    return None


def start_bridge(processes: NodeProcesses, *overrides: str):
    """Start the bridge on a free port; returns the process and a connected client."""
    args = ["--ros-args", "-p", "port:=0", "-p", "discovery_period_s:=0.1"]
    for override in overrides:
        args += ["-p", override]
    proc = processes.start("foxglove_bridge", args, command=bridge_command())
    port = live_view_port(proc.log_path, alive=lambda: proc.poll() is None)
    client = FoxgloveClient(f"ws://127.0.0.1:{port}").connect()
    assert client.ws.subprotocol == "foxglove.sdk.v1"
    return proc, client


def _latched():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_channels_schemas_decoding_and_decimation(node_processes, rclpy_context):
    """Three topics of one axis: the schemas are the bag's, JointState and ControllerState
    decode from the advertised schema alone, a 20 Hz limit holds a ~500 Hz topic to 20 Hz
    and still delivers its last sample, an unlimited topic arrives whole, and a latched
    record published before anyone connected reaches the client when it subscribes."""
    import rclpy
    from hls_interfaces.msg import ControllerState, DesignRecord
    from sensor_msgs.msg import JointState

    from hls_common.qos import DATA_QOS
    from hls_tools.bag import message_definition

    node = rclpy.create_node("live_view_publisher", namespace="/ballscrew", context=rclpy_context)
    joint_states = node.create_publisher(JointState, "joint_states", DATA_QOS)
    controller_state = node.create_publisher(ControllerState, "controller_state", DATA_QOS)
    design_record = node.create_publisher(DesignRecord, "design_record", _latched())
    design_record.publish(DesignRecord(schema_version=1, revision=7, weight_preset="case2"))

    proc, client = start_bridge(node_processes, "max_rate_hz.joint_states:=20.0",
                                "max_rate_hz.controller_state:=0.0")
    topics = {"/ballscrew/joint_states": "sensor_msgs/msg/JointState",
              "/ballscrew/controller_state": "hls_interfaces/msg/ControllerState",
              "/ballscrew/design_record": "hls_interfaces/msg/DesignRecord"}
    assert client.pump(lambda: set(topics) <= set(client.channels), timeout_s=20), (
        f"advertised {sorted(client.channels)}\n" + node_processes.log_text(proc))
    assert client.server_info["supportedEncodings"] == ["cdr"]
    assert "parameters" in client.server_info["capabilities"]
    for topic, msgtype in topics.items():
        channel = client.channels[topic]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == (
            "cdr", msgtype, "ros2msg")
        assert channel["schema"] == message_definition(msgtype).msgdef  # what the bag holds
    client.subscribe(*topics)
    assert wait_until(lambda: joint_states.get_subscription_count() >= 1
                      and controller_state.get_subscription_count() >= 1, timeout=10)
    client.pump(timeout_s=0.3)  # the subscriptions reach the server

    published, period_s, duration_s = 0, 0.002, 1.5
    start = time.monotonic()
    while time.monotonic() - start < duration_s:
        k = published
        state = JointState(name=["ballscrew"], position=[k * 1e-6], velocity=[0.0], effort=[0.0])
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        joint_states.publish(state)
        controller = ControllerState(position_error_m=k * 1e-9, command_a=0.5, design_revision=7)
        controller.header.stamp = state.header.stamp
        controller_state.publish(controller)
        published += 1
        client.pump(timeout_s=0.0)
        time.sleep(period_s)
    elapsed_s = time.monotonic() - start
    last = published - 1
    decode_joint = client.decoder("/ballscrew/joint_states")
    decode_controller = client.decoder("/ballscrew/controller_state")
    assert client.pump(lambda: any(abs(decode_joint(r.payload).position[0] - last * 1e-6) < 1e-12
                                   for r in client.received.get("/ballscrew/joint_states", [])),
                       timeout_s=3.0), "the last sample of a burst was held back"
    client.pump(lambda: len(client.received.get("/ballscrew/controller_state", [])) >= published,
                timeout_s=3.0)
    rate_hz = published / elapsed_s
    assert rate_hz > 200, f"the publisher managed only {rate_hz:.0f} Hz"

    joints = client.received["/ballscrew/joint_states"]
    decoded = [decode_joint(r.payload) for r in joints]
    assert all(list(m.name) == ["ballscrew"] for m in decoded)
    positions = [m.position[0] for m in decoded]
    assert positions == sorted(positions) and len(set(positions)) == len(positions)
    # The log time is the header stamp: a live graph and a bag share one timeline.
    assert all(r.log_time_ns == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
               for r, m in zip(joints, decoded))
    # At most 20 Hz (+1 for the re-send at subscription, +1 for the trailing sample), and
    # not starved either.
    assert len(joints) <= 20 * elapsed_s + 2, f"{len(joints)} JointStates in {elapsed_s:.2f} s"
    assert len(joints) >= 10 * elapsed_s, f"{len(joints)} JointStates in {elapsed_s:.2f} s"

    controllers = [decode_controller(r.payload) for r in client.received["/ballscrew/controller_state"]]
    assert len(controllers) >= 0.95 * published, (len(controllers), published)
    assert {c.design_revision for c in controllers} == {7}
    errors = sorted(c.position_error_m for c in controllers)
    assert errors[-1] == pytest.approx(last * 1e-9)

    records = client.received.get("/ballscrew/design_record", [])
    assert len(records) >= 1, "the latched record published before the client is not re-sent"
    record = client.decoder("/ballscrew/design_record")(records[-1].payload)
    assert (record.revision, record.weight_preset) == (7, "case2")
    client.close()
    assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
    node.destroy_node()


@pytest.fixture(scope="module")
def design_graph(tmp_path_factory):
    """A design node and a controller in /ballscrew, and the bridge, for the parameter tests."""
    processes = NodeProcesses(tmp_path_factory.mktemp("live_view_parameters"))
    try:
        design = processes.start("design_node")
        controller = processes.start("controller_node")
        bridge, client = start_bridge(processes)
        # Ready when the bridge serves both nodes' parameters (it finds their namespace
        # from their topics, then the nodes on the graph).
        wanted = [f"{DESIGN}.weight.preset", f"{CONTROLLER}.gains_source"]
        deadline, answered = time.monotonic() + 40, {}
        while time.monotonic() < deadline and set(answered) != set(wanted):
            request = f"ready-{time.monotonic()}"
            client.get_parameters(wanted, request)
            answered = _answer(client, request)
            time.sleep(0.2)
        assert set(answered) == set(wanted), (answered, processes.log_text(bridge))
        yield processes, design, controller, bridge, client
        client.close()
    finally:
        processes.stop_all()


def _answer(client: FoxgloveClient, request_id: str, timeout_s: float = 15.0):
    assert client.pump(lambda: request_id in client.parameter_values, timeout_s=timeout_s), \
        f"no parameterValues for {request_id}"
    return {p["name"]: p["value"] for p in client.parameter_values[request_id]}


def _errors_since(client: FoxgloveClient, start: int):
    return [s["message"] for s in client.statuses[start:] if s["level"] == ERROR]


def test_parameters_of_design_node_and_controller_by_name(design_graph):
    processes, design, controller, bridge, client = design_graph
    # An empty request (what the Foxglove app sends first) lists every offered parameter.
    client.get_parameters([], "all")
    names = _answer(client, "all")
    assert f"{DESIGN}.weight.preset" in names, sorted(names)[:20]
    assert f"{CONTROLLER}.gains_source" in names, processes.log_text(bridge)
    assert f"{DESIGN}.design_json" not in names  # parameters.exclude_regex
    client.get_parameters([f"{DESIGN}.weight.preset", f"{DESIGN}.gamma_factor",
                           f"{CONTROLLER}.current_limit_a"], "some")
    values = _answer(client, "some")
    assert values[f"{DESIGN}.weight.preset"] == "case2"
    assert values[f"{DESIGN}.gamma_factor"] == pytest.approx(1.1)
    assert values[f"{CONTROLLER}.current_limit_a"] == pytest.approx(2.0)


def test_setting_weight_preset_gives_a_new_design_revision_on_the_ros_side(design_graph,
                                                                          rclpy_context):
    import rclpy
    from hls_interfaces.msg import DesignRecord

    processes, design, controller, bridge, client = design_graph
    node = rclpy.create_node("live_view_watcher", context=rclpy_context)
    records = []
    node.create_subscription(DesignRecord, f"{DESIGN.rsplit('/', 1)[0]}/design_record",
                             records.append, _latched())
    executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    def spin_until(predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.05)
        return predicate()

    assert spin_until(lambda: records, 30), processes.log_text(design)
    before = records[-1]
    client.set_parameters({f"{DESIGN}.weight.preset": "case1"}, "set-case1")
    assert _answer(client, "set-case1")[f"{DESIGN}.weight.preset"] == "case1"
    assert spin_until(lambda: records[-1].revision > before.revision, 15)
    assert records[-1].revision == before.revision + 1
    assert records[-1].weight_preset == "case1"
    # The client sees the same revision live, on the design_record channel.
    topic = "/ballscrew/design_record"
    client.pump(lambda: topic in client.channels, timeout_s=5)
    client.subscribe(topic)
    decode = client.decoder(topic)
    assert client.pump(lambda: any(decode(r.payload).revision == records[-1].revision
                                   for r in client.received.get(topic, [])), timeout_s=5)
    executor.remove_node(node)
    node.destroy_node()


@pytest.mark.parametrize("name, value, expected", [
    ("weight.preset", "case7", f"refused by {DESIGN}: "),
    ("gamma_factor", 0.5, f"refused by {DESIGN}: "),
    ("gamma_factor", "large", "must be a double, got 'large'"),
    ("no_such_parameter", 1.0, f"{DESIGN} has no parameter 'no_such_parameter'"),
], ids=["unknown-preset", "gamma-out-of-range", "wrong-type", "unknown-parameter"])
def test_a_refused_value_comes_back_to_the_client_as_an_error(design_graph, name, value,
                                                              expected):
    processes, design, controller, bridge, client = design_graph
    start = len(client.statuses)
    request = f"bad-{name}-{value}"
    client.get_parameters([f"{DESIGN}.{name}"], f"before-{request}")
    kept = _answer(client, f"before-{request}").get(f"{DESIGN}.{name}")
    client.set_parameters({f"{DESIGN}.{name}": value}, request)
    answer = _answer(client, request)
    assert client.pump(lambda: _errors_since(client, start), timeout_s=5), \
        "a refused value was answered without an error"
    errors = _errors_since(client, start)
    assert any(expected in message and f"{DESIGN}.{name}" in message for message in errors), errors
    assert answer.get(f"{DESIGN}.{name}") == kept  # the value in force is unchanged
