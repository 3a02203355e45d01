"""A minimal Foxglove WebSocket client (``websockets``) for the live view's tests and benchmark.

It speaks what the Foxglove app speaks to a ``foxglove.sdk.v1`` server: JSON control
messages (``serverInfo``, ``advertise``, ``subscribe``, ``getParameters``,
``setParameters``, ``parameterValues``, ``status``) and binary message data (opcode 1:
``uint32`` subscription id, ``uint64`` log time [ns], the payload). Messages are decoded
with rosbags from the advertised ``ros2msg`` schema only: nothing about the types is
known in advance.
"""

from __future__ import annotations

import json
import re
import struct
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

SUBPROTOCOL = "foxglove.sdk.v1"
_MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")
#: The server's status when a subscription names a channel it does not hold (yet).
_UNKNOWN_CHANNEL = re.compile(r"Unknown channel ID: (\d+)")


@dataclass
class Received:
    """One binary message: when it arrived [s, monotonic], its log time [ns], its payload."""

    arrival_s: float
    log_time_ns: int
    payload: bytes


@dataclass
class FoxgloveClient:
    """A connection to a live-view server; call :meth:`pump` to take what it sends."""

    url: str
    ws: Any = None
    server_info: Dict[str, Any] = field(default_factory=dict)
    channels: Dict[str, Dict[str, Any]] = field(default_factory=dict)  # by topic
    received: Dict[str, List[Received]] = field(default_factory=dict)  # by topic
    statuses: List[Dict[str, Any]] = field(default_factory=list)
    parameter_values: Dict[str, List[Dict[str, Any]]] = field(default_factory=dict)  # by request id
    _topic_of_subscription: Dict[int, str] = field(default_factory=dict)
    _connection: Any = None

    def connect(self, timeout_s: float = 10.0) -> "FoxgloveClient":
        from websockets.sync.client import connect

        self._connection = connect(
            self.url, subprotocols=[SUBPROTOCOL], open_timeout=timeout_s, max_size=None
        )
        self.ws = self._connection.__enter__()
        return self

    def close(self) -> None:
        if self.ws is not None:
            self._connection.__exit__(None, None, None)
            self.ws = None

    def pump(self, until: Callable[[], bool] = lambda: False, timeout_s: float = 1.0) -> bool:
        """Take messages until ``until()`` is true (returns True) or ``timeout_s`` passed."""
        deadline = time.monotonic() + timeout_s
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return until()
            try:
                message = self.ws.recv(timeout=min(left, 0.05))
            except TimeoutError:
                continue
            self._take(message)
        return True

    def _take(self, message) -> None:
        if isinstance(message, bytes):
            if message[0] == _MESSAGE_DATA:
                _op, subscription, log_time_ns = _HEADER.unpack_from(message, 0)
                topic = self._topic_of_subscription.get(subscription)
                if topic is not None:
                    self.received.setdefault(topic, []).append(
                        Received(time.monotonic(), log_time_ns, message[_HEADER.size :])
                    )
            return
        data = json.loads(message)
        op = data.get("op")
        if op == "serverInfo":
            self.server_info = data
        elif op == "advertise":
            for channel in data["channels"]:
                self.channels[channel["topic"]] = channel
        elif op == "unadvertise":
            ids = set(data["channelIds"])
            self.channels = {t: c for t, c in self.channels.items() if c["id"] not in ids}
        elif op == "status":
            self.statuses.append(data)
            self._subscribe_again_if_refused(data.get("message", ""))
        elif op == "parameterValues":
            self.parameter_values.setdefault(data.get("id") or "", []).extend(data["parameters"])

    def subscribe(self, *topics: str) -> None:
        """Subscribe to advertised channels (subscription id = channel id)."""
        channel_ids = []
        for topic in topics:
            channel_id = self.channels[topic]["id"]
            self._topic_of_subscription[channel_id] = topic
            channel_ids.append(channel_id)
        self._send_subscriptions(channel_ids)

    def _send_subscriptions(self, channel_ids: List[int]) -> None:
        subscriptions = [{"id": channel_id, "channelId": channel_id} for channel_id in channel_ids]
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def _subscribe_again_if_refused(self, status: str) -> None:
        """A subscription sent the moment a channel's advertisement arrived has come back
        "Unknown channel ID" for that very channel, with the bridge busy under a loaded
        test run. The channel was advertised to this client, so ask again, as a user
        would click the topic a second time."""
        match = _UNKNOWN_CHANNEL.fullmatch(status)
        if match is None:
            return
        channel_id = int(match.group(1))
        if channel_id in self._topic_of_subscription:
            self._send_subscriptions([channel_id])

    def get_parameters(self, names: List[str], request_id: str) -> None:
        self.ws.send(json.dumps({"op": "getParameters", "parameterNames": names, "id": request_id}))

    def set_parameters(self, values: Dict[str, Any], request_id: str) -> None:
        self.ws.send(
            json.dumps(
                {
                    "op": "setParameters",
                    "id": request_id,
                    "parameters": [{"name": n, "value": v} for n, v in values.items()],
                }
            )
        )

    def advertise_client_channel(self, channel_id: int, topic: str, schema_name: str) -> None:
        """Advertise a channel this client publishes on (ClientPublish), CDR-encoded."""
        self.ws.send(
            json.dumps(
                {
                    "op": "advertise",
                    "channels": [
                        {"id": channel_id, "topic": topic, "encoding": "cdr", "schemaName": schema_name}
                    ],
                }
            )
        )

    def publish(self, channel_id: int, payload: bytes) -> None:
        """Client message data (opcode 1: ``uint32`` channel id, the payload)."""
        self.ws.send(struct.pack("<BI", _MESSAGE_DATA, channel_id) + payload)

    def decoder(self, topic: str) -> Callable[[bytes], Any]:
        """A CDR decoder for ``topic`` built from its advertised schema alone."""
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        channel = self.channels[topic]
        assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg", channel
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
        name = channel["schemaName"]
        return lambda payload: store.deserialize_cdr(payload, name)


def live_view_port(log_path, timeout_s: float = 30.0, alive: Optional[Callable[[], bool]] = None) -> int:
    """The port a ``foxglove_bridge`` logged ("live view at ws://host:PORT")."""
    import re
    from pathlib import Path

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = re.search(r"live view at ws://[^:]+:(\d+)", Path(log_path).read_text(errors="replace"))
        if found:
            return int(found.group(1))
        if alive is not None and not alive():
            break
        time.sleep(0.05)
    raise AssertionError(f"no live-view port in {log_path}:\n" + Path(log_path).read_text(errors="replace"))
