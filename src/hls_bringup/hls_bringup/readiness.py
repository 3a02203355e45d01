"""When a lockstep run may start: the one readiness check of ``hls run`` and the composed graph.

The lockstep simulator starts paused. Before it is resumed, everything that the run's bag
must show has to be in place:

* the design node serves a design, and the controller runs on gains (not 0 A for lack of
  them);
* the loop is wired: each link of :data:`LOOP_LINKS` has its publisher and its subscriber;
* with a recorder, every topic of :data:`RECORDED_TOPICS` has a publisher and the recorder
  among its subscribers, so that the bag holds the run from its first step.

:func:`start_blockers` lists what is still missing, as seen from any node of the graph's
context; :func:`wait_until_ready` spins until nothing is, then a little longer, because
graph discovery reports endpoints before every reader/writer pair is matched.
:class:`~hls_bringup.supervisor.GraphSupervisor` (separate processes) and
:class:`~hls_bringup.composed.ComposedGraph` (one process) differ only in how they learn
the two facts about the design and the gains.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, List, Sequence, Type, Union

from hls_common import topics
from hls_common.observation_batch import BATCHABLE_TOPICS, batch_topic

__all__ = [
    "RECORDED_TOPICS",
    "RECORDED_GLOBAL_TOPICS",
    "PER_STEP_TOPICS",
    "LOOP_LINKS",
    "GraphNodeNames",
    "per_step_topics",
    "start_blockers",
    "wait_until_ready",
]

#: Topics of each axis that must reach the bag (relative: resolved in the axis's namespace);
#: the recorder has to be subscribed to each before the start.
RECORDED_TOPICS = (
    topics.JOINT_STATES,
    topics.PLANT_STATE,
    topics.CURRENT_COMMAND,
    topics.CONTROLLER_STATE,
    topics.REFERENCE_TRAJECTORY,
    topics.DESIGN_RECORD,
    topics.CONTROLLER_RECORD,
)
#: Global topics that must reach the bag (``/clock`` only in lockstep).
RECORDED_GLOBAL_TOPICS = (topics.CLOCK, topics.DIAGNOSTICS)

#: Topics of each axis with exactly one message per simulated step in lockstep (and
#: ``/clock``, once for the graph).
PER_STEP_TOPICS = (topics.JOINT_STATES, topics.PLANT_STATE, topics.CURRENT_COMMAND, topics.CONTROLLER_STATE)


@dataclass(frozen=True)
class GraphNodeNames:
    """Node names of one axis of a graph (those of ``config/scenarios.yaml``) and its
    namespace; :meth:`fqn` gives a node's fully qualified name. The recorder is the
    machine's, in the root namespace."""

    sim: str = "ballscrew_sim"
    design: str = "design_node"
    controller: str = "hls_controller"
    reference: str = "reference_node"
    recorder: str = "recorder"
    namespace: str = topics.DEFAULT_NAMESPACE

    def fqn(self, role: str) -> str:
        """``'/ballscrew/ballscrew_sim'`` for ``role='sim'``; ``'/recorder'`` for the recorder."""
        name = getattr(self, role)
        return f"/{name}" if role == "recorder" else topics.qualify(name, self.namespace)

    def topic(self, name: str) -> str:
        """Topic ``name`` of this axis, absolute."""
        return topics.qualify(name, self.namespace)


#: (topic, subscribing node, publishing node) links the lockstep loop depends on, by the
#: attribute of :class:`GraphNodeNames` that names each node.
LOOP_LINKS = (
    (topics.JOINT_STATES, "controller", "sim"),
    (topics.CURRENT_COMMAND, "sim", "controller"),
    (topics.REFERENCE_TRAJECTORY, "controller", "reference"),
)


def per_step_topics(axes: Sequence[GraphNodeNames], lockstep: bool = True) -> List[str]:
    """The absolute per-step topics of a graph of ``axes`` (``/clock`` once, in lockstep)."""
    found = [axis.topic(name) for axis in axes for name in PER_STEP_TOPICS]
    return found + ([topics.CLOCK] if lockstep else [])


def _node_names(infos) -> set:
    return {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos}


def start_blockers(
    probe,
    *,
    design_served: bool,
    controller_has_gains: bool,
    names: Union[GraphNodeNames, Sequence[GraphNodeNames]] = GraphNodeNames(),
    recorder: bool = True,
) -> List[str]:
    """What still keeps a lockstep run from starting; empty when it may start.

    Parameters
    ----------
    probe : rclpy.node.Node
        Any node of the graph's context; its graph queries are used.
    design_served, controller_has_gains : bool
        What the caller knows about the design nodes and the controllers (of every axis).
    names : GraphNodeNames or sequence of them
        The axes of the graph.
    recorder : bool
        The graph has a recorder, whose subscriptions are checked too.
    """
    axes = [names] if isinstance(names, GraphNodeNames) else list(names)
    missing: List[str] = []
    if not design_served:
        missing.append(f"{', '.join(axis.fqn('design') for axis in axes)}: no design served yet")
    if not controller_has_gains:
        missing.append(f"{', '.join(axis.fqn('controller') for axis in axes)}: no gains yet")
    for axis in axes:
        for topic, subscriber, publisher in LOOP_LINKS:
            topic = axis.topic(topic)
            subscriber, publisher = axis.fqn(subscriber), axis.fqn(publisher)
            if publisher not in _node_names(probe.get_publishers_info_by_topic(topic)):
                missing.append(f"{publisher} not publishing {topic}")
            if subscriber not in _node_names(probe.get_subscriptions_info_by_topic(topic)):
                missing.append(f"{subscriber} not subscribed to {topic}")
    if recorder:
        wanted = [axis.topic(name) for axis in axes for name in RECORDED_TOPICS]
        # A node may send an observation in batches (hls_common.observation_batch): a
        # publisher of <topic>_batch stands for one of <topic>.
        batchable = {axis.topic(name) for axis in axes for name in BATCHABLE_TOPICS}
        recorder_name = axes[0].fqn("recorder")
        for topic in wanted + list(RECORDED_GLOBAL_TOPICS):
            if topic in batchable and not probe.get_publishers_info_by_topic(topic):
                if probe.get_publishers_info_by_topic(batch_topic(topic)):
                    topic = batch_topic(topic)  # the node sends this observation in batches
            if not probe.get_publishers_info_by_topic(topic):
                missing.append(f"{topic} (no publisher yet)")
            elif recorder_name not in _node_names(probe.get_subscriptions_info_by_topic(topic)):
                missing.append(f"{topic} (recorder not subscribed)")
    return missing


def wait_until_ready(
    spin_once: Callable[[], None],
    blockers: Callable[[], List[str]],
    timeout_s: float,
    settle_s: float,
    error: Type[Exception],
) -> float:
    """Call ``spin_once`` until ``blockers()`` is empty, then for ``settle_s`` more.

    Returns
    -------
    float
        The wait [s].

    Raises
    ------
    error
        Still blocked after ``timeout_s``; the message lists what is missing.
    """
    start = time.monotonic()
    deadline = start + timeout_s
    missing = ["nothing checked yet"]
    while time.monotonic() < deadline:
        spin_once()
        missing = blockers()
        if not missing:
            end = time.monotonic() + settle_s
            while time.monotonic() < end:
                spin_once()
            return time.monotonic() - start
    raise error(f"graph not ready after {timeout_s:.0f} s: {'; '.join(missing)}")
