"""The exclusive claim on a command topic: one controller moves an axis, anyone else is a fault.

ros2_control gives each command interface to exactly one controller. Plain DDS has no such
rule: any process in the domain can publish on ``current_command``, and a drive that applies
whatever arrives is moved by a stray test node as readily as by its controller. The drive
(the simulator, any drive node that listens on the topic) therefore keeps a claim:

* the claim belongs to one publisher, identified by its GID, of the one node the drive was
  configured with (``command_claim.controller``, default ``<namespace>/hls_controller``):
  the first such publisher the graph shows. It is released when that publisher leaves the
  graph, and the next publisher of that node takes it (a restarted controller);
* every other publisher on the topic is an *intruder*: a node of another name, a second
  publisher of the controller's name (a second controller started in the same namespace),
  or a writer matched to the drive's reader that the graph does not name yet;
* while an intruder is there the claim is *faulted*: the drive reports the intruders by
  node name and GID, counts the episode and every command it refuses, and, by default,
  applies 0 A until the intruder is gone.

Why by graph and matched count, and not per message: the rclpy of ROS 2 Jazzy (7.1) gives a
subscription callback a ``MessageInfo`` with the source and receipt time stamps and the
publication and reception sequence numbers, but not the publisher's GID (rmw has it; rclpy
does not pass it on), so a message cannot be attributed to its writer. A reader only
receives from the writers it is matched to, and ``Subscription.get_publisher_count()``
counts them, cheaply, at the DDS level. A command is therefore applied only while the
reader is matched to exactly one writer and the graph
(``get_publishers_info_by_topic``: node name, namespace, GID) shows that writer to be the
claim's; the graph is read again whenever the matched count changes. An intruder that
copies the controller's stamps or even its node name is caught all the same. What it does
not stop: a writer that forges the GID of the controller's own writer at the RTPS level,
which only DDS security (SROS2 authentication and access control) prevents.

:class:`CommandClaim` is the rule, without ROS; :func:`publishers_on` reads the graph of
an rclpy node into :class:`Publisher` records.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

__all__ = [
    "Publisher",
    "ClaimStatus",
    "CommandClaim",
    "publishers_on",
    "qualified_node_name",
    "UNNAMED_GRACE_S",
    "UNKNOWN_NODE",
    "ON_INTRUDER_CHOICES",
]

#: What the graph shows as the node of an endpoint whose participant has not yet told its
#: node names (rmw's ``_NODE_NAME_UNKNOWN_``): an intruder once it stays so for UNNAMED_GRACE_S.
UNKNOWN_NODE = "(node not yet known)"
#: How long a writer whose node the graph does not name yet is taken for discovery still on
#: its way rather than an intruder [s]: its commands are not applied meanwhile, but it is no
#: fault (at start-up the controller's own writer is matched before its node name arrives).
UNNAMED_GRACE_S = 2.0
#: Values of ``command_claim.on_intruder``: ``zero_current`` applies 0 A while an intruder
#: publishes (the safe default); ``report_only`` applies the commands and only reports.
ON_INTRUDER_CHOICES = ("zero_current", "report_only")


@dataclass(frozen=True)
class Publisher:
    """One publisher on the command topic, as the graph shows it.

    Attributes
    ----------
    node : str
        Fully qualified node name (``/ballscrew/hls_controller``), or :data:`UNKNOWN_NODE`.
    gid : str
        The endpoint's GID, hex bytes joined by ``.`` (as ``ros2 topic info -v`` prints it).
    """

    node: str
    gid: str

    def describe(self) -> str:
        return f"{self.node} (GID {self.gid})"


@dataclass(frozen=True)
class ClaimStatus:
    """The claim after a look at the graph.

    Attributes
    ----------
    holder : Publisher or None
        The publisher that holds the claim (None: no publisher of the controller yet).
    intruders : tuple of Publisher
        Every other publisher on the topic; an unnamed matched writer is one with node
        :data:`UNKNOWN_NODE` and GID ``?``.
    pending : tuple of Publisher
        Writers of no known node yet, seen for less than :data:`UNNAMED_GRACE_S`: not
        intruders (yet), but the claim applies nothing while they are there.
    """

    holder: Optional[Publisher]
    intruders: Tuple[Publisher, ...] = ()
    pending: Tuple[Publisher, ...] = ()

    @property
    def faulted(self) -> bool:
        return bool(self.intruders)

    def describe_intruders(self) -> str:
        return ", ".join(p.describe() for p in self.intruders)


def qualified_node_name(name: str, namespace: str) -> str:
    """``/ns/name`` from the graph's name and namespace (:data:`UNKNOWN_NODE` for rmw's
    placeholders of a node whose names are not yet known)."""
    if name.startswith("_NODE_NAME_UNKNOWN_") or namespace.startswith("_NODE_NAMESPACE_UNKNOWN_"):
        return UNKNOWN_NODE
    return f"{namespace.rstrip('/')}/{name}"


def _gid_text(gid: Iterable[int]) -> str:
    return ".".join(f"{int(byte):02x}" for byte in gid)


def publishers_on(node: Any, topic: str) -> List[Publisher]:
    """The publishers of absolute ``topic`` in ``node``'s graph (``get_publishers_info_by_topic``)."""
    return [
        Publisher(qualified_node_name(info.node_name, info.node_namespace), _gid_text(info.endpoint_gid))
        for info in node.get_publishers_info_by_topic(topic)
    ]


class CommandClaim:
    """The claim of one controller node on a command topic (see the module docstring).

    Parameters
    ----------
    controller : str
        Fully qualified name of the node whose publisher may hold the claim.

    Examples
    --------
    >>> claim = CommandClaim("/ballscrew/hls_controller")
    >>> c = Publisher("/ballscrew/hls_controller", "01")
    >>> claim.update([c], matched=1).faulted
    False
    >>> claim.update([c, Publisher("/ballscrew/rogue", "02")], matched=2).describe_intruders()
    '/ballscrew/rogue (GID 02)'
    """

    def __init__(self, controller: str) -> None:
        if not controller.startswith("/"):
            raise ValueError(f"controller must be a fully qualified node name, got {controller!r}")
        self.controller = controller
        self._holder: Optional[Publisher] = None
        self.status = ClaimStatus(holder=None)
        #: Faults so far: episodes in which at least one intruder was there.
        self.faults = 0
        #: When each unnamed writer was first seen (by GID; ``?`` for the unlisted ones).
        self._unnamed_since: Dict[str, float] = {}

    def update(
        self, publishers: Sequence[Publisher], matched: int, now_s: Optional[float] = None
    ) -> ClaimStatus:
        """The claim given the graph's ``publishers`` and the reader's ``matched`` writers, at
        ``now_s`` (monotonic [s]; default: now).

        A fault that begins here is counted in :attr:`faults`.
        """
        now_s = time.monotonic() if now_s is None else now_s
        gids = {p.gid for p in publishers}
        if self._holder is not None and self._holder.gid not in gids:
            self._holder = None  # the holder left the graph: the claim is free again
        if self._holder is None:
            candidates = [p for p in publishers if p.node == self.controller]
            if len(candidates) == 1:
                self._holder = candidates[0]
        # Without a holder every publisher is an intruder: nobody may command the axis, and
        # neither of two publishers of the controller's name can be told to be the first.
        intruders = [p for p in publishers if self._holder is None or p.gid != self._holder.gid]
        unnamed = matched - len(publishers)
        if unnamed > 0:
            # Writers the reader is matched to that the graph does not list yet: discovery
            # of their endpoints is still on its way. They could deliver commands now.
            intruders += [Publisher(UNKNOWN_NODE, "?")] * unnamed
        unnamed_keys = {p.gid for p in intruders if p.node == UNKNOWN_NODE}
        self._unnamed_since = {key: self._unnamed_since.get(key, now_s) for key in unnamed_keys}
        pending = [
            p
            for p in intruders
            if p.node == UNKNOWN_NODE and now_s - self._unnamed_since[p.gid] < UNNAMED_GRACE_S
        ]
        intruders = [p for p in intruders if p not in pending]
        was_faulted = self.status.faulted
        self.status = ClaimStatus(holder=self._holder, intruders=tuple(intruders), pending=tuple(pending))
        if self.status.faulted and not was_faulted:
            self.faults += 1
        return self.status

    @property
    def holder(self) -> Optional[Publisher]:
        return self._holder

    def may_apply(self, matched: int) -> bool:
        """Whether a command that arrived now may be applied: no fault at the last look, a
        holder, and the reader matched to that one writer only. ``matched`` must be the
        count the last :meth:`update` saw (the caller looks again when it changed)."""
        return (
            not self.status.faulted and not self.status.pending and self._holder is not None and matched == 1
        )
