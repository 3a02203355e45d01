"""The controller's side of the claim on its command topic, and who publishes its references.

The drive keeps the claim on ``current_command`` (:mod:`hls_common.command_claim`); the
controller watches the same topic, because what it should do about another publisher
depends on which of the two came first:

* a rival seen within ``command_claim.refuse_within_s`` of this controller's own publisher
  (a second controller started by mistake in the same namespace sees the first one as it
  discovers the graph): this controller is the late one. It **withdraws**: its command
  publisher is destroyed and it goes back to unconfigured, with an ERROR naming the other;
  the first one keeps the axis;
* a rival seen later is an **intruder**: the controller holds 0 A (the drive applies 0 A
  meanwhile, so a controller that kept integrating would wind up), reports it (ERROR,
  naming the node and its GID) and resumes bumplessly from 0 A when it is gone.

References may come from several publishers by design (``ros2 topic pub``, a reference node,
an action server); the controller counts the publishers of ``reference`` and
``reference_trajectory`` and names them in its diagnostics and its state.

:class:`CommandGuard` is the bookkeeping; the node looks at the graph, acts and reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, List, Optional, Sequence, Set, Tuple

from hls_common.command_claim import Publisher

__all__ = [
    "CLEAR",
    "WITHDRAW",
    "INTRUDER",
    "GuardVerdict",
    "CommandGuard",
    "own_gids",
    "reference_publishers",
]

#: What the controller does about the publishers it sees on its command topic.
CLEAR, WITHDRAW, INTRUDER = "clear", "withdraw", "intruder"


@dataclass(frozen=True)
class GuardVerdict:
    """The look at the command topic: ``action`` (clear, withdraw, intruder) and the rivals."""

    action: str
    rivals: Tuple[Publisher, ...] = ()

    def describe(self) -> str:
        return ", ".join(p.describe() for p in self.rivals)


def own_gids(before: Iterable[Publisher], after: Iterable[Publisher], node: str) -> Set[str]:
    """The GIDs of the publishers this node has just created: the graph's publishers after
    the creation less those before, of this node's name (rmw lists a node's own endpoints at
    once)."""
    known = {p.gid for p in before}
    return {p.gid for p in after if p.gid not in known and p.node == node}


class CommandGuard:
    """Who else publishes on the command topic, and what to do about it.

    Parameters
    ----------
    refuse_within_s : float
        A rival seen within this long of this controller's own publisher means this one came
        second [s].
    """

    def __init__(self, refuse_within_s: float) -> None:
        self.refuse_within_s = float(refuse_within_s)
        self._own: Set[str] = set()
        self._since: Optional[float] = None
        #: Intruder episodes so far (the diagnostics' ``command_claim_faults``).
        self.faults = 0
        self.verdict = GuardVerdict(CLEAR)

    def claimed(self, gids: Set[str], now_s: float) -> None:
        """This controller's publisher (its GIDs) exists since ``now_s`` [s]."""
        self._own = set(gids)
        self._since = now_s
        self.verdict = GuardVerdict(CLEAR)

    def restart(self, now_s: float) -> None:
        """Count this controller's start from ``now_s`` [s] (a configure: any rival then means
        this one comes second)."""
        if self._since is not None:
            self._since = now_s
        self.verdict = GuardVerdict(CLEAR)

    def released(self) -> None:
        """The publisher is gone (withdrawn, or the node cleaned up)."""
        self._own = set()
        self._since = None
        self.verdict = GuardVerdict(CLEAR)

    @property
    def has_publisher(self) -> bool:
        return self._since is not None

    def look(self, publishers: Sequence[Publisher], now_s: float) -> GuardVerdict:
        """The verdict on the graph's publishers of the command topic at ``now_s`` [s]."""
        if self._since is None:
            self.verdict = GuardVerdict(CLEAR)
            return self.verdict
        rivals = tuple(p for p in publishers if p.gid not in self._own)
        if not rivals:
            action = CLEAR
        elif self.verdict.action == INTRUDER or now_s - self._since >= self.refuse_within_s:
            action = INTRUDER
        else:
            action = WITHDRAW
        if action == INTRUDER and self.verdict.action != INTRUDER:
            self.faults += 1
        self.verdict = GuardVerdict(action, rivals)
        return self.verdict


def reference_publishers(publishers: Sequence[Publisher]) -> Tuple[int, List[str]]:
    """How many publishers, and their nodes' names (sorted, each once)."""
    return len(publishers), sorted({p.node for p in publishers})
