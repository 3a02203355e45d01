"""The live view's parameters (``config/foxglove_bridge.yaml``), validated (no rclpy, no foxglove).

:func:`bridge_config` turns the node's flat ROS parameters into a :class:`BridgeConfig` and
refuses a bad value with a :class:`BridgeConfigError` that names the parameter.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Sequence, Tuple

from hls_common.ament import package_config
from hls_common.errors import ParameterError
from hls_common.params_file import load_ros_params
from hls_common.topics import (
    CONTROLLER_RECORD,
    CONTROLLER_STATE,
    CURRENT_COMMAND,
    DESIGN_RECORD,
    DIAGNOSTICS,
    JOINT_STATES,
    PLANT_STATE,
    REFERENCE,
    REFERENCE_TRAJECTORY,
    normalise_namespace,
)
from hls_common.validation import finite_real, integer, positive_real

__all__ = [
    "NODE_NAME",
    "PACKAGE",
    "AXIS_TOPICS",
    "GLOBAL_TOPICS",
    "EXECUTORS",
    "LOG_TIMES",
    "READ_ONLY",
    "RANGES",
    "BridgeConfigError",
    "BridgeConfig",
    "bridge_config",
    "default_params_path",
    "default_params",
]

NODE_NAME = "foxglove_bridge"
PACKAGE = "hls_tools"
#: The relative topics of each axis that the live view serves (keys of ``max_rate_hz``).
AXIS_TOPICS = (
    JOINT_STATES,
    PLANT_STATE,
    CURRENT_COMMAND,
    CONTROLLER_STATE,
    REFERENCE,
    REFERENCE_TRAJECTORY,
    DESIGN_RECORD,
    CONTROLLER_RECORD,
)
#: Global topics it serves: ``max_rate_hz`` key -> absolute topic.
GLOBAL_TOPICS = {DIAGNOSTICS.lstrip("/"): DIAGNOSTICS}
EXECUTORS = ("events", "single_threaded")
LOG_TIMES = ("header", "receipt")
#: Parameters that only take effect at start-up (the server and its subscriptions).
READ_ONLY = (
    "host",
    "port",
    "namespaces",
    "message_backlog_size",
    "executor",
    "log_time",
    "discovery_period_s",
    *(f"max_rate_hz.{t}" for t in (*AXIS_TOPICS, *GLOBAL_TOPICS)),
    "parameters.nodes",
    "parameters.exclude_regex",
    "parameters.timeout_s",
    "parameters.allow_set",
    "client_publish.allow",
    "client_publish.topics_regex",
)
#: Inclusive ranges of the numeric parameters (their ROS descriptors).
RANGES: Dict[str, Tuple[float, float]] = {
    "port": (0, 65535),
    "message_backlog_size": (1, 10_000_000),
    "discovery_period_s": (0.0, math.inf),
    "parameters.timeout_s": (0.0, math.inf),
    **{f"max_rate_hz.{t}": (0.0, math.inf) for t in (*AXIS_TOPICS, *GLOBAL_TOPICS)},
}


class BridgeConfigError(ParameterError):
    """An invalid live-view parameter; the message starts with the parameter's name."""


@dataclass(frozen=True)
class BridgeConfig:
    """Validated live-view parameters (ROS names in the YAML file).

    Attributes
    ----------
    host : str
        Address of the WebSocket server (``host``).
    port : int
        TCP port (``port``); 0 picks a free one.
    namespaces : tuple of str
        Axis namespaces served (``namespaces``, comma-separated); empty: discovered.
    discovery_period_s : float
        Graph poll period [s].
    message_backlog_size : int
        Messages buffered per client before the oldest is dropped.
    executor : str
        ``'events'`` or ``'single_threaded'``.
    log_time : str
        ``'header'`` or ``'receipt'``.
    max_rate_hz : dict
        ``{relative axis topic or 'diagnostics': rate [Hz]}``; 0 = every message.
    parameter_nodes : tuple of str
        Node names whose parameters are offered, in every served namespace.
    parameter_exclude_regex : str
        ROS parameter names not offered (full match; empty: none).
    parameter_timeout_s : float
        Longest wait for a node's answer [s].
    parameter_allow_set : bool
        A client may set parameters (``parameters.allow_set``, default false).
    client_publish : bool
        A client may publish on ROS topics (``client_publish.allow``, default false).
    client_publish_regex : str
        The topics it may publish on, when allowed (full match).
    """

    host: str
    port: int
    namespaces: Tuple[str, ...]
    discovery_period_s: float
    message_backlog_size: int
    executor: str
    log_time: str
    max_rate_hz: Dict[str, float]
    parameter_nodes: Tuple[str, ...]
    parameter_exclude_regex: str
    parameter_timeout_s: float
    parameter_allow_set: bool = False
    client_publish: bool = False
    client_publish_regex: str = ""

    @property
    def url(self) -> str:
        """``ws://host:port`` as a client opens it."""
        return f"ws://{self.host}:{self.port}"


def _number(params: Mapping[str, Any], name: str) -> float:
    return finite_real(name, params[name], error=BridgeConfigError)


def _positive(params: Mapping[str, Any], name: str) -> float:
    return positive_real(name, params[name], error=BridgeConfigError)


def _integer(params: Mapping[str, Any], name: str) -> int:
    low, high = RANGES[name]
    return integer(name, params[name], minimum=low, maximum=high, error=BridgeConfigError)


def _string(params: Mapping[str, Any], name: str, choices: Sequence[str] = ()) -> str:
    value = params[name]
    if not isinstance(value, str):
        raise BridgeConfigError(name, f"must be a string, got {value!r}")
    if choices and value not in choices:
        raise BridgeConfigError(name, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def _namespaces(params: Mapping[str, Any]) -> Tuple[str, ...]:
    text = _string(params, "namespaces")
    found = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        try:
            namespace = normalise_namespace(item)
        except ValueError as err:
            raise BridgeConfigError("namespaces", str(err)) from None
        if namespace == "/":
            raise BridgeConfigError(
                "namespaces",
                'the root namespace holds no axis topics; name the axes ("/x,/y") or leave it empty',
            )
        found.append(namespace)
    return tuple(dict.fromkeys(found))


def _node_names(params: Mapping[str, Any]) -> Tuple[str, ...]:
    value = params["parameters.nodes"]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise BridgeConfigError("parameters.nodes", f"must be a list of node names, got {value!r}")
    for name in value:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise BridgeConfigError(
                "parameters.nodes",
                f"{name!r} is not a node name (relative, no namespace: it is looked for in every axis)",
            )
    return tuple(value)


def bridge_config(params: Mapping[str, Any]) -> BridgeConfig:
    """Validate flat ROS parameters (dotted names) into a :class:`BridgeConfig`.

    Raises
    ------
    BridgeConfigError
        A missing, unknown, mistyped or out-of-range parameter (named in the message).
    """
    known = set(RANGES) | {
        "host",
        "namespaces",
        "executor",
        "log_time",
        "parameters.nodes",
        "parameters.exclude_regex",
        "parameters.allow_set",
        "client_publish.allow",
        "client_publish.topics_regex",
    }
    unknown = sorted(set(params) - known - {"use_sim_time"})
    if unknown:
        raise BridgeConfigError(unknown[0], "unknown foxglove_bridge parameter")
    missing = sorted(known - set(params))
    if missing:
        raise BridgeConfigError(missing[0], "missing")
    host = _string(params, "host")
    if not host.strip():
        raise BridgeConfigError("host", "must not be empty (127.0.0.1: this machine only)")
    patterns = {
        name: _string(params, name) for name in ("parameters.exclude_regex", "client_publish.topics_regex")
    }
    for name, pattern in patterns.items():
        try:
            re.compile(pattern)
        except re.error as err:
            raise BridgeConfigError(name, f"is not a valid regular expression ({err}): {pattern!r}") from None
    exclude, publish_regex = patterns.values()
    for name in ("parameters.allow_set", "client_publish.allow"):
        if not isinstance(params[name], bool):
            raise BridgeConfigError(name, f"must be true or false, got {params[name]!r}")
    rates = {}
    for topic in (*AXIS_TOPICS, *GLOBAL_TOPICS):
        name = f"max_rate_hz.{topic}"
        rate = _number(params, name)
        if rate < 0.0:
            raise BridgeConfigError(name, f"must be >= 0 Hz (0: every message), got {rate!r}")
        rates[topic] = rate
    return BridgeConfig(
        host=host,
        port=_integer(params, "port"),
        namespaces=_namespaces(params),
        discovery_period_s=_positive(params, "discovery_period_s"),
        message_backlog_size=_integer(params, "message_backlog_size"),
        executor=_string(params, "executor", EXECUTORS),
        log_time=_string(params, "log_time", LOG_TIMES),
        max_rate_hz=rates,
        parameter_nodes=_node_names(params),
        parameter_exclude_regex=exclude,
        parameter_timeout_s=_positive(params, "parameters.timeout_s"),
        parameter_allow_set=params["parameters.allow_set"],
        client_publish=params["client_publish.allow"],
        client_publish_regex=publish_regex,
    )


def default_params_path() -> Path:
    """The package's ``config/foxglove_bridge.yaml``."""
    return package_config(PACKAGE, f"{NODE_NAME}.yaml")


def default_params() -> Dict[str, Any]:
    """Every parameter's default from ``config/foxglove_bridge.yaml`` (validated)."""
    params = dict(load_ros_params(default_params_path(), NODE_NAME))
    bridge_config(params)
    return params
