"""read_loop_samples: a drive loop's ``loop_samples`` in a bag, every period in order.

The messages are serialised by rclpy's C type support (hls_interfaces/LoopSamples, as the
controller node publishes them) and written with the suite's BagWriter; nothing starts DDS.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pytest

from hls_tools.bag import LOOP_SAMPLE_COLUMNS, BagError, BagWriter, read_loop_samples

TOPIC = "/ballscrew/loop_samples"
PERIOD_S = 1.0e-4


def _message(periods: Sequence[int], missed: int, period_s: float = PERIOD_S):
    from hls_interfaces.msg import LoopSamples

    k = np.asarray(periods, dtype=np.float64)
    msg = LoopSamples(period_s=period_s, joint_name="ballscrew_joint", missed_periods=missed)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 500_000_000
    msg.period = [int(p) for p in periods]
    for index, name in enumerate(LOOP_SAMPLE_COLUMNS):
        if name.endswith("_ns"):
            setattr(msg, name, [int(1000 * index + p) for p in periods])
        elif name == "design_revision":
            setattr(msg, name, [3] * len(periods))
        else:
            setattr(msg, name, list(1.0e-6 * k + index))
    return msg


def _bag(path: Path, messages) -> Path:
    from rclpy.serialization import serialize_message

    with BagWriter(path) as writer:
        connection = writer.add_topic(TOPIC, "hls_interfaces/msg/LoopSamples")
        for index, msg in enumerate(messages):
            writer.write(connection, 1_000_000 * (index + 1), serialize_message(msg))
    return path


def test_every_period_of_every_message_in_order_with_the_skipped_ones_as_gaps(tmp_path):
    bag = _bag(
        tmp_path / "drive", [_message(range(0, 4), 0), _message([4, 5, 6], 0), _message([8, 9], 1)]
    )  # period 7 skipped by the loop
    data = read_loop_samples(bag)
    assert data.messages == 3 and data.missed_periods == 1
    assert data.period.tolist() == [0, 1, 2, 3, 4, 5, 6, 8, 9]
    assert data.period_s == PERIOD_S and data.joint_name == "ballscrew_joint"
    assert data.start_stamp_s == 12.5
    np.testing.assert_allclose(data.due_time_s, 12.5 + data.period * PERIOD_S, rtol=0, atol=1e-12)
    k = data.period.astype(np.float64)
    np.testing.assert_array_equal(data.columns["position_m"], 1.0e-6 * k)
    np.testing.assert_array_equal(data.columns["command_a"], 1.0e-6 * k + 5)
    assert data.columns["reaction_latency_ns"].dtype == np.uint32
    assert data.columns["reaction_latency_ns"].tolist() == [10_000 + p for p in data.period]
    assert data.columns["design_revision"].tolist() == [3] * 9
    assert set(data.columns) == set(LOOP_SAMPLE_COLUMNS)


def test_repeated_or_reordered_periods_and_a_changed_period_are_refused(tmp_path):
    with pytest.raises(BagError, match="period 3 follows 3: messages out of order or repeated"):
        read_loop_samples(_bag(tmp_path / "repeated", [_message([0, 1, 2, 3], 0), _message([3, 4], 0)]))
    with pytest.raises(BagError, match="changes its period_s"):
        read_loop_samples(
            _bag(tmp_path / "changed", [_message([0, 1], 0), _message([2, 3], 0, period_s=2e-4)])
        )


def test_a_bag_without_loop_samples_is_refused_by_name(tmp_path):
    with BagWriter(tmp_path / "lockstep") as writer:
        writer.add_topic("/ballscrew/joint_states", "sensor_msgs/msg/JointState")
    with pytest.raises(BagError, match="has no /ballscrew/loop_samples messages"):
        read_loop_samples(tmp_path / "lockstep")


def test_the_reader_the_loop_and_the_message_name_the_same_columns():
    """Three lists of one message's arrays: the .msg (rosidl's fields), the loop's ring
    (SAMPLE_FIELDS, with dtypes) and what the reader returns (LOOP_SAMPLE_COLUMNS)."""
    from hls_controller.realtime_loop import SAMPLE_FIELDS
    from hls_interfaces.msg import LoopSamples

    arrays = [
        name
        for name, kind in LoopSamples.get_fields_and_field_types().items()
        if kind.startswith("sequence<")
    ]
    assert arrays == ["period", *LOOP_SAMPLE_COLUMNS] == list(SAMPLE_FIELDS)
