"""Bags: the recorder finds the definitions of hls_interfaces types in the installed share
directory, and a bag written with them reads back with rosbags alone (no registration)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.hls_interfaces.test_messages import filled

SHARE = Path(sys.prefix, "share", "hls_interfaces", "msg")


def _fresh_store():
    """A Jazzy typestore of the test's own: message_definition registers what it finds from
    share in the store it is given, and the process-wide one would then answer 'typestore'."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def test_the_recorder_default_lookup_finds_design_record_in_share():
    code = (
        "from hls_tools.bag.definitions import message_definition\n"
        "print(message_definition('hls_interfaces/msg/DesignRecord').source)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "share"


def test_design_record_definition_comes_from_share_with_all_its_dependencies():
    from hls_tools.bag.definitions import message_definition

    info = message_definition("hls_interfaces/msg/DesignRecord", _fresh_store())
    assert info.source == "share"
    sections = re.findall(r"^MSG: (\S+)$", info.msgdef, re.MULTILINE)
    assert {
        "hls_interfaces/StateSpace",
        "rcl_interfaces/Parameter",
        "rcl_interfaces/ParameterValue",
        "std_msgs/Header",
        "builtin_interfaces/Time",
    } <= set(sections)
    assert info.msgdef.startswith("uint32 SCHEMA_VERSION=1\n")
    assert "float64 discrete_closed_loop_max_abs_pole" in info.msgdef
    assert "string[] output_names" in info.msgdef  # StateSpace's own fields, not only its name
    # The hash is the one rosidl computed at build time (rosbag2 would write that one).
    hashes = json.loads((SHARE / "DesignRecord.json").read_text())["type_hashes"]
    assert info.rihs01 == next(
        h["hash_string"] for h in hashes if h["type_name"] == "hls_interfaces/msg/DesignRecord"
    )


def test_every_message_definition_hash_matches_rosidl():
    from hls_tools.bag.definitions import message_definition

    for path in sorted(SHARE.glob("*.msg")):
        msgtype = f"hls_interfaces/msg/{path.stem}"
        info = message_definition(msgtype, _fresh_store())
        assert info.source == "share", msgtype
        hashes = json.loads(path.with_suffix(".json").read_text())["type_hashes"]
        assert info.rihs01 == hashes[0]["hash_string"], msgtype


def _received_over_dds(context, message, topic: str) -> bytes:
    """``message`` as a raw subscription gets it (the recorder's bytes), through DDS.

    Not ``rclpy.serialization.serialize_message``: with the Jazzy wheels it returns the
    estimated size, which counts alignment after empty sequences that is never written, so
    its buffer ends in up to several uninitialised bytes and rosbags rejects it ("CDR message
    size mismatch"). What goes on the wire is the exact length.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node("hls_interfaces_bag_test", context=context)
    received = []
    node.create_subscription(type(message), topic, received.append, 10, raw=True)
    publisher = node.create_publisher(type(message), topic, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 10.0
    while not received and time.monotonic() < deadline:
        publisher.publish(message)
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    assert received, f"no {type(message).__name__} came back on {topic} within 10 s"
    return bytes(received[0])


@pytest.mark.ros
def test_a_bag_with_a_design_record_reads_back_with_rosbags_and_no_registration(tmp_path, rclpy_context):
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader

    from hls_interfaces.msg import DesignRecord
    from hls_tools.bag import BagWriter

    record = filled("DesignRecord")
    raw = _received_over_dds(rclpy_context, record, "/hls_interfaces_test/design_record")
    assert deserialize_message(raw, DesignRecord) == record
    bag = tmp_path / "bag"
    with BagWriter(bag, typestore=_fresh_store()) as writer:
        connection = writer.add_topic("/hls/design_record", "hls_interfaces/msg/DesignRecord")
        assert writer.definition("/hls/design_record").source == "share"
        writer.write(connection, 1_000, raw)
    with AnyReader([bag]) as reader:  # its default store knows no hls_interfaces type
        (conn,) = reader.connections
        assert conn.msgtype == "hls_interfaces/msg/DesignRecord"
        ((_, timestamp, data),) = list(reader.messages())
        decoded = reader.deserialize(data, conn.msgtype)
    assert timestamp == 1_000
    assert decoded.schema_version == record.schema_version
    assert decoded.revision == record.revision and decoded.weight_preset == record.weight_preset
    assert decoded.header.stamp.sec == 12 and decoded.header.frame_id == "table"
    assert list(decoded.controller.a) == list(record.controller.a)
    assert list(decoded.shaped_plant.input_names) == ["position_error_m"]
    assert [p.name for p in decoded.parameters] == [p.name for p in record.parameters]
    assert decoded.parameters[0].value.string_value == "case2"
    assert list(decoded.parameters[2].value.double_array_value) == [1.0, 2.5]
    assert list(decoded.hankel_singular_values) == list(record.hankel_singular_values)
    assert decoded.design_time_s == record.design_time_s


def test_an_action_feedback_definition_comes_from_the_action_file_with_rosidls_hash():
    """The feedback topic of a MoveTo server (``<axis>/move_to/_action/feedback``) is
    hls_interfaces/action/MoveTo_FeedbackMessage: a goal id and the .action's feedback."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from hls_tools.bag.definitions import hash_of_definition, message_definition

    msgtype = "hls_interfaces/action/MoveTo_FeedbackMessage"
    info = message_definition(msgtype, _fresh_store())
    assert info.source == "share"
    hashes = {
        h["type_name"]: h["hash_string"]
        for h in json.loads((SHARE.parent / "action" / "MoveTo.json").read_text())["type_hashes"]
    }
    assert info.rihs01 == hashes[msgtype]
    assert hash_of_definition(msgtype, info.msgdef) == info.rihs01  # what a reader recomputes
    assert re.findall(r"^MSG: (\S+)$", info.msgdef, re.MULTILINE) == [
        "hls_interfaces/action/MoveTo_Feedback",
        "unique_identifier_msgs/UUID",
    ]
    # Readable with no store but the text: every type it names is in it.
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(info.msgdef, msgtype))
    assert "state" in dict(store.fielddefs["hls_interfaces/action/MoveTo_Feedback"][1])
    for part in ("Goal", "Result", "Feedback"):
        name = f"hls_interfaces/action/MoveTo_{part}"
        assert message_definition(name, _fresh_store()).source == "share"
    assert message_definition("hls_interfaces/action/MoveTo_Nothing", _fresh_store()).source == "unknown"


@pytest.mark.ros
def test_a_recorded_move_to_feedback_decodes_with_rosbags(tmp_path, rclpy_context):
    from rosbags.highlevel import AnyReader

    from hls_interfaces.action import MoveTo
    from hls_tools.bag import BagWriter
    from hls_tools.recorder_node import _message_class

    msgtype = "hls_interfaces/action/MoveTo_FeedbackMessage"
    cls = _message_class(msgtype)
    assert cls is MoveTo.Impl.FeedbackMessage
    message = cls(
        feedback=MoveTo.Feedback(
            state=MoveTo.Feedback.SETTLING, position_m=0.05, reference_m=0.051, error_m=1e-3, elapsed_s=0.25
        )
    )
    message.goal_id.uuid = list(range(16))
    raw = _received_over_dds(rclpy_context, message, "/t/move_to/_action/feedback")
    bag = tmp_path / "bag"
    with BagWriter(bag, typestore=_fresh_store()) as writer:
        connection = writer.add_topic("/t/move_to/_action/feedback", msgtype)
        assert writer.definition("/t/move_to/_action/feedback").source == "share"
        writer.write(connection, 1, raw)
    with AnyReader([bag]) as reader:
        (connection,) = reader.connections
        ((_, _, data),) = list(reader.messages())
        decoded = reader.deserialize(data, connection.msgtype)
    assert decoded.feedback.state == MoveTo.Feedback.SETTLING and decoded.feedback.error_m == 1e-3
    assert list(decoded.goal_id.uuid) == list(range(16))
