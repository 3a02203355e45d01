"""Reading bags of the ball-screw graph into NumPy arrays (rosbags alone, no ROS).

:func:`read_bag` opens a bag with ``rosbags.highlevel.AnyReader`` and returns the topics the
analysis needs (:class:`BagData`); :func:`read_joint_states` reads one JointState topic.
This is the suite's one bag reader: reports, replay, the golden-bag regression, the
spectrum and the identification commands all read through it.

Time bases: a bag's message timestamps are the recorder's node clock at receipt (sim time
when the recorder runs with ``use_sim_time``). Where a message has a header or a stamp
field (JointState, controller state), that stamp is the precise sample time and the
analysis uses it; receipt times are kept next to it.

Duplicate stamps: a lockstep simulator that times out re-publishes the pending measurement
with its stamp (``lockstep_republish``). A JointState series therefore keeps one sample
per header stamp, the first one received, in stamp order, and counts the dropped copies in
:attr:`JointStateSeries.duplicates`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml

from hls_common import topics
from hls_common.observation_batch import BATCHABLE_TOPICS, OBSERVATION_BATCH_TYPE, batch_topic
from hls_common.stamps import NS_PER_S, ns_to_s, stamp_to_s

from .definitions import jazzy_typestore
from .errors import RECOVER_HINT, BagError

__all__ = [
    "BagMetadata",
    "JointStateSeries",
    "ScalarSeries",
    "ControllerStateSeries",
    "BagData",
    "BAG_SERIES",
    "read_bag_metadata",
    "bag_namespaces",
    "read_bag",
    "read_records",
    "read_axis_records",
    "read_joint_states",
    "read_string_topic",
    "LoopSamplesData",
    "LOOP_SAMPLE_COLUMNS",
    "read_loop_samples",
    "read_drive_states",
]

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class BagMetadata:
    """What ``metadata.yaml`` and the bag's connections say.

    Attributes
    ----------
    path : Path
    storage_id : str
        ``'mcap'`` or ``'sqlite3'``.
    version : int
        rosbag2 metadata version (9 for Jazzy).
    ros_distro : str or None
    message_types : dict
        ``{topic: msgtype}``.
    message_counts : dict
        ``{topic: count}``.
    start_time_s, duration_s : float
        First message time and span [s] (bag timestamps, i.e. receipt times).
    custom_data : dict
        ``custom_data`` of the metadata (strings).
    """

    path: Path
    storage_id: str
    version: int
    ros_distro: Optional[str]
    message_types: Dict[str, str]
    message_counts: Dict[str, int]
    start_time_s: float
    duration_s: float
    custom_data: Dict[str, str]


@dataclass(frozen=True)
class JointStateSeries:
    """One joint of a sensor_msgs/JointState topic.

    Attributes
    ----------
    stamp_s : ndarray, shape (N,)
        Header stamps [s] (sim time of the sample).
    receipt_s : ndarray, shape (N,)
        Bag timestamps [s].
    position_m, velocity_m_s, effort_n : ndarray, shape (N,)
        NaN where the message had no value for the joint.
    duplicates : int
        Messages dropped because an earlier one had the same header stamp.
    """

    stamp_s: np.ndarray
    receipt_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    effort_n: np.ndarray
    duplicates: int = 0

    def __len__(self) -> int:
        return int(self.stamp_s.size)


@dataclass(frozen=True)
class ScalarSeries:
    """A std_msgs/Float64 (or /clock) topic: receipt times [s] and values."""

    receipt_s: np.ndarray
    data: np.ndarray

    def __len__(self) -> int:
        return int(self.receipt_s.size)


@dataclass(frozen=True)
class ControllerStateSeries:
    """/ballscrew/controller_state rows, looked up by field name.

    Attributes
    ----------
    receipt_s : ndarray, shape (N,)
    fields : dict of str -> ndarray, shape (N,)
        One array per name in ``layout.dim[0].label`` (e.g. ``stamp_s``, ``reference_m``,
        ``command_a``).
    """

    receipt_s: np.ndarray
    fields: Dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.receipt_s.size)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise BagError(f"controller_state has no field {name!r}; fields: {sorted(self.fields)}") from None


@dataclass(frozen=True)
class BagData:
    """The topics of one run that the analysis uses; ``None`` for a topic not in the bag."""

    metadata: BagMetadata
    #: The axis read (``'/ballscrew'``, ``'/x'``).
    namespace: str
    joint_states: Optional[JointStateSeries]
    true_state: Optional[JointStateSeries]
    current_command: Optional[ScalarSeries]
    reference: Optional[ScalarSeries]
    controller_state: Optional[ControllerStateSeries]
    clock: Optional[ScalarSeries]
    #: The last design record (:func:`hls_tools.bag.records.design_record`), or None.
    design: Optional[Dict[str, Any]]
    #: Every design record of the axis, ``(revision, record)``, in bag order.
    designs: List[Tuple[float, Dict[str, Any]]]
    design_count: int

    @property
    def path(self) -> Path:
        return self.metadata.path

    @property
    def message_counts(self) -> Dict[str, int]:
        return self.metadata.message_counts


def _load_metadata_yaml(path: Path) -> Dict[str, Any]:
    meta_path = path / "metadata.yaml"
    if not meta_path.is_file():
        hint = (
            (
                f" (a recorder killed with SIGKILL, or a disk that filled even for the close, "
                f"leaves no metadata.yaml: {RECOVER_HINT.format(path=path)}, or "
                "hls_tools.bag.recover_bag())"
            )
            if any(path.glob("*.mcap"))
            else ""
        )
        raise BagError(f"bag {str(path)!r} has no metadata.yaml{hint}")
    try:
        document = yaml.safe_load(meta_path.read_text())
        return dict(document["rosbag2_bagfile_information"])
    except (yaml.YAMLError, KeyError, TypeError) as err:
        raise BagError(f"bag {str(path)!r}: metadata.yaml is not rosbag2 metadata ({err})") from None


def read_bag_metadata(path: PathLike) -> BagMetadata:
    """Storage id, version, topics with types and counts, and custom data of a bag.

    Raises
    ------
    BagError
        No such bag directory, or no/invalid ``metadata.yaml``.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"bag {str(path)!r} is not a directory")
    info = _load_metadata_yaml(path)
    try:
        topics = info.get("topics_with_message_count") or []
        types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in topics}
        counts = {t["topic_metadata"]["name"]: int(t["message_count"]) for t in topics}
        return BagMetadata(
            path=path,
            storage_id=str(info["storage_identifier"]),
            version=int(info["version"]),
            ros_distro=info.get("ros_distro"),
            message_types=types,
            message_counts=counts,
            start_time_s=int(info["starting_time"]["nanoseconds_since_epoch"]) / NS_PER_S,
            duration_s=int(info["duration"]["nanoseconds"]) / NS_PER_S,
            custom_data={str(k): str(v) for k, v in (info.get("custom_data") or {}).items()},
        )
    except (KeyError, TypeError, ValueError) as err:
        raise BagError(f"bag {str(path)!r}: metadata.yaml lacks or garbles {err}") from None


def _joint_index(names: Sequence[str], joint: str) -> int:
    if joint in names:
        return list(names).index(joint)
    return 0


def _value(values: Sequence[float], index: int) -> float:
    return float(values[index]) if len(values) > index else math.nan


def _float_array(values: List[float]) -> np.ndarray:
    return np.asarray(values, dtype=np.float64)


class _JointStateCollector:
    """One joint of a JointState topic, one sample per header stamp (see the module docstring)."""

    def __init__(self, joint: str) -> None:
        self.joint = joint
        self.stamps_ns: List[int] = []
        self.rows: List[Tuple[float, float, float, float]] = []

    def add(self, msg, receipt_s: float) -> None:
        i = _joint_index(msg.name, self.joint)
        stamp = msg.header.stamp
        self.stamps_ns.append(int(stamp.sec) * NS_PER_S + int(stamp.nanosec))
        self.rows.append((receipt_s, _value(msg.position, i), _value(msg.velocity, i), _value(msg.effort, i)))

    def add_plant_state(self, msg, receipt_s: float) -> None:
        """An ``hls_interfaces/PlantState``: its friction force goes where format 1 had it,
        in ``effort_n``."""
        stamp = msg.header.stamp
        self.stamps_ns.append(int(stamp.sec) * NS_PER_S + int(stamp.nanosec))
        self.rows.append(
            (receipt_s, float(msg.position_m), float(msg.velocity_m_s), float(msg.friction_force_n))
        )

    def take(self, msg, msgtype: str, receipt_s: float) -> None:
        """A message of either format (``sensor_msgs/JointState`` or ``PlantState``)."""
        if msgtype == _PLANT_STATE_TYPE:
            self.add_plant_state(msg, receipt_s)
        else:
            self.add(msg, receipt_s)

    def take_batch(self, msg, where: str) -> None:
        """An ``ObservationBatch`` of ``PlantState`` samples: each as :meth:`add_plant_state`
        takes one, received at its own stamp (as a lockstep recorder receives it)."""
        stamps_ns, columns = _batch_columns(
            msg, where, _PLANT_STATE_TYPE, ("position_m", "velocity_m_s", "friction_force_n")
        )
        self.stamps_ns.extend(stamps_ns.tolist())
        receipt = stamps_ns / NS_PER_S
        self.rows.extend(zip(receipt.tolist(), *(column.tolist() for column in columns)))

    def result(self) -> JointStateSeries:
        stamps_ns = np.asarray(self.stamps_ns, dtype=np.int64)
        order = np.argsort(stamps_ns, kind="stable")
        stamps_ns = stamps_ns[order]
        keep = np.ones(stamps_ns.size, dtype=bool)
        keep[1:] = np.diff(stamps_ns) != 0
        rows = np.asarray(self.rows, dtype=np.float64).reshape(-1, 4)[order][keep]
        stamps_s = np.asarray([ns_to_s(ns) for ns in stamps_ns[keep]], dtype=np.float64)
        return JointStateSeries(
            stamps_s,
            rows[:, 0].copy(),
            rows[:, 1].copy(),
            rows[:, 2].copy(),
            rows[:, 3].copy(),
            duplicates=int(np.count_nonzero(~keep)),
        )


def bag_namespaces(metadata: BagMetadata) -> List[str]:
    """The axes of a bag: the namespaces that have a ``joint_states``, ``controller_state`` or
    ``loop_samples`` topic, sorted (``['/ballscrew']`` for a one-axis run, ``['/x', '/y']``
    for two axes)."""
    found = set()
    for topic in metadata.message_counts:
        head, _, tail = topic.rpartition("/")
        if tail in (topics.JOINT_STATES, topics.CONTROLLER_STATE, topics.LOOP_SAMPLES):
            found.add(head or "/")
    return sorted(found)


def _bag_namespace(metadata: BagMetadata, namespace: Optional[str]) -> str:
    if namespace is not None:
        return topics.normalise_namespace(namespace)
    found = bag_namespaces(metadata)
    if len(found) > 1:
        raise BagError(
            f"bag {str(metadata.path)!r} holds several axes ({', '.join(found)}); name one (namespace=...)"
        )
    return found[0] if found else topics.DEFAULT_NAMESPACE


_PLANT_STATE_TYPE = "hls_interfaces/msg/PlantState"
_CURRENT_COMMAND_TYPE = "hls_interfaces/msg/CurrentCommand"
_CONTROLLER_STATE_TYPE = "hls_interfaces/msg/ControllerState"
_CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
#: ControllerState fields read into :class:`ControllerStateSeries` (besides ``stamp_s``, the
#: header stamp); the names of format 1's label, so both formats read the same.
_STATE_FIELDS = (
    "reference_m",
    "reference_velocity_m_s",
    "position_error_m",
    "velocity_error_m_s",
    "command_unsaturated_a",
    "command_a",
    "saturated",
    "feedforward_a",
    "compute_time_s",
    "design_revision",
)


class _ScalarCollector:
    """A scalar topic: ``/clock`` (its clock value), ``CurrentCommand`` (``current_a``) or
    ``std_msgs/Float64`` (``data``), with each message's receipt time."""

    def __init__(self) -> None:
        self.receipt: List[float] = []
        self.data: List[float] = []

    def take(self, msg, msgtype: str, receipt_s: float) -> None:
        self.receipt.append(receipt_s)
        if msgtype == _CLOCK_TYPE:
            self.data.append(stamp_to_s(msg.clock.sec, msg.clock.nanosec))
        else:
            self.data.append(float(msg.current_a if msgtype == _CURRENT_COMMAND_TYPE else msg.data))

    def result(self) -> ScalarSeries:
        return ScalarSeries(_float_array(self.receipt), _float_array(self.data))


class _ControllerStateCollector:
    """``controller_state`` of either format: typed ``ControllerState`` (fields
    :data:`_STATE_FIELDS`) or format 1's ``Float64MultiArray`` with its fields named in
    ``layout.dim[0].label`` (``'a|b|c'``), which must name them uniquely and keep them."""

    def __init__(self, path: Path, topic: str) -> None:
        self.where = f"{path}: {topic}"
        self.rows: List[List[float]] = []
        self.receipt: List[float] = []
        self.names: Optional[List[str]] = None

    def take(self, msg, msgtype: str, receipt_s: float) -> None:
        if msgtype == _CONTROLLER_STATE_TYPE:
            self.names = ["stamp_s", *_STATE_FIELDS]
            stamp = msg.header.stamp
            row = [stamp_to_s(stamp.sec, stamp.nanosec)] + [float(getattr(msg, f)) for f in _STATE_FIELDS]
        else:
            row = self._labelled_row(msg)
        self.rows.append(row)
        self.receipt.append(receipt_s)

    def take_batch(self, msg, where: str) -> None:
        """An ``ObservationBatch`` of ``ControllerState`` samples, each received at its stamp."""
        stamps_ns, columns = _batch_columns(msg, where, _CONTROLLER_STATE_TYPE, _STATE_FIELDS)
        self.names = ["stamp_s", *_STATE_FIELDS]
        stamps_s = [ns_to_s(ns) for ns in stamps_ns.tolist()]
        self.rows.extend([stamp, *row] for stamp, row in zip(stamps_s, zip(*(c.tolist() for c in columns))))
        self.receipt.extend((stamps_ns / NS_PER_S).tolist())

    def _labelled_row(self, msg) -> List[float]:
        label = msg.layout.dim[0].label if msg.layout.dim else ""
        names = [n.strip() for n in label.split("|")] if label else []
        if self.names is None:
            if not names or len(set(names)) != len(names) or not all(names):
                raise BagError(f"{self.where} label {label!r} does not name its fields uniquely")
            self.names = names
        elif names and names != self.names:
            raise BagError(f"{self.where} changes its field label mid-bag from {self.names} to {names}")
        row = [float(v) for v in msg.data]
        if len(row) != len(self.names):
            raise BagError(
                f"{self.where} row has {len(row)} values for {len(self.names)} fields {self.names}"
            )
        return row

    def result(self) -> ControllerStateSeries:
        names = self.names or []
        rows = np.asarray(self.rows, dtype=np.float64).reshape(len(self.rows), len(names))
        return ControllerStateSeries(
            _float_array(self.receipt), {field: rows[:, i].copy() for i, field in enumerate(names)}
        )


def _batch_columns(msg, where: str, sample_type: str, names: Sequence[str]):
    """``(stamp_ns, [column of each name])`` of an ``ObservationBatch`` of ``sample_type``.

    Raises
    ------
    BagError
        The batch holds another type, lacks a field, or its values do not fill its rows.
    """
    if msg.sample_type != sample_type:
        raise BagError(f"{where}: a batch of {msg.sample_type!r}, not of {sample_type!r}")
    stamps_ns = np.asarray(msg.stamp_ns, dtype=np.int64)
    fields = list(msg.fields)
    values = np.asarray(msg.values, dtype=np.float64)
    if values.size != stamps_ns.size * len(fields):
        raise BagError(f"{where}: {values.size} values for {stamps_ns.size} samples of {len(fields)} fields")
    table = values.reshape(stamps_ns.size, len(fields))
    missing = [name for name in names if name not in fields]
    if missing:
        raise BagError(f"{where}: the batch has no field {missing[0]!r}; fields: {fields}")
    return stamps_ns, [table[:, fields.index(name)] for name in names]


#: The series :func:`read_bag` can read (its ``series`` argument).
BAG_SERIES = ("joint_states", "true_state", "current_command", "reference", "controller_state", "clock")


def read_bag(
    path: PathLike,
    *,
    joint: str = topics.JOINT_NAME,
    namespace: Optional[str] = None,
    series: Optional[Sequence[str]] = None,
) -> BagData:
    """Read the analysis topics of one axis of a bag into NumPy arrays.

    Parameters
    ----------
    path : path
        rosbag2 directory (any storage rosbags reads; the recorder writes MCAP).
    joint : str
        Joint name to pick from JointState messages (the first joint if absent).
    namespace : str, optional
        The axis to read (``'/x'``); default: the bag's only axis (:func:`bag_namespaces`).
    series : sequence of str, optional
        Read only these of :data:`BAG_SERIES` (the others are ``None`` in the result);
        default: all. Deserialising is most of the cost of reading, and a report needs
        neither ``/clock`` nor the topics the controller state already holds.

    Returns
    -------
    BagData
        ``joint_states`` (encoder position [m], velocity [m/s], motor force [N]),
        ``true_state`` (true position, velocity, and friction force [N] as ``effort_n``),
        ``current_command`` [A], ``reference`` [m], ``controller_state`` (fields by name),
        ``clock`` (receipt time and clock value [s]), the axis's last design record
        (:func:`hls_tools.bag.records.design_record`) and the metadata with message
        counts. Typed (``hls_interfaces``) and older (JSON, ``Float64MultiArray``) bags
        read the same, and so do observation batches (``true_state_batch``,
        ``controller_state_batch``): each sample is read as its per-step message, received
        at its stamp.

    Raises
    ------
    BagError
        Not a readable bag; several axes and no ``namespace``; a controller_state row whose
        length does not match its label; an unreadable message.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    from .records import design_record, design_topics

    path = Path(path)
    unknown = sorted(set(series or ()) - set(BAG_SERIES))
    if unknown:
        raise ValueError(f"series: unknown {unknown}; known: {list(BAG_SERIES)}")
    metadata = read_bag_metadata(path)
    namespace = _bag_namespace(metadata, namespace)
    series_topics = _series_topics(namespace)
    wanted = {key: topic for key, topic in series_topics.items() if series is None or key in series}
    collectors: Dict[str, Any] = {
        topic: (
            _JointStateCollector(joint)
            if key in ("joint_states", "true_state")
            else _ControllerStateCollector(path, topic)
            if key == "controller_state"
            else _ScalarCollector()
        )
        for key, topic in wanted.items()
    }
    # A node with observation_batch_steps > 1 sent these series as <topic>_batch: the batch
    # channel is read as the per-step one it stands for.
    batchable = {topics.qualify(name, namespace) for name in BATCHABLE_TOPICS}
    batches = {
        batch_topic(topic): topic
        for topic in wanted.values()
        if topic in batchable and batch_topic(topic) in metadata.message_counts
    }
    designs: List[Dict[str, Any]] = []
    design_topic = next((t for t in design_topics(namespace) if t in metadata.message_counts), None)
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            conns = [
                c
                for c in reader.connections
                if c.topic in collectors or c.topic == design_topic or c.topic in batches
            ]
            # No connections is every message to rosbags: a bag of none of these topics (a
            # drive run's, of loop_samples only) has nothing to read here.
            for conn, timestamp, raw in reader.messages(connections=conns) if conns else ():
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == design_topic:
                    designs.append(design_record(conn.msgtype, msg))
                elif conn.topic in batches and conn.msgtype == OBSERVATION_BATCH_TYPE:
                    collectors[batches[conn.topic]].take_batch(msg, f"{path}: {conn.topic}")
                elif conn.topic in collectors:
                    collectors[conn.topic].take(msg, conn.msgtype, timestamp / NS_PER_S)
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - a corrupt message surfaces as many error types
        raise BagError(f"bag {str(path)!r}: error while reading messages: {err!r}") from err
    read = {
        key: collectors[topic].result()
        for key, topic in wanted.items()
        if topic in metadata.message_counts or topic in batches.values()
    }
    return BagData(
        metadata=metadata,
        namespace=namespace,
        **{key: read.get(key) for key in BAG_SERIES},
        design=designs[-1] if designs else None,
        designs=[(float(d.get("revision") or 0), d) for d in designs],
        design_count=len(designs),
    )


def _series_topics(namespace: str) -> Dict[str, str]:
    """Each of :data:`BAG_SERIES`'s topic in the axis ``namespace``."""
    return {
        "joint_states": topics.qualify(topics.JOINT_STATES, namespace),
        "true_state": topics.qualify(topics.PLANT_STATE, namespace),
        "current_command": topics.qualify(topics.CURRENT_COMMAND, namespace),
        "reference": topics.qualify(topics.REFERENCE, namespace),
        "controller_state": topics.qualify(topics.CONTROLLER_STATE, namespace),
        "clock": topics.CLOCK,
    }


def read_records(path: PathLike, kind: str, namespace: Optional[str] = None) -> List[Tuple[float, Any]]:
    """``(bag time [s], record)`` of every design or controller record of one axis.

    Parameters
    ----------
    kind : {'design', 'controller'}
        Design records (dicts) or controller records (``(parameters, gains)``), of either
        format (:mod:`hls_tools.bag.records`).
    namespace : str, optional
        The axis; default: the bag's only axis.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    from . import records

    if kind not in ("design", "controller"):
        raise ValueError(f"kind must be 'design' or 'controller', got {kind!r}")
    metadata = read_bag_metadata(path)
    namespace = _bag_namespace(metadata, namespace)
    wanted = records.design_topics(namespace) if kind == "design" else records.controller_topics(namespace)
    decode = records.design_record if kind == "design" else records.controller_record
    try:
        with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
            return records.records_in(reader, wanted, decode)
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None


def read_axis_records(
    path: PathLike, namespace: Optional[str] = None, *, skip_undecodable_controllers: bool = False
) -> Tuple[List[Tuple[float, Any]], List[Tuple[float, Any]]]:
    """Design and controller records of one axis, as :func:`read_records` reads each kind,
    with one opening of the bag.

    Parameters
    ----------
    namespace : str, optional
        The axis; default: the bag's only axis.
    skip_undecodable_controllers : bool
        Give no controller records, rather than raise, when one cannot be decoded (a report
        that only labels its runs with them).
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    from . import records

    namespace = _bag_namespace(read_bag_metadata(path), namespace)
    try:
        with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
            designs = records.records_in(reader, records.design_topics(namespace), records.design_record)
            try:
                controllers = records.records_in(
                    reader, records.controller_topics(namespace), records.controller_record
                )
            except (BagError, KeyError, TypeError, ValueError):
                if not skip_undecodable_controllers:
                    raise
                controllers = []
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None
    return designs, controllers


def read_string_topic(path: PathLike, topic: str) -> List[Tuple[float, str]]:
    """``(bag time [s], text)`` of every std_msgs/String message on ``topic``, in bag order."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    try:
        with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:  # rosbags reads every connection when given none
                return []
            return [
                (timestamp / NS_PER_S, str(reader.deserialize(raw, conn.msgtype).data))
                for conn, timestamp, raw in reader.messages(connections=conns)
            ]
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None


def read_joint_states(path: PathLike, topic: str, *, joint: str = topics.JOINT_NAME) -> JointStateSeries:
    """One joint of one sensor_msgs/JointState topic (same rules as :func:`read_bag`).

    Parameters
    ----------
    path : path
        rosbag2 directory.
    topic : str
        e.g. ``/ballscrew/joint_states`` or ``/x/true_state``; a relative name
        (``true_state``) is taken in the bag's only axis. ``hls_interfaces/PlantState``
        topics read as JointState does, the friction force in ``effort_n``, and so does
        their ``<topic>_batch`` when the bag has the batches instead.
    joint : str
        Joint to pick (the first joint if absent).

    Raises
    ------
    BagError
        Not a readable bag, or the bag has no such topic.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {str(path)!r} does not exist")
    if not topic.startswith("/"):
        topic = topics.qualify(topic, _bag_namespace(read_bag_metadata(path), None))
    collector = _JointStateCollector(joint)
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic == topic] or [
                c
                for c in reader.connections
                if c.topic == batch_topic(topic) and c.msgtype == OBSERVATION_BATCH_TYPE
            ]
            if not conns:
                raise BagError(
                    f"bag {str(path)!r} has no topic {topic!r} "
                    f"(topics: {sorted({c.topic for c in reader.connections})})"
                )
            for conn, timestamp, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.msgtype == OBSERVATION_BATCH_TYPE:
                    collector.take_batch(msg, f"{path}: {conn.topic}")
                elif conn.msgtype == _PLANT_STATE_TYPE:
                    collector.add_plant_state(msg, timestamp / NS_PER_S)
                else:
                    collector.add(msg, timestamp / NS_PER_S)
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None
    return collector.result()


#: The per-period arrays of ``hls_interfaces/LoopSamples`` besides ``period`` (its .msg file
#: gives units: [m], [m/s], [A], [ns]), as :class:`LoopSamplesData` holds them.
LOOP_SAMPLE_COLUMNS = (
    "position_m",
    "velocity_m_s",
    "reference_m",
    "reference_velocity_m_s",
    "command_unsaturated_a",
    "command_a",
    "feedforward_a",
    "true_position_m",
    "true_velocity_m_s",
    "read_latency_ns",
    "reaction_latency_ns",
    "design_revision",
)


@dataclass(frozen=True)
class LoopSamplesData:
    """Every recorded period of a loop that runs in one process with its drive
    (``loop_samples`` of a controller node with ``drive.plugin``).

    Attributes
    ----------
    period_s : float
        The loop's period Ts [s].
    joint_name : str
    start_stamp_s : float
        When period 0 was due (the messages' header stamp, the node's clock) [s].
    period : ndarray of uint64, shape (n,)
        Index k of each sample, strictly increasing; period k was due at
        ``start_stamp_s + k * period_s``. A gap is a period the loop skipped.
    columns : dict of str to ndarray, each of shape (n,)
        :data:`LOOP_SAMPLE_COLUMNS`, in the message's dtypes.
    missed_periods : int
        The loop's count of missed periods (skipped or late) at its last message.
    messages : int
        ``loop_samples`` messages read.
    """

    period_s: float
    joint_name: str
    start_stamp_s: float
    period: np.ndarray
    columns: Dict[str, np.ndarray]
    missed_periods: int
    messages: int

    @property
    def due_time_s(self) -> np.ndarray:
        """When each sample's period was due, shape (n,) [s]."""
        return self.start_stamp_s + self.period.astype(np.float64) * self.period_s


def read_loop_samples(path: PathLike, namespace: Optional[str] = None) -> LoopSamplesData:
    """Every period of one axis's ``loop_samples`` in a bag, concatenated in order.

    Raises
    ------
    BagError
        No such bag or no ``loop_samples`` of that axis; messages whose periods do not
        follow each other, or whose ``period_s``, joint or start stamp change mid-bag.
    """
    path = Path(path)
    periods: List[np.ndarray] = []
    columns: Dict[str, List[np.ndarray]] = {name: [] for name in LOOP_SAMPLE_COLUMNS}
    first: Optional[Tuple[float, str, float]] = None
    missed = 0
    topic, messages = _drive_loop_messages(path, namespace, topics.LOOP_SAMPLES)
    for msg in messages:
        header = (
            float(msg.period_s),
            str(msg.joint_name),
            stamp_to_s(msg.header.stamp.sec, msg.header.stamp.nanosec),
        )
        if first is None:
            first = header
        elif header != first:
            raise BagError(
                f"{path}: {topic} changes its period_s, joint_name or start "
                f"stamp mid-bag, from {first} to {header}"
            )
        period = np.asarray(msg.period, dtype=np.uint64)
        periods.append(period)
        for name in LOOP_SAMPLE_COLUMNS:
            column = np.asarray(getattr(msg, name))
            if column.shape != period.shape:
                raise BagError(f"{path}: {topic} has {column.size} {name} values for {period.size} periods")
            columns[name].append(column)
        missed = int(msg.missed_periods)
    period_s, joint_name, start_s = first
    period = np.concatenate(periods)
    backwards = np.flatnonzero(period[1:] <= period[:-1])
    if backwards.size:
        k = int(backwards[0])
        raise BagError(
            f"{path}: {topic} period {int(period[k + 1])} follows {int(period[k])}: "
            "messages out of order or repeated"
        )
    return LoopSamplesData(
        period_s=period_s,
        joint_name=joint_name,
        start_stamp_s=start_s,
        period=period,
        columns={name: np.concatenate(parts) for name, parts in columns.items()},
        missed_periods=missed,
        messages=len(periods),
    )


def _drive_loop_messages(path: Path, namespace: Optional[str], name: str):
    """``(topic, messages)``: the deserialized messages of a drive loop's topic ``name``
    (``loop_samples``, ``drive_state``) of one axis, in order, read as they are iterated.

    Raises
    ------
    BagError
        No such bag, no such topic of that axis, or the bag cannot be read.
    """
    metadata = read_bag_metadata(path)
    topic = topics.qualify(name, _bag_namespace(metadata, namespace))
    if not metadata.message_counts.get(topic):
        raise BagError(
            f"bag {str(path)!r} has no {topic} messages (a controller node with drive.plugin records them)"
        )

    def messages():
        from rosbags.highlevel import AnyReader, AnyReaderError

        try:
            with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
                conns = [c for c in reader.connections if c.topic == topic]
                for conn, _timestamp, raw in reader.messages(connections=conns):
                    yield reader.deserialize(raw, conn.msgtype)
        except AnyReaderError as err:
            raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None

    return topic, messages()


def read_drive_states(path: PathLike, namespace: Optional[str] = None) -> List[Dict[str, object]]:
    """Every ``drive_state`` (``hls_interfaces/DriveState``) of one axis in a bag, in order:
    ``{"stamp_s", "state", "enabled", "faulted", "error_code", "fault", "counters"}`` each.

    Raises
    ------
    BagError
        No such bag, or no ``drive_state`` of that axis (a controller node with
        ``drive.plugin`` publishes it).
    """
    _, messages = _drive_loop_messages(Path(path), namespace, topics.DRIVE_STATE)
    return [
        {
            "stamp_s": stamp_to_s(msg.header.stamp.sec, msg.header.stamp.nanosec),
            "state": str(msg.state),
            "enabled": bool(msg.enabled),
            "faulted": bool(msg.faulted),
            "error_code": int(msg.error_code),
            "fault": str(msg.fault),
            "counters": dict(zip(msg.counter_names, (float(v) for v in msg.counter_values))),
        }
        for msg in messages
    ]
