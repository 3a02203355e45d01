"""Observation batches: the per-step samples of a flat message, sent N at a time.

In lockstep a step needs two messages, the measurement and the command. Everything else a
step publishes (``true_state``, ``controller_state``) is observation: it is read by the
recorder and the live view, never by the loop, yet each message costs its publication, the
executor's take at every subscriber and a bag write. A node with
``observation_batch_steps`` N > 1 collects those samples instead and publishes them as one
``hls_interfaces/ObservationBatch`` on ``<topic>_batch`` (:func:`batch_topic`) every N steps:
a step then sends the loop's two messages and ``/clock``, and N samples cost one publication.

A batch is lossless: sample k of a batch is the message that would have gone out alone,

    stamp_ns[k]              = its header stamp [ns],
    values[k * F + j]        = its field fields[j] (F fields besides the header),

each value a float64, which holds the messages' float64, bool (0/1), uint32 and int64 fields
(exact below 2**53) exactly. The bag holds the batches as they were sent; the suite's bag
reader (``hls_tools.bag.read_bag``) reads a ``<topic>_batch`` channel as the per-step
``<topic>`` it stands for, so that reports, replays and regression tests see one series
either way.

:class:`ObservationBatcher` is what a node fills per step and publishes when
:meth:`~ObservationBatcher.append` says the batch is full (and at the latest every
:data:`FLUSH_PERIOD_S`, so that a run's last samples reach the recorder before it stops);
:class:`ObservationPublisher` is a node's observation topic, per step or batched as its
parameter asks; :func:`sample_count` is how the recorder counts samples without deserialising.
"""

from __future__ import annotations

import array
import struct
from typing import Any, Callable, Optional, Tuple

import numpy as np

from . import topics

__all__ = [
    "BATCHABLE_TOPICS",
    "BATCH_SUFFIX",
    "FLUSH_PERIOD_S",
    "MAX_BATCH_STEPS",
    "OBSERVATION_BATCH_TYPE",
    "ObservationBatcher",
    "ObservationPublisher",
    "batch_topic",
    "sample_count",
    "sample_fields",
    "sample_message",
]

#: The per-step observation topics a node may send in batches (relative names), and the
#: message type of their samples.
BATCHABLE_TOPICS = {
    topics.PLANT_STATE: "hls_interfaces/msg/PlantState",
    topics.CONTROLLER_STATE: "hls_interfaces/msg/ControllerState",
}
#: A batch of the per-step topic ``t`` goes out on ``t + BATCH_SUFFIX``.
BATCH_SUFFIX = "_batch"
#: The message type of every batch topic (rosbags' and the recorder's name for it).
OBSERVATION_BATCH_TYPE = "hls_interfaces/msg/ObservationBatch"
#: Wall time after which a node publishes the samples it holds even if the batch is not full
#: [s]: a run's tail reaches the recorder before the run is stopped, and a live view lags by
#: at most this much.
FLUSH_PERIOD_S = 0.1
#: The largest ``observation_batch_steps`` (one batch of ``controller_state`` is then about
#: 1.3 MB of values).
MAX_BATCH_STEPS = 10_000
_INTEGER_TYPES = ("uint32", "int32", "uint16", "int16", "uint8", "int8", "int64")
#: ``stamp_ns`` is the message's first field: its sequence length, a uint32, follows the
#: 4-byte CDR encapsulation header.
_COUNT_OFFSET = 4
_LITTLE_ENDIAN_IDS = (0x0001, 0x0003)  # CDR_LE, PL_CDR_LE


def batch_topic(topic: str) -> str:
    """``'true_state'`` -> ``'true_state_batch'`` (relative or absolute names alike)."""
    return topic + BATCH_SUFFIX


class ObservationPublisher:
    """A node's per-step observation topic: each sample published at once, or held and
    published in batches of ``steps`` on :func:`batch_topic` of the topic.

    Parameters
    ----------
    node : rclpy.node.Node
    sample_class : type
        The per-step message (``PlantState``, ``ControllerState``).
    topic : str
        Its per-step topic (``true_state``).
    steps : int
        ``observation_batch_steps``: 1 publishes every sample on ``topic`` as it comes.
    qos : rclpy.qos.QoSProfile
    clock : rclpy.clock.Clock
        A steady clock (sim time stops with the loop): what is held goes out every
        :data:`FLUSH_PERIOD_S` of it.

    Attributes
    ----------
    publisher : rclpy.publisher.Publisher
        Of ``sample_class`` on ``topic``, or of ``ObservationBatch`` on its batch topic.
    batcher : ObservationBatcher or None
        None when ``steps`` is 1.
    """

    def __init__(self, node: Any, sample_class: Any, topic: str, steps: int, qos: Any, clock: Any) -> None:
        self.batcher: Optional[ObservationBatcher] = None
        #: ``publish(sample)``: send a filled message (the caller may reuse it), at once or
        #: in the next batch, which goes out when it is full.
        self.publish: Callable[[Any], None]
        if steps <= 1:
            self.publisher = node.create_publisher(sample_class, topic, qos)
            self.publish = self.publisher.publish  # per step: nothing between the node and rclpy
            return
        from hls_interfaces.msg import ObservationBatch

        package = sample_class.__module__.split(".")[0]
        self.batcher = ObservationBatcher(
            ObservationBatch, sample_class, f"{package}/msg/{sample_class.__name__}", steps, ""
        )
        self.publisher = node.create_publisher(ObservationBatch, batch_topic(topic), qos)
        self.publish = self._hold
        node.create_timer(FLUSH_PERIOD_S, self.flush, clock=clock)

    def _hold(self, sample: Any) -> None:
        """Hold ``sample`` in the batch; publish the batch when it is full."""
        stamp = sample.header.stamp
        assert self.batcher is not None, "batched: there is a batcher"
        if self.batcher.append(stamp.sec * 1_000_000_000 + stamp.nanosec, sample):
            self.flush()

    def flush(self) -> None:
        """Publish the samples held, if any (a timer, the finish and a stop call it)."""
        batch = self.batcher.take() if self.batcher is not None else None
        if batch is not None:
            self.publisher.publish(batch)


def sample_fields(sample_class: Any) -> Tuple[str, ...]:
    """The fields of a flat message class besides ``header``, in ``.msg`` order.

    Raises
    ------
    TypeError
        A field is not a scalar a float64 holds (a string, an array, a nested message).
    """
    fields = []
    for name, kind in sample_class.get_fields_and_field_types().items():
        if name == "header":
            continue
        if kind not in ("double", "float", "boolean", *_INTEGER_TYPES):
            raise TypeError(f"{sample_class.__name__}.{name} is a {kind}: a batch holds scalars only")
        fields.append(name)
    return tuple(fields)


def sample_message(batch: Any, index: int, sample_class: Any) -> Any:
    """Sample ``index`` of ``batch`` (an ``ObservationBatch`` message) as the per-step message
    it stands for: a new ``sample_class`` with its header and fields, each of its own type.

    Raises
    ------
    ValueError
        The batch is of another type, or lacks a field of ``sample_class``.
    """
    kinds = sample_class.get_fields_and_field_types()
    fields = list(batch.fields)
    missing = [name for name in kinds if name != "header" and name not in fields]
    if missing:
        raise ValueError(f"the batch of {batch.sample_type!r} has no field {missing[0]!r}")
    width = len(fields)
    row = batch.values[index * width : (index + 1) * width]
    sample = sample_class()
    sample.header.frame_id = batch.header.frame_id
    sample.header.stamp.sec, sample.header.stamp.nanosec = divmod(int(batch.stamp_ns[index]), 1_000_000_000)
    for name, value in zip(fields, row):
        kind = kinds.get(name)
        if kind == "boolean":
            setattr(sample, name, value != 0.0)
        elif kind in _INTEGER_TYPES:
            setattr(sample, name, int(value))
        elif kind is not None:
            setattr(sample, name, float(value))
    return sample


def sample_count(cdr: bytes) -> int:
    """Samples in a serialised ``ObservationBatch`` (the length of ``stamp_ns``).

    Parameters
    ----------
    cdr : bytes
        The message as the recorder takes it (``raw=True``), with its encapsulation header.
    """
    representation = int.from_bytes(cdr[:2], "big")
    order = "<" if representation in _LITTLE_ENDIAN_IDS else ">"
    return struct.unpack_from(f"{order}I", cdr, _COUNT_OFFSET)[0]


class ObservationBatcher:
    """The samples of one per-step message since the last batch, and the batch message.

    Parameters
    ----------
    batch_class : type
        ``hls_interfaces.msg.ObservationBatch`` (passed in, so that this module imports no
        generated code).
    sample_class : type
        The per-step message (``PlantState``, ``ControllerState``): a header and scalars.
    sample_type : str
        Its ROS name, ``'hls_interfaces/msg/PlantState'``.
    steps : int
        Samples per batch, ``observation_batch_steps``, 2 .. :data:`MAX_BATCH_STEPS`.
    frame_id : str
        The samples' ``header.frame_id``.
    """

    def __init__(
        self, batch_class: Any, sample_class: Any, sample_type: str, steps: int, frame_id: str
    ) -> None:
        if not 2 <= int(steps) <= MAX_BATCH_STEPS:
            raise ValueError(
                f"observation_batch_steps must be in [2, {MAX_BATCH_STEPS}] to batch, got {steps}"
            )
        self.fields: Tuple[str, ...] = sample_fields(sample_class)
        self.steps = int(steps)
        self._stamps = np.zeros(self.steps, dtype=np.int64)
        self._values = np.zeros((self.steps, len(self.fields)), dtype=np.float64)
        self._count = 0
        self._message = batch_class(sample_type=sample_type, fields=list(self.fields))
        self._message.header.frame_id = frame_id
        self.published_samples = 0

    def __len__(self) -> int:
        """Samples held (not yet in a batch)."""
        return self._count

    def append(self, stamp_ns: int, sample: Any) -> bool:
        """Hold one sample (a filled message of the sample class); True when the batch is full."""
        k = self._count
        self._stamps[k] = stamp_ns
        self._values[k] = [getattr(sample, name) for name in self.fields]
        self._count = k + 1
        return self._count == self.steps

    def take(self) -> Optional[Any]:
        """The batch of the samples held, which are then released; None when there are none.

        The message object is reused: publish it before the next :meth:`take`.
        """
        n = self._count
        if n == 0:
            return None
        msg = self._message
        first = int(self._stamps[0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(first, 1_000_000_000)
        msg.stamp_ns = array.array("q", self._stamps[:n].tobytes())
        msg.values = array.array("d", self._values[:n].tobytes())
        self._count = 0
        self.published_samples += n
        return msg
