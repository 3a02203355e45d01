"""The live view's node: the graph's topics and parameters served to Foxglove over WebSocket.

``ros2 run hls_tools foxglove_bridge`` (node name ``foxglove_bridge``, root namespace;
``hls run --view`` starts it beside the graph). The node

- starts a Foxglove WebSocket server (``foxglove-sdk``, subprotocol ``foxglove.sdk.v1``) on
  ``ws://host:port`` (default ``ws://127.0.0.1:8765``), advertising the ``cdr`` encoding
  and the Parameters capability;
- polls the graph every ``discovery_period_s`` and subscribes, raw (``raw=True``, the CDR
  bytes as they are on the wire), to the axis topics of every served namespace
  (``joint_states``, ``true_state``, ``current_command``, ``controller_state``,
  ``reference``, ``reference_trajectory``, ``design_record``, ``controller_record``) and to
  ``/diagnostics``. Each becomes a channel of the same name, ``message_encoding="cdr"``,
  with a ``ros2msg`` schema: the text the recorder writes into MCAP bags
  (:func:`hls_tools.bag.message_definition`), so that a live graph and a bag open the same
  way in the Foxglove app;
- limits each topic to its ``max_rate_hz``, sending the newest sample: a rate-limited
  topic is subscribed best effort with depth 1 by a helper node that no executor spins
  (``_<name>_sampler``, hidden), and polled (:class:`~hls_tools.live.decimator.Decimator`),
  so that a 10 kHz topic costs DDS its delivery but no Python callback per sample. Such a
  topic is subscribed only while a client subscribes to its channel (as the C++
  foxglove_bridge does): with no client looking, the loop's samples do not reach this
  process at all;
- serves an axis's observation sent in batches (``true_state_batch``,
  ``controller_state_batch``: ``observation_batch_steps``) as the per-step channel it stands
  for: each batch taken gives its newest sample, as the per-step message, so that the view
  is the same either way;
- stamps each message with its header stamp (``log_time: header``), so that the live
  timeline is the bag's (sim time in lockstep);
- re-sends the newest message of a channel when a client subscribes to it: the SDK drops
  what is logged before a subscription, and the latched records (the design in force) are
  published once;
- answers the client's parameter requests through the nodes' parameter services
  (:class:`~hls_tools.live.parameter_gateway.ParameterGateway`), naming a parameter
  ``<namespace>/<node>.<parameter>``, and sends every refusal back as an error status.

Subscriptions: a rate-limited topic best effort, depth 1 (the view keeps only the newest
anyway, and the loop's writers are spared a reliable reader's acknowledgements), polled; a
topic whose every publisher is transient local (the records, the trajectory) reliable and
transient local, so that a late bridge still receives it; the others reliable or best
effort like their publishers, depth 100; these two kinds are taken by the node's callbacks.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Set, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hls_common.errors import ParameterError
from hls_common.executors import take_message
from hls_common.node_main import refuse_unknown_overrides
from hls_common.observation_batch import (
    BATCH_SUFFIX,
    BATCHABLE_TOPICS,
    OBSERVATION_BATCH_TYPE,
    sample_message,
)
from hls_common.parameters import declare_parameters, parameter_comments
from hls_common.params_file import load_ros_params

from ..bag import jazzy_typestore, message_definition
from ..recorder_node import recording_qos
from .cdr_stamp import header_stamp_ns, starts_with_header
from .config import (
    AXIS_TOPICS,
    GLOBAL_TOPICS,
    NODE_NAME,
    RANGES,
    READ_ONLY,
    BridgeConfig,
    BridgeConfigError,
    bridge_config,
    default_params_path,
)
from .decimator import Decimator
from .parameter_gateway import ParameterGateway

__all__ = ["FoxgloveBridgeNode", "ServedTopic", "main", "NODE_NAME"]

#: Depth of a subscription that is neither rate limited nor latched: 10 ms at 10 kHz, so a
#: topic sent whole (max_rate_hz 0) survives a short stall of this process.
_DEPTH = 100
_NEWEST_ONLY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


@dataclass
class ServedTopic:
    """One ROS topic served as a Foxglove channel.

    Attributes
    ----------
    topic, msgtype : str
        The ROS topic (also the channel's name) and its type ``pkg/msg/Name``.
    key : str
        Its ``max_rate_hz`` key (the relative axis topic, or ``diagnostics``).
    channel : foxglove.Channel
    decimator : Decimator
    stamped : bool
        The type starts with a ``std_msgs/Header`` (its stamp is the log time).
    newest : bytes or None
        The newest message taken (re-sent when a client subscribes).
    sent : int
        Messages handed to the server.
    """

    topic: str
    msgtype: str
    key: str
    channel: Any
    decimator: Decimator
    stamped: bool
    newest: Optional[bytes] = None
    newest_log_time_ns: int = 0
    sent: int = 0
    subscription: Any = field(default=None, repr=False)
    #: Subscribed only while a client is (a rate-limited loop topic); else from discovery.
    lazy: bool = False
    #: Client subscriptions to the channel (SDK threads count them, the poll applies them).
    clients: int = 0
    msg_class: Any = field(default=None, repr=False)
    qos: Any = field(default=None, repr=False)
    #: The ROS topic subscribed: ``topic``, or ``<topic>_batch`` for batched observation.
    source: str = ""
    #: Batched observation: a batch's CDR -> the CDR of its newest sample (else None).
    unbatch: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.source = self.source or self.topic


def _unbatcher(batch_class: Any, sample_class: Any):
    """A batch's CDR -> the CDR of its newest sample as a ``sample_class`` message
    (:func:`hls_common.observation_batch.sample_message`)."""
    from rclpy.serialization import deserialize_message, serialize_message

    def newest_sample(data: bytes) -> bytes:
        batch = deserialize_message(bytes(data), batch_class)
        return serialize_message(sample_message(batch, len(batch.stamp_ns) - 1, sample_class))

    return newest_sample


def _listener(bridge: "FoxgloveBridgeNode"):
    """The SDK's server listener. It runs on the SDK's threads, so it only hands requests to
    the gateway (which waits on futures with a timeout) and flags channels to re-send. The
    SDK calls every method of the protocol: the class derives from it for the defaults."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_subscribe(self, client, channel) -> None:
            bridge.client_subscribed(channel.topic, +1)

        def on_unsubscribe(self, client, channel) -> None:
            bridge.client_subscribed(channel.topic, -1)

        def on_get_parameters(self, client, param_names, request_id=None):
            try:
                return bridge.gateway.get(list(param_names))
            except Exception as err:  # noqa: BLE001 - the SDK would answer nothing, silently
                bridge.report_error(f"get parameters {list(param_names)} failed: {err!r}")
                return []

        def on_set_parameters(self, client, parameters, request_id=None):
            names = [p.name for p in parameters]
            if not bridge.config.parameter_allow_set:
                # Refused: the values in force go back, and the client is told why.
                bridge.report_error(
                    f"setting parameters from Foxglove is off ({names} "
                    "unchanged): start the live view with "
                    "parameters.allow_set: true to allow it"
                )
                try:
                    return bridge.gateway.get(names)
                except Exception:  # noqa: BLE001 - the refusal stands without the values
                    return []
            try:
                return bridge.gateway.set(list(parameters))
            except Exception as err:  # noqa: BLE001 - the SDK would answer nothing, silently
                bridge.report_error(f"set parameters {[p.name for p in parameters]} failed: {err!r}")
                return []

        def on_client_advertise(self, client, channel) -> None:
            bridge.client_advertised(client.id, channel)

        def on_client_unadvertise(self, client, client_channel_id) -> None:
            bridge.client_unadvertised(client.id, client_channel_id)

        def on_message_data(self, client, client_channel_id, data) -> None:
            bridge.client_message(client.id, client_channel_id, bytes(data))

    return Listener()


class FoxgloveBridgeNode(Node):
    """The ``foxglove_bridge`` node; see the module docstring.

    Parameters
    ----------
    node_name : str
    params_file : path, optional
        Source of the declared defaults; default ``config/foxglove_bridge.yaml``.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    BridgeConfigError
        An invalid parameter, or a port the server cannot listen on.
    """

    def __init__(self, node_name: str = NODE_NAME, *, params_file=None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        path = params_file or default_params_path()
        defaults = dict(load_ros_params(path, NODE_NAME))
        bridge_config(defaults)  # the file itself must be valid
        try:
            declare_parameters(
                self,
                defaults,
                comments=parameter_comments(path),
                ranges=RANGES,
                read_only=READ_ONLY,
                error=BridgeConfigError,
            )
            refuse_unknown_overrides(self)
            self.config: BridgeConfig = bridge_config(
                {name: self.get_parameter(name).value for name in defaults}
            )
        except ParameterError:
            Node.destroy_node(self)
            raise
        self._typestore = jazzy_typestore()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._served: Dict[str, ServedTopic] = {}
        self._skipped: Set[str] = set()
        self._namespaces: List[str] = list(self.config.namespaces)
        self._resend: Set[str] = set()
        self._changed: Set[str] = set()
        # Guards the client counts, _resend and _changed (SDK threads and the executor's).
        self._resend_lock = threading.Lock()
        self._newest_stamp_ns: Optional[int] = None
        self._server = None
        # Client publishing (client_publish.allow): the SDK's threads queue, the poll timer
        # creates the publishers and publishes (rclpy's work stays on the executor's thread).
        self._client_lock = threading.Lock()
        self._client_channels: Dict[Tuple[int, int], Any] = {}
        self._client_queue: List[Tuple[str, Any, Optional[bytes]]] = []
        self._client_publishers: Dict[str, Any] = {}
        self.gateway = ParameterGateway(
            self, self.config.parameter_timeout_s, self.config.parameter_exclude_regex, self.report_error
        )
        # The rate-limited topics' subscriptions: on a node of the same context that no
        # executor spins, so that their samples wait in DDS (newest only) until polled.
        # Hidden (leading '_'), and without the command line's arguments: `-r __node:=...`
        # would give it this node's name.
        self._sampler = Node(
            f"_{self.get_name()}_sampler",
            namespace="/",
            context=self.context,
            use_global_arguments=False,
            start_parameter_services=False,
            enable_rosout=False,
        )
        try:
            self._start_server()
        except BridgeConfigError:
            self._sampler.destroy_node()
            Node.destroy_node(self)
            raise
        rates = [r for r in self.config.max_rate_hz.values() if r > 0.0]
        # A quarter of the shortest period: a sample is sent at most that late after its
        # slot opens (100 Hz: polled every 2.5 ms).
        self.poll_period_s = min(0.05, max(0.001, 0.25 / max(rates))) if rates else 0.05
        self._poll_timer = self.create_timer(self.poll_period_s, self.poll, clock=self._steady)
        self._discovery_timer = self.create_timer(
            self.config.discovery_period_s, self.discover, clock=self._steady
        )
        from rcl_interfaces.msg import ParameterEvent

        from hls_common.topics import PARAMETER_EVENTS

        self._events = self.create_subscription(
            ParameterEvent, PARAMETER_EVENTS, self._on_parameter_event, 100
        )
        self.discover()

    # -- server ------------------------------------------------------------------------
    def _start_server(self) -> None:
        import foxglove
        from foxglove.websocket import Capability

        self._foxglove_context = foxglove.Context()
        try:
            # Parameters: read, and set only with parameters.allow_set; ClientPublish only
            # with client_publish.allow (docs/safety.md).
            capabilities = [Capability.Parameters]
            if self.config.client_publish:
                capabilities.append(Capability.ClientPublish)
            self._server = foxglove.start_server(
                name=f"hls {self.get_fully_qualified_name()}",
                host=self.config.host,
                port=self.config.port,
                capabilities=capabilities,
                server_listener=_listener(self),
                supported_encodings=["cdr"],
                context=self._foxglove_context,
                message_backlog_size=self.config.message_backlog_size,
            )
        except Exception as err:  # noqa: BLE001 - the SDK raises its own error types
            raise BridgeConfigError(
                "port", f"cannot serve ws://{self.config.host}:{self.config.port}: {err}"
            ) from None
        self.get_logger().info(
            f"live view at ws://{self.config.host}:{self._server.port} "
            "(Foxglove: Open connection -> Foxglove WebSocket)"
        )

    @property
    def port(self) -> int:
        """The port the server listens on (the chosen one when ``port`` is 0)."""
        return int(self._server.port)

    def report_error(self, message: str) -> None:
        from foxglove.websocket import StatusLevel

        self.get_logger().warning(f"parameter request: {message}")
        if self._server is not None:
            self._server.publish_status(message, StatusLevel.Error)

    # -- discovery -------------------------------------------------------------------
    @property
    def namespaces(self) -> List[str]:
        """The axis namespaces served (configured, or discovered so far)."""
        return list(self._namespaces)

    @property
    def served_topics(self) -> Dict[str, ServedTopic]:
        return dict(self._served)

    def _key_of(self, topic: str) -> Optional[str]:
        """The ``max_rate_hz`` key of a topic served in its namespace, else None."""
        for key, absolute in GLOBAL_TOPICS.items():
            if topic == absolute:
                return key
        namespace, _, relative = topic.rpartition("/")
        if relative not in AXIS_TOPICS or not namespace:
            return None
        if self.config.namespaces and namespace not in self.config.namespaces:
            return None
        return relative

    def discover(self) -> List[str]:
        """Serve new matching topics that have a publisher and offer the parameters of the
        nodes found in the served namespaces; returns the topics added."""
        added = []
        for source, types in self.get_topic_names_and_types():
            # An observation sent in batches is served as the per-step topic it stands for.
            batched = source.endswith(BATCH_SUFFIX) and OBSERVATION_BATCH_TYPE in types
            topic = source[: -len(BATCH_SUFFIX)] if batched else source
            if topic in self._served or topic in self._skipped:
                continue
            key = self._key_of(topic)
            if key is None or (batched and key not in BATCHABLE_TOPICS):
                continue
            publishers = self.get_publishers_info_by_topic(source)
            if not publishers:
                continue
            msgtype = BATCHABLE_TOPICS[key] if batched else publishers[0].topic_type
            if self._serve(topic, key, msgtype, publishers, source=source if batched else None):
                added.append(topic)
                namespace = topic.rpartition("/")[0]
                if key in AXIS_TOPICS and namespace not in self._namespaces:
                    self._namespaces.append(namespace)
        present = {(ns.rstrip("/") or "") + "/" + name for name, ns in self.get_node_names_and_namespaces()}
        for namespace in self._namespaces:
            for name in self.config.parameter_nodes:
                fully_qualified = f"{namespace}/{name}"
                if fully_qualified in present and self.gateway.add_node(fully_qualified):
                    self.get_logger().info(
                        f"parameters of {fully_qualified} offered as '{fully_qualified}.<parameter>'"
                    )
        return added

    def _qos(self, key: str, publishers) -> QoSProfile:
        profiles = [p.qos_profile for p in publishers]
        if all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles):
            return recording_qos(profiles, 1)
        if self.config.max_rate_hz[key] > 0.0:
            return _NEWEST_ONLY
        return recording_qos(profiles, _DEPTH)

    def _serve(self, topic: str, key: str, msgtype: str, publishers, source: Optional[str] = None) -> bool:
        import foxglove

        from ..recorder_node import _message_class

        try:
            msg_class = _message_class(msgtype)
            if source is not None:  # the batch is taken, its newest sample sent
                batch_class = _message_class(OBSERVATION_BATCH_TYPE)
                unbatch = _unbatcher(batch_class, msg_class)
                msg_class = batch_class
        except (ImportError, AttributeError, ValueError) as err:
            self._skipped.add(topic)
            self.get_logger().warning(f"not serving {topic}: no Python type support for {msgtype} ({err})")
            return False
        definition = message_definition(msgtype)
        if definition.source == "unknown":
            self._skipped.add(topic)
            self.get_logger().warning(
                f"not serving {topic}: no message definition for {msgtype} (a client could not decode it)"
            )
            return False
        channel = foxglove.Channel(
            topic,
            message_encoding="cdr",
            context=self._foxglove_context,
            schema=foxglove.Schema(name=msgtype, encoding="ros2msg", data=definition.msgdef.encode()),
        )
        served = ServedTopic(
            topic,
            msgtype,
            key,
            channel,
            Decimator(self.config.max_rate_hz[key]),
            starts_with_header(msgtype, self._typestore),
        )
        qos = self._qos(key, publishers)
        served.msg_class, served.qos = msg_class, qos
        if source is not None:
            served.source, served.unbatch = source, unbatch
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        if served.decimator.limited and not latched:
            # A loop topic: its 10 kHz reach this process only while a client looks at it
            # (subscribed at the next poll after the client's subscription).
            served.lazy = True
        elif served.decimator.limited:
            served.subscription = self._sample(served)
        else:
            served.subscription = self.create_subscription(
                msg_class, served.source, self._callback(served), qos, raw=True
            )
        with self._resend_lock:
            self._served[topic] = served
        rate = served.decimator.max_rate_hz
        self.get_logger().info(
            f"serving {topic} [{msgtype}]{' from ' + source if source else ''} "
            f"{'at most %g Hz' % rate if rate else 'every message'}, "
            f"{qos.reliability.name.lower()} depth {qos.depth}"
        )
        return True

    # -- data path -------------------------------------------------------------------
    def _log_time_ns(self, served: ServedTopic, data: bytes) -> int:
        if self.config.log_time == "header":
            if served.stamped:
                stamp = header_stamp_ns(data)
                if stamp is not None:
                    self._newest_stamp_ns = stamp
                    return stamp
            if self._newest_stamp_ns is not None:
                return self._newest_stamp_ns
        return self.get_clock().now().nanoseconds

    def _send(self, served: ServedTopic, data: bytes, log_time_ns: int) -> None:
        served.channel.log(data, log_time=log_time_ns)
        served.sent += 1

    def _take(self, served: ServedTopic, data: bytes) -> int:
        """Keep ``data`` as the topic's newest message; returns its log time [ns]."""
        log_time_ns = self._log_time_ns(served, data)
        served.newest, served.newest_log_time_ns = data, log_time_ns
        return log_time_ns

    def _callback(self, served: ServedTopic):
        """The subscription callback of a topic sent whole (not rate limited)."""

        def on_message(data: bytes) -> None:
            data = bytes(data) if served.unbatch is None else served.unbatch(data)
            self._send(served, data, self._take(served, data))

        return on_message

    def _sample(self, served: ServedTopic):
        """A subscription of the unspun sampler node, polled by :meth:`poll` (its callback is
        never called)."""
        return self._sampler.create_subscription(
            served.msg_class, served.source, lambda _data: None, served.qos, raw=True
        )

    def client_subscribed(self, topic: str, change: int) -> None:
        """A client subscribed to (``+1``) or left (``-1``) the channel of ``topic``; called
        from an SDK thread. A subscription also sends the topic's newest message again at
        the next poll: the SDK drops what was logged before it."""
        with self._resend_lock:
            served = self._served.get(topic)
            if served is None:
                return
            served.clients = max(0, served.clients + change)
            self._changed.add(topic)
            if change > 0:
                self._resend.add(topic)

    def _apply_client_changes(self) -> None:
        with self._resend_lock:
            changed, self._changed = self._changed, set()
            wanted = {topic: self._served[topic].clients > 0 for topic in changed}
        for topic, watched in wanted.items():
            served = self._served[topic]
            if not served.lazy:
                continue
            if watched and served.subscription is None:
                served.subscription = self._sample(served)
            elif not watched and served.subscription is not None:
                self._sampler.destroy_subscription(served.subscription)
                served.subscription = None

    # -- client publishing (client_publish.allow) -----------------------------------------
    def client_advertised(self, client_id: int, channel) -> None:
        """A client advertised a channel (SDK thread): refused unless allowed for its topic."""
        import re

        if not self.config.client_publish or not re.fullmatch(
            self.config.client_publish_regex, channel.topic
        ):
            self.report_error(
                f"client publishing on {channel.topic} refused "
                f"(client_publish.allow: {str(self.config.client_publish).lower()}, "
                f"topics_regex {self.config.client_publish_regex!r})"
            )
            return
        if channel.encoding != "cdr" or not channel.schema_name:
            self.report_error(
                f"client channel {channel.topic}: only ROS 2 messages in cdr can "
                f"be published, got encoding {channel.encoding!r}"
            )
            return
        with self._client_lock:
            self._client_channels[(client_id, channel.id)] = channel
            self._client_queue.append((channel.topic, channel.schema_name, None))

    def client_unadvertised(self, client_id: int, channel_id: int) -> None:
        with self._client_lock:
            self._client_channels.pop((client_id, channel_id), None)

    def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        with self._client_lock:
            channel = self._client_channels.get((client_id, channel_id))
            if channel is not None:
                self._client_queue.append((channel.topic, channel.schema_name, data))

    def _publish_client_messages(self) -> None:
        with self._client_lock:
            queue, self._client_queue = self._client_queue, []
        for topic, schema_name, data in queue:
            publisher = self._client_publishers.get(topic)
            if publisher is None:
                package, _, name = schema_name.replace("/msg/", "/").partition("/")
                try:
                    module = __import__(f"{package}.msg", fromlist=[name])
                    publisher = self.create_publisher(getattr(module, name), topic, 10)
                except (ImportError, AttributeError) as err:
                    self.report_error(f"client channel {topic}: unknown type {schema_name} ({err})")
                    continue
                self._client_publishers[topic] = publisher
                self.get_logger().info(f"a Foxglove client publishes on {topic} [{schema_name}]")
            if data is not None:
                publisher.publish(data)  # the client's CDR bytes, as they came

    def poll(self) -> None:
        """Take and send the newest sample of every rate-limited topic that is due, and the
        re-sends asked for."""
        self._apply_client_changes()
        if self._client_queue:
            self._publish_client_messages()
        now = time.monotonic()
        for served in list(self._served.values()):
            decimator = served.decimator
            subscription = served.subscription
            if subscription is None or not (decimator.limited and decimator.due(now)):
                continue
            taken = take_message(subscription)  # raw: the sampler's subscriptions are
            if taken is None:
                continue  # nothing new: due again as soon as a sample arrives
            data = bytes(taken) if served.unbatch is None else served.unbatch(taken)
            self._send(served, data, self._take(served, data))
            decimator.mark_sent(now)
        with self._resend_lock:
            resend, self._resend = self._resend, set()
        for topic in resend:
            served = self._served.get(topic)
            if served is not None and served.newest is not None:
                self._send(served, served.newest, served.newest_log_time_ns)

    # -- parameters ------------------------------------------------------------------
    def _on_parameter_event(self, event) -> None:
        changed = self.gateway.event_parameters(event)
        if changed and self._server is not None:
            self._server.publish_parameter_values(changed)

    # -- shutdown --------------------------------------------------------------------
    def destroy_node(self) -> None:
        if self._server is not None:
            self._server.stop()
            self._server = None
        for served in self._served.values():
            served.channel.close()
        self.gateway.destroy()
        self._sampler.destroy_node()
        super().destroy_node()


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``foxglove_bridge``: serve until SIGINT/SIGTERM, then stop, exit 0.

    Returns 1 (with the reason on stderr) for an invalid parameter or a port in use.
    """
    from hls_common.node_main import run_node

    return run_node(
        args,
        NODE_NAME,
        "Live view: serve the graph's topics (CDR, ros2msg schemas) and the nodes' "
        "parameters to the Foxglove app over WebSocket (ws://127.0.0.1:8765).",
        "config/foxglove_bridge.yaml of hls_tools",
        FoxgloveBridgeNode,
        (ParameterError,),
        lambda node: node.config.executor,
    )


if __name__ == "__main__":
    sys.exit(main())
