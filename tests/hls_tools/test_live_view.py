"""The live view (``foxglove_bridge``) as the Foxglove app sees it, through a WebSocket client.

The client (``tests/hls_tools/foxglove_client.py``, ``websockets``) connects with the
``foxglove.sdk.v1`` subprotocol, checks the advertised channels and their ``ros2msg``
schemas (the text the recorder writes into MCAP), decodes the binary CDR frames with
rosbags from the advertised schema alone, measures what decimation lets through, and sets
design-node parameters through Foxglove parameter requests.
"""

from __future__ import annotations

import json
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

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def test_channels_schemas_decoding_and_decimation(node_processes, rclpy_context):
    """Three topics of one axis: the schemas are the bag's, JointState and ControllerState
    decode from the advertised schema alone, a 20 Hz limit holds a ~400 Hz topic to 20 Hz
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

    proc, client = start_bridge(
        node_processes, "max_rate_hz.joint_states:=20.0", "max_rate_hz.controller_state:=0.0"
    )
    topics = {
        "/ballscrew/joint_states": "sensor_msgs/msg/JointState",
        "/ballscrew/controller_state": "hls_interfaces/msg/ControllerState",
        "/ballscrew/design_record": "hls_interfaces/msg/DesignRecord",
    }
    assert client.pump(lambda: set(topics) <= set(client.channels), timeout_s=20), (
        f"advertised {sorted(client.channels)}\n" + node_processes.log_text(proc)
    )
    assert client.server_info["supportedEncodings"] == ["cdr"]
    assert "parameters" in client.server_info["capabilities"]
    for topic, msgtype in topics.items():
        channel = client.channels[topic]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == (
            "cdr",
            msgtype,
            "ros2msg",
        )
        assert channel["schema"] == message_definition(msgtype).msgdef  # what the bag holds
    # A rate-limited loop topic is subscribed only while a client looks at it; an unlimited
    # one from discovery on.
    assert wait_until(lambda: controller_state.get_subscription_count() >= 1, timeout=10)
    client.pump(timeout_s=0.3)
    assert joint_states.get_subscription_count() == 0
    client.subscribe(*topics)
    assert wait_until(
        lambda: joint_states.get_subscription_count() >= 1 and controller_state.get_subscription_count() >= 1,
        timeout=10,
    )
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
    assert client.pump(
        lambda: any(
            abs(decode_joint(r.payload).position[0] - last * 1e-6) < 1e-12
            for r in client.received.get("/ballscrew/joint_states", [])
        ),
        timeout_s=3.0,
    ), "the last sample of a burst was held back"
    client.pump(
        lambda: len(client.received.get("/ballscrew/controller_state", [])) >= published, timeout_s=3.0
    )
    rate_hz = published / elapsed_s
    assert rate_hz > 100, f"the publisher managed only {rate_hz:.0f} Hz"  # 5x the limit

    joints = client.received["/ballscrew/joint_states"]
    decoded = [decode_joint(r.payload) for r in joints]
    assert all(list(m.name) == ["ballscrew"] for m in decoded)
    positions = [m.position[0] for m in decoded]
    assert positions == sorted(positions) and len(set(positions)) == len(positions)
    # The log time is the header stamp: a live graph and a bag share one timeline.
    assert all(
        r.log_time_ns == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        for r, m in zip(joints, decoded)
    )
    # At most 20 Hz (+1 for the re-send at subscription, +1 for the trailing sample), and
    # not starved either.
    assert len(joints) <= 20 * elapsed_s + 2, f"{len(joints)} JointStates in {elapsed_s:.2f} s"
    assert len(joints) >= 10 * elapsed_s, f"{len(joints)} JointStates in {elapsed_s:.2f} s"

    controllers = [decode_controller(r.payload) for r in client.received["/ballscrew/controller_state"]]
    assert len(controllers) >= 0.9 * published, (len(controllers), published)
    assert {c.design_revision for c in controllers} == {7}
    errors = sorted(c.position_error_m for c in controllers)
    assert errors[-1] == pytest.approx(last * 1e-9)

    records = client.received.get("/ballscrew/design_record", [])
    assert len(records) >= 1, "the latched record published before the client is not re-sent"
    record = client.decoder("/ballscrew/design_record")(records[-1].payload)
    assert (record.revision, record.weight_preset) == (7, "case2")
    client.close()
    assert wait_until(lambda: joint_states.get_subscription_count() == 0, timeout=10), (
        "the bridge kept its subscription to a loop topic after the last client left"
    )
    assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
    node.destroy_node()


@pytest.fixture(scope="module")
def design_graph(tmp_path_factory):
    """A design node and a controller in /ballscrew, and the bridge, for the parameter tests."""
    processes = NodeProcesses(tmp_path_factory.mktemp("live_view_parameters"))
    try:
        design = processes.start("design_node")
        controller = processes.start("controller_node")
        bridge, client = start_bridge(processes, "parameters.allow_set:=true")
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
    assert client.pump(lambda: request_id in client.parameter_values, timeout_s=timeout_s), (
        f"no parameterValues for {request_id}"
    )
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
    client.get_parameters(
        [f"{DESIGN}.weight.preset", f"{DESIGN}.gamma_factor", f"{CONTROLLER}.current_limit_a"], "some"
    )
    values = _answer(client, "some")
    assert values[f"{DESIGN}.weight.preset"] == "case2"
    assert values[f"{DESIGN}.gamma_factor"] == pytest.approx(1.1)
    assert values[f"{CONTROLLER}.current_limit_a"] == pytest.approx(2.0)


def test_setting_weight_preset_gives_a_new_design_revision_on_the_ros_side(design_graph, rclpy_context):
    import rclpy
    from hls_interfaces.msg import DesignRecord

    processes, design, controller, bridge, client = design_graph
    node = rclpy.create_node("live_view_watcher", context=rclpy_context)
    records = []
    node.create_subscription(
        DesignRecord, f"{DESIGN.rsplit('/', 1)[0]}/design_record", records.append, _latched()
    )
    executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    def spin_until(predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.05)
        return predicate()

    assert spin_until(lambda: records, 30), processes.log_text(design)
    before = records[-1]
    # A client that subscribed to parameter updates is told the new revision unasked.
    client.ws.send(
        json.dumps({"op": "subscribeParameterUpdates", "parameterNames": [f"{DESIGN}.design_revision"]})
    )
    client.pump(timeout_s=0.3)
    client.set_parameters({f"{DESIGN}.weight.preset": "case1"}, "set-case1")
    assert _answer(client, "set-case1")[f"{DESIGN}.weight.preset"] == "case1"
    assert spin_until(lambda: records[-1].revision > before.revision, 15)
    assert records[-1].revision == before.revision + 1
    assert records[-1].weight_preset == "case1"
    assert client.pump(
        lambda: any(
            p["name"] == f"{DESIGN}.design_revision" and p["value"] == records[-1].revision
            for p in client.parameter_values.get("", [])
        ),
        timeout_s=5,
    ), client.parameter_values.get("")
    # The client sees the same revision live, on the design_record channel.
    topic = "/ballscrew/design_record"
    client.pump(lambda: topic in client.channels, timeout_s=5)
    client.subscribe(topic)
    decode = client.decoder(topic)
    assert client.pump(
        lambda: any(
            decode(r.payload).revision == records[-1].revision for r in client.received.get(topic, [])
        ),
        timeout_s=5,
    )
    executor.remove_node(node)
    node.destroy_node()


@pytest.mark.parametrize(
    "name, value, expected",
    [
        ("weight.preset", "case7", f"refused by {DESIGN}: "),
        ("gamma_factor", 0.5, f"refused by {DESIGN}: "),
        ("gamma_factor", "large", "must be a double, got 'large'"),
        ("no_such_parameter", 1.0, f"{DESIGN} has no parameter 'no_such_parameter'"),
    ],
    ids=["unknown-preset", "gamma-out-of-range", "wrong-type", "unknown-parameter"],
)
def test_a_refused_value_comes_back_to_the_client_as_an_error(design_graph, name, value, expected):
    processes, design, controller, bridge, client = design_graph
    start = len(client.statuses)
    request = f"bad-{name}-{value}"
    client.get_parameters([f"{DESIGN}.{name}"], f"before-{request}")
    kept = _answer(client, f"before-{request}").get(f"{DESIGN}.{name}")
    client.set_parameters({f"{DESIGN}.{name}": value}, request)
    answer = _answer(client, request)
    assert client.pump(lambda: _errors_since(client, start), timeout_s=5), (
        "a refused value was answered without an error"
    )
    errors = _errors_since(client, start)
    assert any(expected in message and f"{DESIGN}.{name}" in message for message in errors), errors
    assert answer.get(f"{DESIGN}.{name}") == kept  # the value in force is unchanged


def test_the_shipped_layout_plots_fields_by_name_of_the_topics_of_a_bag_and_the_live_view():
    """The layout file is the generator's output; each series is ``<topic>.<field>`` of a
    topic that a recorded bag holds with the type the live view advertises (its schema is
    the bag's definition), placed in time by the header stamp: it opens the same way live
    and from a bag."""
    from pathlib import Path

    from hls_common.ament import package_config
    from hls_tools.bag import jazzy_typestore, message_definition
    from hls_tools.bag.reader import read_bag_metadata
    from hls_tools.live.cdr_stamp import starts_with_header
    from hls_tools.live.layout import layout_json, series_paths

    shipped = package_config("hls_tools", "foxglove_layout.json").read_text()
    assert shipped == layout_json(), "regenerate: python -m hls_tools.live.layout > FILE"
    bag = Path(__file__).resolve().parents[1] / "data" / "golden" / "case2_step" / "bag"
    bag_types = read_bag_metadata(bag).message_types
    paths = [path for _title, series in series_paths() for path, _label in series]
    assert len(paths) >= 10
    assert "/ballscrew/controller_state.position_error_m" in paths
    store = jazzy_typestore()
    for path in paths:
        assert f'"value": "{path}"' in shipped
        topic, _, field_path = path.partition(".")
        msgtype = bag_types[topic]
        definition = message_definition(msgtype)  # what the bag and the live view both carry
        assert definition.source != "unknown"
        fields = dict(store.fielddefs[msgtype][1])
        assert field_path.split("[")[0] in fields, (path, sorted(fields))
        assert starts_with_header(msgtype, store), f"{topic} has no header stamp to plot by"
    assert shipped.count('"timestampMethod": "headerStamp"') == len(paths)


def test_decimator_sends_at_most_one_sample_per_period_counted_from_the_send():
    from hls_tools.live.decimator import Decimator

    decimator = Decimator(50.0)  # 20 ms
    assert decimator.limited and decimator.due(0.0)
    sent = []
    now = 0.0
    while now < 1.0:  # polled every 2.5 ms, a new sample every time
        if decimator.due(now):
            decimator.mark_sent(now)
            sent.append(now)
        now += 0.0025
    gaps = [b - a for a, b in zip(sent, sent[1:])]
    assert min(gaps) >= 0.02 - 1e-9 and 45 <= len(sent) <= 50
    late = Decimator(50.0)
    late.mark_sent(0.0)
    late.mark_sent(0.5)  # a late poll: the next slot is 20 ms after it, not earlier
    assert not late.due(0.51) and late.due(0.52)
    assert not Decimator(0.0).limited and Decimator(0.0).due(-1e9)
    with pytest.raises(ValueError, match="max_rate_hz"):
        Decimator(-1.0)


def test_parameter_names_and_values_between_foxglove_and_ros():
    from hls_tools.live import parameter_names as names

    assert names.split_name("/ballscrew/design_node.weight.preset") == (
        "/ballscrew/design_node",
        "weight.preset",
    )
    assert (
        names.qualified_name("/x/hls_controller", "feedforward.enabled")
        == "/x/hls_controller.feedforward.enabled"
    )
    for bad in ("design_node.gamma_factor", "/ballscrew/design_node", "/.x"):
        with pytest.raises(ValueError, match="/<namespace>/<node>.<parameter>"):
            names.split_name(bad)
    # JSON cannot tell 1.0 from 1: the ROS type decides.
    assert names.ros_value("n", names.DOUBLE, 2).double_value == 2.0
    assert names.ros_value("n", names.DOUBLE_ARRAY, [1, 2.5]).double_array_value.tolist() == [1.0, 2.5]
    assert names.native_value(names.ros_value("n", names.STRING, "case1")) == "case1"
    with pytest.raises(ValueError, match="n: must be an integer, got 2.5"):
        names.ros_value("n", names.INTEGER, 2.5)
    with pytest.raises(ValueError, match="must be a bool"):
        names.ros_value("n", names.BOOL, 1)
    with pytest.raises(ValueError, match="must be a double"):
        names.ros_value("n", names.DOUBLE, float("nan"))


def test_a_node_that_does_not_answer_is_an_error_and_does_not_stall_the_data(node_processes, rclpy_context):
    """A design node whose parameter services never answer (a node nobody spins): the
    request ends after parameters.timeout_s with an error to the client, and messages keep
    flowing meanwhile (the SDK thread waits, the executor does not)."""
    import rclpy
    from std_msgs.msg import Float64

    stuck = rclpy.create_node("design_node", namespace="/slow", context=rclpy_context)
    node = rclpy.create_node("live_view_publisher", namespace="/slow", context=rclpy_context)
    reference = node.create_publisher(Float64, "reference", 10)
    proc, client = start_bridge(node_processes, "parameters.timeout_s:=1.0")
    assert client.pump(lambda: "/slow/reference" in client.channels, timeout_s=20), node_processes.log_text(
        proc
    )
    client.subscribe("/slow/reference")
    assert wait_until(lambda: reference.get_subscription_count() >= 1, timeout=10)
    # The bridge offers the node once it is on the graph (its discovery runs every 0.1 s).
    assert wait_until(
        lambda: "parameters of /slow/design_node offered" in node_processes.log_text(proc), timeout=10
    ), node_processes.log_text(proc)
    # Data flows before the request: a publisher that sees the bridge's reader may still drop
    # messages until the reader has matched it too (discovery is not symmetric under load).
    flowing_deadline = time.monotonic() + 10
    while not client.received.get("/slow/reference") and time.monotonic() < flowing_deadline:
        reference.publish(Float64(data=1.0))
        client.pump(timeout_s=0.05)
    assert client.received.get("/slow/reference"), node_processes.log_text(proc)
    start = len(client.statuses)
    asked = time.monotonic()
    client.get_parameters(["/slow/design_node.gamma_factor"], "stuck")
    received_while_waiting = 0
    while "stuck" not in client.parameter_values and time.monotonic() - asked < 10:
        reference.publish(Float64(data=1.0))
        before = len(client.received.get("/slow/reference", []))
        client.pump(timeout_s=0.05)
        received_while_waiting += len(client.received.get("/slow/reference", [])) - before
    waited_s = time.monotonic() - asked
    assert "stuck" in client.parameter_values and client.parameter_values["stuck"] == []
    assert 0.9 <= waited_s < 5.0, waited_s
    assert received_while_waiting >= 5, "the data stalled while a parameter request waited"
    assert any(
        "/slow/design_node: no answer to GetParameters within 1 s" in message
        for message in _errors_since(client, start)
    ), client.statuses[start:]
    client.close()
    stuck.destroy_node()
    node.destroy_node()


def test_by_default_a_client_can_neither_set_parameters_nor_publish(node_processes, rclpy_context):
    """The live view's defaults (127.0.0.1): a set request is answered with the value in
    force and an error; client publishing is not offered. Allowed, a client may publish on
    the references only, never on current_command."""
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    from hls_common.qos import DATA_QOS
    from hls_tools.live.config import default_params

    assert default_params()["host"] == "127.0.0.1"
    # In a namespace of its own: the module's design graph may still run in /ballscrew.
    design = node_processes.start("design_node", ["--ros-args", "-r", "__ns:=/fx"])
    proc, client = start_bridge(node_processes)
    assert client.pump(lambda: client.server_info, timeout_s=5)
    assert "clientPublish" not in client.server_info["capabilities"]
    name = "/fx/design_node.weight.preset"
    deadline, kept = time.monotonic() + 40, {}
    while time.monotonic() < deadline and name not in kept:
        request = f"before-{time.monotonic()}"
        client.get_parameters([name], request)
        kept = _answer(client, request)
        time.sleep(0.2)
    start = len(client.statuses)
    client.set_parameters({name: "case1"}, "refused")
    assert _answer(client, "refused")[name] == kept[name] == "case2"
    assert client.pump(
        lambda: any("setting parameters from Foxglove is off" in m for m in _errors_since(client, start)),
        timeout_s=5,
    )
    client.close()
    assert node_processes.stop(proc) == 0
    assert node_processes.stop(design) == 0

    proc, client = start_bridge(node_processes, "client_publish.allow:=true")
    assert client.pump(lambda: client.server_info, timeout_s=5)
    assert "clientPublish" in client.server_info["capabilities"]
    node = __import__("rclpy").create_node("publish_probe", context=rclpy_context)
    received = []
    node.create_subscription(Float64, "/fx/reference", received.append, DATA_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    start = len(client.statuses)
    client.advertise_client_channel(7, "/fx/current_command", "hls_interfaces/msg/CurrentCommand")
    assert client.pump(
        lambda: any(
            "client publishing on /fx/current_command refused" in m for m in _errors_since(client, start)
        ),
        timeout_s=5,
    )
    client.advertise_client_channel(8, "/fx/reference", "std_msgs/msg/Float64")
    payload = bytes(__import__("rclpy.serialization", fromlist=["x"]).serialize_message(Float64(data=0.0505)))
    deadline = time.monotonic() + 20
    while not received and time.monotonic() < deadline:
        client.publish(8, payload)
        client.pump(timeout_s=0.1)
        executor.spin_once(timeout_sec=0.1)
    assert received and received[0].data == 0.0505
    assert "client publishes on /fx/reference" in node_processes.log_text(proc)
    client.close()
    executor.shutdown()
    node.destroy_node()
    assert node_processes.stop(proc) == 0


def test_observation_in_batches_is_served_as_its_per_step_channel(node_processes, rclpy_context):
    """A simulator with observation_batch_steps > 1 sends true_state_batch: the view still
    has /ballscrew/true_state, of PlantState, and each batch gives its newest sample there,
    stamped with that sample's stamp."""
    import rclpy
    from hls_interfaces.msg import ObservationBatch, PlantState

    from hls_common.observation_batch import ObservationBatcher
    from hls_common.qos import DATA_QOS
    from hls_tools.bag import message_definition

    node = rclpy.create_node("live_view_batches", namespace="/ballscrew", context=rclpy_context)
    batches = node.create_publisher(ObservationBatch, "true_state_batch", DATA_QOS)
    proc, client = start_bridge(node_processes, "max_rate_hz.true_state:=0.0")
    topic = "/ballscrew/true_state"
    assert client.pump(lambda: topic in client.channels, timeout_s=20), (
        f"advertised {sorted(client.channels)}\n" + node_processes.log_text(proc)
    )
    assert "/ballscrew/true_state_batch" not in client.channels
    channel = client.channels[topic]
    assert channel["schemaName"] == "hls_interfaces/msg/PlantState"
    assert channel["schema"] == message_definition("hls_interfaces/msg/PlantState").msgdef
    client.subscribe(topic)
    assert wait_until(lambda: batches.get_subscription_count() >= 1, timeout=10)
    client.pump(timeout_s=0.3)

    batcher = ObservationBatcher(ObservationBatch, PlantState, "hls_interfaces/msg/PlantState", 50, "")
    newest = []
    for k in range(500):
        sample = PlantState(position_m=0.05 + k * 1e-7, stuck=k % 3 == 0, stale_commands=k)
        stamp_ns = k * 100_000
        if batcher.append(stamp_ns, sample):
            batches.publish(batcher.take())
            newest.append((stamp_ns, sample))
            client.pump(timeout_s=0.02)
    assert client.pump(lambda: len(client.received.get(topic, [])) >= len(newest), timeout_s=5.0), (
        len(client.received.get(topic, [])),
        node_processes.log_text(proc),
    )
    decode = client.decoder(topic)
    got = [(r.log_time_ns, decode(r.payload)) for r in client.received[topic]]
    assert [t for t, _ in got] == [t for t, _ in newest]  # the log time is the sample's stamp
    for (_, received), (stamp_ns, sent) in zip(got, newest):
        assert received.position_m == sent.position_m
        assert (received.stuck, received.stale_commands) == (sent.stuck, sent.stale_commands)
        assert received.header.stamp.sec * 1_000_000_000 + received.header.stamp.nanosec == stamp_ns
    client.close()
    assert node_processes.stop(proc) == 0, node_processes.log_text(proc)
    node.destroy_node()
