"""Foxglove parameter requests answered by the nodes' ROS parameter services.

The Foxglove SDK calls its server listener on its own threads. :class:`ParameterGateway`
turns a get or set request into ``GetParameters`` / ``SetParameters`` /
``ListParameters`` requests to the target nodes (rclpy's ``AsyncParameterClient``), whose
answers the node's executor delivers on its own thread; the SDK thread only waits on the
futures, for at most ``timeout_s`` per request, so neither thread blocks the other forever.
The clients are created on the executor thread (:meth:`ParameterGateway.add_node`, from the
node's discovery timer), never from an SDK thread.

Errors (a refused value with the node's reason, an unknown node or parameter, a node that
does not answer in time) go to ``report_error``; the bridge sends them to the client as an
error status. Names: :mod:`.parameter_names`.
"""

from __future__ import annotations

import re
import threading
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from .parameter_names import NOT_SET, foxglove_parameter, qualified_name, ros_value, split_name

__all__ = ["ParameterGateway"]

#: How often the waiting SDK thread looks at its futures [s].
_POLL_S = 0.002
#: The service clients of an rclpy AsyncParameterClient that the gateway calls.
_SERVICE_CLIENTS = (
    "_get_parameter_client",
    "_set_parameter_client",
    "_list_parameter_client",
    "_get_parameter_types_client",
)


class ParameterGateway:
    """Get and set the parameters of a set of ROS nodes on behalf of Foxglove clients.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose executor delivers the services' answers.
    timeout_s : float
        Longest wait for the answers to one client request [s].
    exclude_regex : str
        ROS parameter names never offered (full match; ``''``: none).
    report_error : callable
        ``report_error(message)`` for every error a request meets.
    """

    def __init__(
        self, node, timeout_s: float, exclude_regex: str, report_error: Callable[[str], None]
    ) -> None:
        self._node = node
        self._timeout_s = float(timeout_s)
        self._exclude = re.compile(exclude_regex) if exclude_regex else None
        self._report_error = report_error
        self._clients: Dict[str, Any] = {}
        self._types: Dict[Tuple[str, str], int] = {}
        self._lock = threading.Lock()

    # -- targets (executor thread) -----------------------------------------------------
    @property
    def nodes(self) -> List[str]:
        """Fully qualified names of the nodes served, in the order they were added."""
        with self._lock:
            return list(self._clients)

    def add_node(self, fully_qualified_name: str) -> bool:
        """Serve the parameters of ``fully_qualified_name``; True if it is new. Call it from
        the executor's thread (the node's discovery timer)."""
        from rclpy.parameter_client import AsyncParameterClient

        with self._lock:
            if fully_qualified_name in self._clients:
                return False
        client = AsyncParameterClient(self._node, fully_qualified_name)
        with self._lock:
            self._clients[fully_qualified_name] = client
        return True

    def offered(self, parameter: str) -> bool:
        """False for a ROS parameter name that ``exclude_regex`` leaves out."""
        return not (self._exclude is not None and self._exclude.fullmatch(parameter))

    def destroy(self) -> None:
        """Serve no node any more (the node destroys the service clients with itself)."""
        with self._lock:
            self._clients = {}

    # -- requests (SDK threads) ------------------------------------------------------
    def _client(self, node: str):
        with self._lock:
            return self._clients.get(node)

    def _wait(self, futures: Dict[str, Any], deadline: float, what: str) -> Dict[str, Any]:
        """``{node: result}`` of the futures done by ``deadline``; the others are reported
        and their requests dropped."""
        results: Dict[str, Any] = {}
        pending = dict(futures)
        while pending and time.monotonic() < deadline:
            for node, future in list(pending.items()):
                if future.done():
                    del pending[node]
                    try:
                        results[node] = future.result()
                    except Exception as err:  # noqa: BLE001 - a failed service call
                        self._report_error(f"{node}: {what} failed: {err}")
            if pending:
                time.sleep(_POLL_S)
        for node, future in pending.items():
            client = self._client(node)
            # Drop the request, so that a node that never answers leaves nothing behind
            # (AsyncParameterClient has no public accessor for its service clients).
            for attribute in _SERVICE_CLIENTS:
                service_client = getattr(client, attribute, None)
                if service_client is not None:
                    service_client.remove_pending_request(future)
            self._report_error(
                f"{node}: no answer to {what} within {self._timeout_s:g} s (parameters.timeout_s)"
            )
        return results

    def _group(self, names: Iterable[str]) -> Dict[str, List[str]]:
        by_node: Dict[str, List[str]] = {}
        for name in names:
            try:
                node, parameter = split_name(name)
            except ValueError as err:
                self._report_error(str(err))
                continue
            if self._client(node) is None:
                known = ", ".join(self.nodes) or "none yet"
                self._report_error(f"{name}: no node {node} is served (served: {known})")
                continue
            if not self.offered(parameter):
                self._report_error(f"{name}: not offered (parameters.exclude_regex)")
                continue
            by_node.setdefault(node, []).append(parameter)
        return by_node

    def _get(self, by_node: Dict[str, List[str]], deadline: float) -> List[Any]:
        futures = {node: self._client(node).get_parameters(names) for node, names in by_node.items() if names}
        found = []
        for node, response in self._wait(futures, deadline, "GetParameters").items():
            for parameter, value in zip(by_node[node], response.values):
                if value.type == NOT_SET:
                    continue
                with self._lock:
                    self._types[(node, parameter)] = value.type
                found.append(foxglove_parameter(qualified_name(node, parameter), value))
        return found

    def get(self, names: Sequence[str]) -> List[Any]:
        """Foxglove parameters for ``names``; every offered parameter of every served node
        when ``names`` is empty (what the Foxglove app asks for first)."""
        deadline = time.monotonic() + self._timeout_s
        if names:
            return self._get(self._group(names), deadline)
        futures = {}
        for node in self.nodes:
            futures[node] = self._client(node).list_parameters()
        listed = self._wait(futures, deadline, "ListParameters")
        by_node = {
            node: [n for n in response.result.names if self.offered(n)] for node, response in listed.items()
        }
        return self._get(by_node, deadline)

    def _types_of(self, by_node: Dict[str, List[str]], deadline: float) -> None:
        unknown = {
            node: [p for p in names if (node, p) not in self._types] for node, names in by_node.items()
        }
        futures = {
            node: self._client(node).get_parameter_types(names) for node, names in unknown.items() if names
        }
        for node, response in self._wait(futures, deadline, "GetParameterTypes").items():
            for parameter, kind in zip(unknown[node], response.types):
                if kind != NOT_SET:
                    with self._lock:
                        self._types[(node, parameter)] = kind

    def set(self, parameters: Sequence[Any]) -> List[Any]:
        """Set Foxglove parameters on their nodes; returns the values in force afterwards
        (read back, so a refused value shows the one kept). Every refusal is reported with
        the node's reason."""
        from rcl_interfaces.msg import Parameter as RosParameter

        deadline = time.monotonic() + self._timeout_s
        values = {p.name: p.get_value() for p in parameters}
        by_node = self._group(values)
        self._types_of(by_node, deadline)
        requests: Dict[str, List[Any]] = {}
        sent: Dict[str, List[str]] = {}
        for node, names in by_node.items():
            for parameter in names:
                name = qualified_name(node, parameter)
                kind = self._types.get((node, parameter))
                if kind is None:
                    self._report_error(f"{name}: {node} has no parameter {parameter!r}")
                    continue
                try:
                    value = ros_value(name, kind, values[name])
                except ValueError as err:
                    self._report_error(str(err))
                    continue
                requests.setdefault(node, []).append(RosParameter(name=parameter, value=value))
                sent.setdefault(node, []).append(parameter)
        futures = {node: self._client(node).set_parameters(msgs) for node, msgs in requests.items()}
        for node, response in self._wait(futures, deadline, "SetParameters").items():
            for parameter, result in zip(sent[node], response.results):
                if not result.successful:
                    reason = result.reason or "refused (no reason given)"
                    self._report_error(f"{qualified_name(node, parameter)}: refused by {node}: {reason}")
        return self._get(by_node, max(deadline, time.monotonic() + self._timeout_s))

    # -- parameter events (executor thread) ----------------------------------------------
    def event_parameters(self, event) -> Optional[List[Any]]:
        """Foxglove parameters for an ``rcl_interfaces/ParameterEvent`` of a served node
        (new and changed values), or None for another node's event."""
        node = event.node
        if self._client(node) is None:
            return None
        changed = []
        for parameter in (*event.new_parameters, *event.changed_parameters):
            if not self.offered(parameter.name) or parameter.value.type == NOT_SET:
                continue
            with self._lock:
                self._types[(node, parameter.name)] = parameter.value.type
            changed.append(foxglove_parameter(qualified_name(node, parameter.name), parameter.value))
        return changed
