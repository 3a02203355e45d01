"""ObservationBatcher: a batch holds every sample exactly, and the recorder's sample count
reads the serialised batch as rclpy sends it (no DDS)."""

from __future__ import annotations

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from hls_common.observation_batch import (
    MAX_BATCH_STEPS,
    ObservationBatcher,
    batch_topic,
    sample_count,
    sample_fields,
    sample_message,
)
from hls_interfaces.msg import ControllerState, DriveState, ObservationBatch, PlantState


def _plant_state(k: int) -> PlantState:
    msg = PlantState()
    msg.position_m = 0.05 + k * 1.0e-7 + 1.0e-17  # digits a float32 or a rounding would lose
    msg.velocity_m_s = -k * 3.3e-5
    msg.friction_force_n = 80.0 + k / 7.0
    msg.stuck = k % 2 == 0
    msg.stale_commands = 4_000_000_000 - k  # near the top of a uint32
    return msg


def test_a_batch_holds_each_sample_exactly_in_order_and_then_starts_afresh():
    batcher = ObservationBatcher(ObservationBatch, PlantState, "hls_interfaces/msg/PlantState", 3, "table")
    samples = [_plant_state(k) for k in range(5)]
    stamps = [10_000_000_000 + k * 100_000 for k in range(5)]
    assert [batcher.append(stamp, msg) for stamp, msg in zip(stamps[:3], samples[:3])] == [False, False, True]
    batch = deserialize_message(serialize_message(batcher.take()), ObservationBatch)
    assert len(batcher) == 0 and batcher.take() is None
    assert batch.sample_type == "hls_interfaces/msg/PlantState"
    assert batch.header.frame_id == "table"
    assert (batch.header.stamp.sec, batch.header.stamp.nanosec) == (10, 0)
    assert list(batch.stamp_ns) == stamps[:3]
    fields = list(batch.fields)
    assert fields == list(sample_fields(PlantState)) and "header" not in fields
    rows = [list(batch.values[k * len(fields) : (k + 1) * len(fields)]) for k in range(3)]
    for row, msg in zip(rows, samples[:3]):
        assert row == [float(getattr(msg, name)) for name in fields]  # bit for bit
    # A partial batch (the timer's, or a stop's) holds what came since.
    batcher.append(stamps[3], samples[3])
    tail = batcher.take()
    assert list(tail.stamp_ns) == [stamps[3]] and len(tail.values) == len(fields)
    assert batcher.published_samples == 4


def test_the_sample_count_is_read_from_the_serialised_batch():
    batcher = ObservationBatcher(
        ObservationBatch, ControllerState, "hls_interfaces/msg/ControllerState", 1000, ""
    )
    for k in range(257):
        batcher.append(k * 100_000, ControllerState(command_a=k * 0.01))
    assert sample_count(serialize_message(batcher.take())) == 257
    assert sample_count(serialize_message(ObservationBatch())) == 0


def test_only_flat_messages_batch_and_the_size_is_bounded():
    with pytest.raises(TypeError, match="DriveState.joint_name is a string"):
        sample_fields(DriveState)
    for steps in (1, MAX_BATCH_STEPS + 1):
        with pytest.raises(ValueError, match="observation_batch_steps"):
            ObservationBatcher(ObservationBatch, PlantState, "hls_interfaces/msg/PlantState", steps, "")
    assert batch_topic("/x/true_state") == "/x/true_state_batch"


def test_a_sample_of_a_batch_is_the_message_that_went_in():
    batcher = ObservationBatcher(ObservationBatch, PlantState, "hls_interfaces/msg/PlantState", 10, "table")
    samples = [_plant_state(k) for k in range(4)]
    for k, msg in enumerate(samples):
        batcher.append(1_000_000_007 + k, msg)
    batch = deserialize_message(serialize_message(batcher.take()), ObservationBatch)
    for k, msg in enumerate(samples):
        msg.header.frame_id = "table"
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 7 + k
        out = sample_message(batch, k, PlantState)
        assert serialize_message(out) == serialize_message(msg)  # every field, of its own type
    with pytest.raises(ValueError, match="no field 'reference_m'"):
        sample_message(batch, 0, ControllerState)
