"""Recorder node: every topic of the graph into a rosbag2 bag (MCAP, metadata v9).

``ros2 run hls_tools recorder`` (node name ``recorder``). The node

- polls the graph every ``discovery_period_s`` and subscribes to every topic that matches
  ``topics.include_regex`` and not ``topics.exclude_regex`` as soon as it has a publisher,
  including topics nobody told it about;
- matches the publishers' QoS: reliable unless a publisher is best effort, transient local
  when every publisher is (so the latched ``design_record`` arrives even when the recorder
  starts after the design node), KEEP_LAST ``queue_depth``;
- takes messages as serialized CDR (``raw=True``) and writes them as they are, stamped
  with the node clock at receipt (sim time under ``use_sim_time``; before the first
  ``/clock`` message that is 0). Header stamps, where messages have them, are the precise
  sample times; the analysis uses those;
- describes each connection with the message definition from rosbags' Jazzy typestore, or
  from the ``.msg`` files of the installed package, and warns (and records the raw bytes
  regardless) when it finds neither;
- closes MCAP chunks every ``chunk_size_bytes`` and every ``flush_period_s``, so that a
  SIGKILL loses at most the pending chunk (``hls recover BAG`` makes such a bag readable
  again);
- survives a full disk: it stops recording, closes the bag for what it holds (the writer's
  reserve makes room for the close), logs one ERROR with the path and the free space and
  reports ``recording: stopped`` on ``/diagnostics`` until it is stopped, while the graph goes
  on (``on_disk_full: stop_run`` asks ``hls run`` to end the run instead);
- on SIGINT or SIGTERM stops discovering, drains what is queued (until idle for
  ``drain.idle_s``), writes its own configuration into the
  metadata's ``custom_data``, closes the bag and exits 0;
- publishes per-topic counts on ``/diagnostics`` every ``diagnostics_period_s``, and for a
  topic of ``hls_interfaces/ObservationBatch`` the samples its batches hold (read from the
  serialised message, :func:`hls_common.observation_batch.sample_count`).

:class:`RecorderNode` can also be composed in-process: create it, spin it with any
executor, then call :meth:`RecorderNode.finish` (or :meth:`RecorderNode.close`).
"""

from __future__ import annotations

import datetime as _dt
import importlib
import json
import math
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from hls_common.ament import package_config
from hls_common.errors import ParameterError
from hls_common.node_main import refuse_unknown_overrides
from hls_common.observation_batch import OBSERVATION_BATCH_TYPE, sample_count
from hls_common.parameters import declare_parameters, parameter_comments
from hls_common.params_file import load_ros_params
from hls_common.realtime import MAX_REALTIME_PRIORITY, set_realtime_priority
from hls_common.validation import integer, positive_real

from .bag import (
    MAX_CHUNK_SIZE_BYTES,
    MIN_CHUNK_SIZE_BYTES,
    BagDiskFull,
    BagError,
    BagWriter,
    free_bytes,
    message_definition,
)

__all__ = [
    "RecorderConfigError",
    "RecorderConfig",
    "TopicFilter",
    "RecorderNode",
    "recorder_config",
    "recording_qos",
    "default_params_path",
    "default_params",
    "main",
    "NODE_NAME",
]

NODE_NAME = "recorder"
PACKAGE = "hls_tools"
STORAGES = ("mcap",)
EXECUTORS = ("events", "single_threaded")
#: Values of ``on_disk_full``.
DISK_FULL_POLICIES = ("stop_recording", "stop_run")
#: Parameters fixed once the bag is open.
READ_ONLY = (
    "bag_path",
    "storage",
    "queue_depth",
    "chunk_size_bytes",
    "executor",
    "realtime_priority",
    "on_disk_full",
)


class RecorderConfigError(ParameterError):
    """An invalid recorder parameter; the message starts with the parameter's name."""

    @property
    def name(self) -> str:
        """The parameter at fault (same as :attr:`parameter`)."""
        return self.parameter


# --------------------------------------------------------------------------------------
# Configuration (no rclpy)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecorderConfig:
    """Validated recorder parameters (ROS names in parentheses).

    Attributes
    ----------
    bag_path : str
        Bag directory to create (``bag_path``); ``''`` picks ``rosbag2_<date-time>``.
    storage : str
        ``'mcap'`` (``storage``).
    include_regex, exclude_regex : str
        Topic filters (``topics.include_regex``, ``topics.exclude_regex``), full match.
    discovery_period_s : float
        Graph poll period [s].
    queue_depth : int
        KEEP_LAST depth of the subscriptions.
    chunk_size_bytes : int
        MCAP chunk size [bytes].
    flush_period_s : float
        Longest time a message stays in an unwritten chunk [s].
    diagnostics_period_s : float
        /diagnostics period [s].
    executor : str
        ``'events'`` or ``'single_threaded'``.
    drain_idle_s, drain_timeout_s : float
        Drain on shutdown until idle this long [s], at most this long [s].
    realtime_priority : int
        0: normal scheduling; 1..99: the process runs under SCHED_FIFO (below the loop's
        priority, so that it keeps up with a real-time loop on a busy machine).
    on_disk_full : str
        ``'stop_recording'`` (the graph goes on) or ``'stop_run'`` (``hls run`` ends the run).
    """

    bag_path: str
    storage: str
    include_regex: str
    exclude_regex: str
    discovery_period_s: float
    queue_depth: int
    chunk_size_bytes: int
    flush_period_s: float
    diagnostics_period_s: float
    executor: str
    drain_idle_s: float
    drain_timeout_s: float
    realtime_priority: int = 0
    on_disk_full: str = "stop_recording"


#: ROS parameter name -> RecorderConfig field.
PARAMETER_FIELDS: Dict[str, str] = {
    "bag_path": "bag_path",
    "storage": "storage",
    "topics.include_regex": "include_regex",
    "topics.exclude_regex": "exclude_regex",
    "discovery_period_s": "discovery_period_s",
    "queue_depth": "queue_depth",
    "chunk_size_bytes": "chunk_size_bytes",
    "flush_period_s": "flush_period_s",
    "diagnostics_period_s": "diagnostics_period_s",
    "executor": "executor",
    "drain.idle_s": "drain_idle_s",
    "drain.timeout_s": "drain_timeout_s",
    "realtime_priority": "realtime_priority",
    "on_disk_full": "on_disk_full",
}


def _string(params: Mapping[str, Any], name: str) -> str:
    value = params[name]
    if not isinstance(value, str):
        raise RecorderConfigError(name, f"must be a string, got {value!r}")
    return value


def _choice(params: Mapping[str, Any], name: str, choices: Sequence[str]) -> str:
    value = _string(params, name)
    if value not in choices:
        raise RecorderConfigError(name, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def _positive_seconds(params: Mapping[str, Any], name: str) -> float:
    return positive_real(name, params[name], unit=" s", error=RecorderConfigError)


def _integer(params: Mapping[str, Any], name: str, low: int, high: int) -> int:
    return integer(name, params[name], minimum=low, maximum=high, error=RecorderConfigError)


def _regex(params: Mapping[str, Any], name: str) -> str:
    value = _string(params, name)
    try:
        re.compile(value)
    except re.error as err:
        raise RecorderConfigError(name, f"is not a valid regular expression ({err}): {value!r}") from None
    return value


def recorder_config(params: Mapping[str, Any]) -> RecorderConfig:
    """Validate flat ROS parameters (dotted names) into a :class:`RecorderConfig`.

    Parameters
    ----------
    params : mapping
        ``{ros_name: value}`` holding every name of :data:`PARAMETER_FIELDS`.

    Raises
    ------
    RecorderConfigError
        A missing, unknown, mistyped or out-of-range parameter (named in the message).
    """
    unknown = sorted(set(params) - set(PARAMETER_FIELDS) - {"use_sim_time"})
    if unknown:
        raise RecorderConfigError(
            unknown[0], f"unknown recorder parameter; known: {', '.join(PARAMETER_FIELDS)}"
        )
    missing = [n for n in PARAMETER_FIELDS if n not in params]
    if missing:
        raise RecorderConfigError(missing[0], "missing")
    bag_path = _string(params, "bag_path")
    if "\x00" in bag_path:
        raise RecorderConfigError("bag_path", "contains a NUL character")
    return RecorderConfig(
        bag_path=bag_path,
        storage=_choice(params, "storage", STORAGES),
        include_regex=_regex(params, "topics.include_regex"),
        exclude_regex=_regex(params, "topics.exclude_regex"),
        discovery_period_s=_positive_seconds(params, "discovery_period_s"),
        queue_depth=_integer(params, "queue_depth", 1, 1_000_000),
        chunk_size_bytes=_integer(params, "chunk_size_bytes", MIN_CHUNK_SIZE_BYTES, MAX_CHUNK_SIZE_BYTES),
        flush_period_s=_positive_seconds(params, "flush_period_s"),
        diagnostics_period_s=_positive_seconds(params, "diagnostics_period_s"),
        executor=_choice(params, "executor", EXECUTORS),
        drain_idle_s=_positive_seconds(params, "drain.idle_s"),
        drain_timeout_s=_positive_seconds(params, "drain.timeout_s"),
        realtime_priority=_integer(params, "realtime_priority", 0, MAX_REALTIME_PRIORITY),
        on_disk_full=_choice(params, "on_disk_full", DISK_FULL_POLICIES),
    )


def config_parameters(config: RecorderConfig) -> Dict[str, Any]:
    """Inverse of :func:`recorder_config`: ``{ros_name: value}``."""
    values = asdict(config)
    return {name: values[field_name] for name, field_name in PARAMETER_FIELDS.items()}


def resolve_bag_path(bag_path: str, now: Optional[_dt.datetime] = None) -> Path:
    """The bag directory: ``bag_path``, or ``rosbag2_YYYY_MM_DD-HH_MM_SS`` (like ``ros2 bag``)."""
    if bag_path:
        return Path(bag_path).expanduser()
    stamp = (now or _dt.datetime.now()).strftime("%Y_%m_%d-%H_%M_%S")
    return Path.cwd() / f"rosbag2_{stamp}"


#: Ranges of the recorder's parameters for their ROS descriptors (inclusive).
RECORDER_RANGES = {
    "discovery_period_s": (0.0, math.inf),
    "queue_depth": (1, 1_000_000),
    "chunk_size_bytes": (MIN_CHUNK_SIZE_BYTES, MAX_CHUNK_SIZE_BYTES),
    "flush_period_s": (0.0, math.inf),
    "diagnostics_period_s": (0.0, math.inf),
    "realtime_priority": (0, 99),
    "drain.idle_s": (0.0, math.inf),
    "drain.timeout_s": (0.0, math.inf),
}


def default_params_path() -> Path:
    """The package's ``config/recorder.yaml`` (:func:`hls_common.ament.package_config`)."""
    return package_config(PACKAGE, f"{NODE_NAME}.yaml")


def load_params_file(path: Path, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """Flat ``{ros_name: value}`` of ``node_name`` in a ROS 2 params file (the suite's loader).

    Raises
    ------
    ParameterFileError
        Unreadable file, malformed YAML, no section for the node.
    """
    return dict(load_ros_params(path, node_name))


def default_params() -> Dict[str, Any]:
    """Defaults of every recorder parameter, from ``config/recorder.yaml`` (validated)."""
    path = default_params_path()
    params = load_params_file(path)
    recorder_config(params)
    return params


class TopicFilter:
    """Include/exclude regexes over absolute topic names (full match, like ``re.fullmatch``)."""

    def __init__(self, include_regex: str, exclude_regex: str = "") -> None:
        self._include = re.compile(include_regex)
        self._exclude = re.compile(exclude_regex) if exclude_regex else None

    def matches(self, topic: str) -> bool:
        if not self._include.fullmatch(topic):
            return False
        return not (self._exclude is not None and self._exclude.fullmatch(topic))


# --------------------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------------------


def recording_qos(publisher_profiles: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """Subscription QoS that matches every publisher of a topic and misses nothing it offers.

    Reliable unless some publisher is best effort (a reliable reader does not match a
    best-effort writer); transient local only when every publisher is (a transient-local
    reader does not match a volatile writer); KEEP_LAST ``depth``.

    Parameters
    ----------
    publisher_profiles : sequence of QoSProfile
        From ``get_publishers_info_by_topic`` (at least one).
    depth : int
        History depth.
    """
    if not publisher_profiles:
        raise ValueError("recording_qos needs the QoS of at least one publisher")
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _rosbags_qos(profile: QoSProfile):
    """rosbags ``Qos`` of an rclpy profile, for the bag's ``offered_qos_profiles``."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def enum(cls, policy, rclpy_enum) -> Any:
        # Endpoint info may hand back plain ints (e.g. history 3 = unknown).
        try:
            name = policy.name if hasattr(policy, "name") else rclpy_enum(int(policy)).name
        except ValueError:
            name = "UNKNOWN"
        return cls.__members__.get(name, cls.UNKNOWN)

    def qtime(duration) -> Any:
        ns = int(duration.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        enum(QosHistory, profile.history, HistoryPolicy),
        int(profile.depth),
        enum(QosReliability, profile.reliability, ReliabilityPolicy),
        enum(QosDurability, profile.durability, DurabilityPolicy),
        qtime(profile.deadline),
        qtime(profile.lifespan),
        enum(QosLiveliness, profile.liveliness, LivelinessPolicy),
        qtime(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def _message_class(msgtype: str):
    package, kind, name = msgtype.split("/")
    module = importlib.import_module(f"{package}.{kind}")
    found = getattr(module, name, None)
    if found is None and "_" in name:
        # A message of an action or a service (an action's feedback and status topics:
        # ``pkg/action/MoveTo_FeedbackMessage``) lives in the module of its interface.
        interface = getattr(module, name.split("_", 1)[0], None)
        if interface is not None:
            found = getattr(importlib.import_module(interface.__module__), name, None)
    if found is None:
        raise AttributeError(f"module {module.__name__!r} has no attribute {name!r}")
    return found


# --------------------------------------------------------------------------------------
# Node
# --------------------------------------------------------------------------------------


class RecorderNode(Node):
    """The ``recorder`` node; see the module docstring.

    Parameters
    ----------
    node_name : str
        Default ``'recorder'``.
    params_file : path, optional
        Source of the declared defaults; default :func:`default_params_path`.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    RecorderConfigError
        An invalid parameter.
    BagError
        ``bag_path`` exists already (or cannot be created).
    """

    def __init__(self, node_name: str = NODE_NAME, *, params_file: Optional[Path] = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        defaults = load_params_file(params_file or default_params_path())
        recorder_config(defaults)  # the file itself must be valid
        try:
            # Typed, described (config/recorder.yaml's comments) and ranged; a value of the
            # wrong type is refused naming the parameter.
            declare_parameters(
                self,
                {name: defaults[name] for name in PARAMETER_FIELDS},
                comments=parameter_comments(default_params_path()),
                ranges=RECORDER_RANGES,
                read_only=READ_ONLY,
                error=RecorderConfigError,
            )
            refuse_unknown_overrides(self)
        except ParameterError:
            Node.destroy_node(self)  # no bag open yet
            raise
        values = {name: self.get_parameter(name).value for name in PARAMETER_FIELDS}
        self.config = recorder_config(values)
        self.bag_path = resolve_bag_path(self.config.bag_path)
        self._filter = TopicFilter(self.config.include_regex, self.config.exclude_regex)
        self._bag = BagWriter(self.bag_path, chunk_size_bytes=self.config.chunk_size_bytes).open()
        # Any mode: under a real-time loop the recorder must keep up (below the loop's priority).
        refused = set_realtime_priority(self.config.realtime_priority)
        if refused:
            self.get_logger().warning(refused)
        self._clock_handle = self.get_clock().handle
        self._subscriptions_by_topic: Dict[str, Any] = {}
        self._samples: Dict[str, int] = {}  # samples of each ObservationBatch topic
        self._recorded: Dict[str, Dict[str, str]] = {}
        self._skipped: Dict[str, str] = {}
        self._discovering = True
        self._closed = False
        #: Why recording stopped before the end (a full disk), or None.
        self.recording_stopped: Optional[str] = None
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # Wall-clock timers: under use_sim_time a paused simulator stops /clock, and the
        # recorder must still discover topics (the graph waits for it) and flush chunks.
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self._steady_timer(self.config.discovery_period_s, self.discover)
        self._flush_timer = self._steady_timer(self.config.flush_period_s, self._flush)
        self._diagnostics_timer = self._steady_timer(
            self.config.diagnostics_period_s, self.publish_diagnostics
        )
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f"recording into {self.bag_path} (mcap, rosbag2 v9); topics matching "
            f"{self.config.include_regex!r}"
            + (f" except {self.config.exclude_regex!r}" if self.config.exclude_regex else "")
        )
        self.discover()

    def _steady_timer(self, period_s: float, callback: Callable[[], Any]):
        return self.create_timer(period_s, callback, clock=self._steady_clock)

    # -- parameters ------------------------------------------------------------------
    def _check_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in PARAMETER_FIELDS}
        current = config_parameters(self.config)
        for name in READ_ONLY:
            if name in changes and changes[name] != current[name]:
                return SetParametersResult(successful=False, reason=f"{name}: fixed while the bag is open")
        try:
            recorder_config({**current, **changes})
        except RecorderConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        changes = {p.name: p.value for p in parameters if p.name in PARAMETER_FIELDS}
        if not changes:
            return
        new = recorder_config({**config_parameters(self.config), **changes})
        old, self.config = self.config, new
        if (new.include_regex, new.exclude_regex) != (old.include_regex, old.exclude_regex):
            self._filter = TopicFilter(new.include_regex, new.exclude_regex)
        if new.discovery_period_s != old.discovery_period_s and self._discovering:
            self.destroy_timer(self._discovery_timer)
            self._discovery_timer = self._steady_timer(new.discovery_period_s, self.discover)
        if new.flush_period_s != old.flush_period_s and not self._closed:
            self.destroy_timer(self._flush_timer)
            self._flush_timer = self._steady_timer(new.flush_period_s, self._flush)
        # Once discovery stopped (draining, closed) the diagnostics timer stays off.
        if new.diagnostics_period_s != old.diagnostics_period_s and self._discovering:
            self.destroy_timer(self._diagnostics_timer)
            self._diagnostics_timer = self._steady_timer(new.diagnostics_period_s, self.publish_diagnostics)

    # -- discovery -------------------------------------------------------------------
    def discover(self) -> List[str]:
        """Subscribe to new matching topics that have a publisher; returns the new topics."""
        if not self._discovering or self._closed:
            return []
        new = []
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or topic in self._skipped:
                continue
            if not self._filter.matches(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # wait for a publisher: its QoS (durability) decides the match
            if self._subscribe(topic, types, publishers):
                new.append(topic)
        return new

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped[topic] = reason
        self.get_logger().warning(f"not recording {topic}: {reason}")

    def _subscribe(self, topic: str, types: Sequence[str], publishers) -> bool:
        msgtype = publishers[0].topic_type
        if len(set(types)) > 1:
            self.get_logger().warning(
                f"{topic} is published with several types {list(types)}; recording {msgtype} only"
            )
        try:
            msg_class = _message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as err:
            self._skip(
                topic, f"no Python type support for {msgtype} ({err}); rclpy cannot subscribe without it"
            )
            return False
        definition = message_definition(msgtype)
        offered_hash = str(publishers[0].topic_type_hash)
        if definition.source == "unknown":
            self.get_logger().warning(
                f"{topic}: message type {msgtype} is neither in rosbags' Jazzy typestore nor "
                f"found as a .msg file under share/; recording the raw CDR bytes with an empty "
                "definition (bag readers cannot decode this topic)"
            )
        elif definition.source == "share":
            self.get_logger().info(
                f"{topic}: {msgtype} is not in rosbags' Jazzy typestore; "
                "definition taken from the installed interface files"
            )
        if (
            definition.source != "unknown"
            and offered_hash.startswith("RIHS01_")
            and offered_hash != definition.rihs01
        ):
            self.get_logger().warning(
                f"{topic}: type hash of {msgtype} differs between the publisher "
                f"({offered_hash}) and the definition written to the bag ({definition.rihs01})"
            )
        profiles = [p.qos_profile for p in publishers]
        qos = recording_qos(profiles, self.config.queue_depth)
        connection = self._bag.add_topic(
            topic, msgtype, offered_qos=[_rosbags_qos(p) for p in profiles], definition=definition
        )
        callback = self._writer_callback(connection)
        self._subscriptions_by_topic[topic] = self.create_subscription(
            msg_class, topic, callback, qos, raw=True
        )
        self._recorded[topic] = {
            "type": msgtype,
            "definition": definition.source,
            "reliability": qos.reliability.name.lower(),
            "durability": qos.durability.name.lower(),
            "depth": str(qos.depth),
        }
        self.get_logger().info(
            f"recording {topic} [{msgtype}] {qos.reliability.name.lower()}, "
            f"{qos.durability.name.lower()}, depth {qos.depth}"
        )
        return True

    def _writer_callback(self, connection) -> Callable[[bytes], None]:
        # The hot path (up to ~10k messages/s per topic in lockstep): no deserialisation,
        # no Python Time object, two bound-method calls.
        write = self._bag.write
        get_now = self._clock_handle.get_now
        if connection.msgtype == OBSERVATION_BATCH_TYPE:
            samples, topic = self._samples, connection.topic
            samples[topic] = 0

            def on_batch(data: bytes) -> None:
                try:
                    write(connection, get_now().nanoseconds, data)
                except BagDiskFull as full:
                    self._stop_recording(full)
                    return
                samples[topic] += sample_count(data)

            return on_batch

        def on_message(data: bytes) -> None:
            try:
                write(connection, get_now().nanoseconds, data)
            except BagDiskFull as full:
                self._stop_recording(full)

        return on_message

    def _flush(self) -> None:
        try:
            self._bag.flush()
        except BagDiskFull as full:
            self._stop_recording(full)

    def _stop_recording(self, full: BagDiskFull) -> None:
        """The disk is full: close the bag for what it holds, say so once, go on reporting."""
        if self.recording_stopped is not None:
            return
        total = self.total_messages
        self.recording_stopped = (
            f"disk full: {full.path} ({full.free_bytes} bytes free); recording stopped after {total} messages"
        )
        self._bag.set_custom_data(
            "hls.disk_full",
            json.dumps(
                {
                    "free_bytes": full.free_bytes,
                    "messages": total,
                    "stopped_at_ns": self.get_clock().now().nanoseconds,
                }
            ),
        )
        try:
            self.close()
            closed = f"closed: readable up to here (`hls report {full.path}`)"
        except BagDiskFull as no_room:
            closed = str(no_room)
        then = (
            "the run is stopped (on_disk_full: stop_run)"
            if self.config.on_disk_full == "stop_run"
            else "the graph goes on"
        )
        self.get_logger().error(f"{self.recording_stopped}; the bag is {closed}; {then}")
        # The status goes on being reported, so that a supervisor that joins late sees it.
        self._diagnostics_timer = self._steady_timer(
            self.config.diagnostics_period_s, self.publish_diagnostics
        )
        self.publish_diagnostics()

    # -- status ----------------------------------------------------------------------
    @property
    def message_counts(self) -> Dict[str, int]:
        """``{topic: messages written}``."""
        return self._bag.message_counts()

    @property
    def sample_counts(self) -> Dict[str, int]:
        """``{topic: samples written}`` of the ``ObservationBatch`` topics."""
        return dict(self._samples)

    @property
    def total_messages(self) -> int:
        return sum(self._bag.message_counts().values())

    @property
    def recorded_topics(self) -> Dict[str, Dict[str, str]]:
        return dict(self._recorded)

    @property
    def skipped_topics(self) -> Dict[str, str]:
        return dict(self._skipped)

    def publish_diagnostics(self) -> None:
        if self.recording_stopped is not None:
            status = DiagnosticStatus(
                level=DiagnosticStatus.ERROR,
                name=f"{self.get_name()}: bag",
                hardware_id=str(self.bag_path),
                message=f"recording stopped: {self.recording_stopped}",
                values=[
                    KeyValue(key="bag_path", value=str(self.bag_path)),
                    KeyValue(key="recording", value="stopped"),
                    KeyValue(key="on_disk_full", value=self.config.on_disk_full),
                    KeyValue(key="free_bytes", value=str(free_bytes(self.bag_path))),
                ],
            )
            array = DiagnosticArray(status=[status])
            array.header.stamp = self.get_clock().now().to_msg()
            self._diagnostics.publish(array)
            return
        if self._closed:
            return
        counts = self.message_counts
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self._skipped else DiagnosticStatus.OK,
            name=f"{self.get_name()}: bag",
            hardware_id=str(self.bag_path),
            message=(
                f"{len(counts)} topics, {sum(counts.values())} messages"
                + (f", {len(self._skipped)} topics not recordable" if self._skipped else "")
            ),
        )
        values = [
            KeyValue(key="bag_path", value=str(self.bag_path)),
            KeyValue(key="recording", value="running"),
            KeyValue(key="messages", value=str(sum(counts.values()))),
            KeyValue(key="chunks_written", value=str(self._bag.chunks_written)),
            KeyValue(key="discovering", value=str(self._discovering).lower()),
        ]
        values += [KeyValue(key=f"count {topic}", value=str(n)) for topic, n in sorted(counts.items())]
        values += [
            KeyValue(key=f"samples {topic}", value=str(n)) for topic, n in sorted(self._samples.items())
        ]
        values += [
            KeyValue(key=f"skipped {topic}", value=reason) for topic, reason in sorted(self._skipped.items())
        ]
        status.values = values
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    # -- shutdown --------------------------------------------------------------------
    def stop_discovery(self) -> None:
        """Subscribe to no new topic from now on."""
        if self._discovering:
            self._discovering = False
            self.destroy_timer(self._discovery_timer)

    def drain(
        self,
        executor,
        idle_s: Optional[float] = None,
        timeout_s: Optional[float] = None,
        abort: Callable[[], bool] = lambda: False,
    ) -> int:
        """Spin ``executor`` until no message arrived for ``idle_s`` (or ``timeout_s`` passed,
        or ``abort()`` is true, e.g. after a second Ctrl-C).

        The recorder's own diagnostics stop first: it records them, and they would keep
        the bag from ever going idle.

        Returns
        -------
        int
            Messages taken while draining.
        """
        idle_s = self.config.drain_idle_s if idle_s is None else idle_s
        timeout_s = self.config.drain_timeout_s if timeout_s is None else timeout_s
        self.destroy_timer(self._diagnostics_timer)
        start = last_change = time.monotonic()
        first = last_total = self.total_messages
        while not abort():
            executor.spin_once(timeout_sec=min(0.02, idle_s))
            now = time.monotonic()
            total = self.total_messages
            if total != last_total:
                last_total, last_change = total, now
            elif now - last_change >= idle_s:
                break
            if now - start >= timeout_s:
                self.get_logger().warning(
                    f"drain: messages still arriving after {timeout_s} s "
                    "(drain.timeout_s); closing the bag anyway"
                )
                break
        self.get_logger().info(f"drained {last_total - first} messages in {time.monotonic() - start:.2f} s")
        return last_total - first

    def close(self) -> Path:
        """Write the metadata (custom_data included) and close the bag. Idempotent."""
        if self._closed:
            self.destroy_timer(self._diagnostics_timer)  # the status after a disk-full stop
            return self.bag_path
        self.stop_discovery()
        for timer in (self._flush_timer, self._diagnostics_timer):
            self.destroy_timer(timer)
        for subscription in self._subscriptions_by_topic.values():
            self.destroy_subscription(subscription)
        self._closed = True
        self._write_custom_data()
        counts = self._bag.message_counts()
        self._bag.close()
        self.get_logger().info(
            f"closed {self.bag_path}: {sum(counts.values())} messages on {len(counts)} topics"
        )
        return self.bag_path

    def finish(self, executor, abort: Callable[[], bool] = lambda: False) -> Path:
        """Stop discovering, drain ``executor``, close the bag; the SIGINT/SIGTERM sequence."""
        self.stop_discovery()
        self.drain(executor, abort=abort)
        return self.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()

    def _write_custom_data(self) -> None:
        info = {
            "config": asdict(self.config),
            "bag_path": str(self.bag_path),
            "recording_stopped": self.recording_stopped,
            "use_sim_time": bool(self.get_parameter("use_sim_time").value),
            "timestamps": "node clock at receipt (sim time under use_sim_time); "
            "header stamps are the precise sample times",
            "topics": self._recorded,
            "skipped": self._skipped,
        }
        self._bag.set_custom_data("hls.recorder", json.dumps(info, sort_keys=True))


# --------------------------------------------------------------------------------------
# Process entry point
# --------------------------------------------------------------------------------------


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``recorder``: record until SIGINT/SIGTERM, then drain, close the bag, exit 0.

    Returns 2 (with the reason on stderr) for an invalid parameter or an existing bag.
    """
    from hls_common.node_main import run_node

    def drain_and_close(node: "RecorderNode", executor, signals) -> None:
        node.get_logger().info("draining and closing (a second signal skips the drain)")
        node.finish(executor, abort=lambda: signals.count > 1)

    return run_node(
        args,
        "recorder",
        "Record every topic of the graph into a rosbag2 bag (MCAP, metadata "
        "version 9); SIGINT/SIGTERM drain and close it.",
        "config/recorder.yaml of hls_tools",
        RecorderNode,
        (ParameterError, BagError),
        lambda node: node.config.executor,
        finish=drain_and_close,
        invalid_exit_code=2,
    )


if __name__ == "__main__":
    sys.exit(main())
