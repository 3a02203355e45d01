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
from typing import Callable, List, Type

from hls_common import topics

__all__ = ["RECORDED_TOPICS", "PER_STEP_TOPICS", "LOOP_LINKS", "GraphNodeNames", "start_blockers",
           "wait_until_ready"]

#: Topics that must reach the bag; the recorder has to be subscribed to each before the start.
RECORDED_TOPICS = (topics.JOINT_STATES, topics.TRUE_STATE, topics.CURRENT_COMMAND,
                   topics.CONTROLLER_STATE, topics.REFERENCE_TRAJECTORY, topics.CLOCK,
                   topics.DESIGN, topics.DIAGNOSTICS, topics.CONTROLLER_RECORD)

#: Topics with exactly one message per simulated step in lockstep.
PER_STEP_TOPICS = (topics.JOINT_STATES, topics.TRUE_STATE, topics.CLOCK, topics.CURRENT_COMMAND,
                   topics.CONTROLLER_STATE)


@dataclass(frozen=True)
class GraphNodeNames:
    """Node names of one graph (those of ``config/scenarios.yaml``)."""

    sim: str = "ballscrew_sim"
    design: str = "design_node"
    controller: str = "hls_controller"
    reference: str = "reference_node"
    recorder: str = "recorder"


#: (topic, subscribing node, publishing node) links the lockstep loop depends on, by the
#: attribute of :class:`GraphNodeNames` that names each node.
LOOP_LINKS = ((topics.JOINT_STATES, "controller", "sim"),
              (topics.CURRENT_COMMAND, "sim", "controller"),
              (topics.REFERENCE_TRAJECTORY, "controller", "reference"))


def start_blockers(probe, *, design_served: bool, controller_has_gains: bool,
                   names: GraphNodeNames = GraphNodeNames(), recorder: bool = True) -> List[str]:
    """What still keeps a lockstep run from starting; empty when it may start.

    Parameters
    ----------
    probe : rclpy.node.Node
        Any node of the graph's context; its graph queries are used.
    design_served, controller_has_gains : bool
        What the caller knows about the design node and the controller.
    names : GraphNodeNames
    recorder : bool
        The graph has a recorder, whose subscriptions are checked too.
    """
    missing: List[str] = []
    if not design_served:
        missing.append(f"/{names.design} serves no design yet")
    if not controller_has_gains:
        missing.append(f"/{names.controller} has no gains yet")
    for topic, subscriber, publisher in LOOP_LINKS:
        subscriber, publisher = getattr(names, subscriber), getattr(names, publisher)
        if publisher not in {i.node_name for i in probe.get_publishers_info_by_topic(topic)}:
            missing.append(f"{publisher} not publishing {topic}")
        if subscriber not in {i.node_name for i in probe.get_subscriptions_info_by_topic(topic)}:
            missing.append(f"{subscriber} not subscribed to {topic}")
    if recorder:
        for topic in RECORDED_TOPICS:
            if not probe.get_publishers_info_by_topic(topic):
                missing.append(f"{topic} (no publisher yet)")
            elif names.recorder not in {i.node_name
                                        for i in probe.get_subscriptions_info_by_topic(topic)}:
                missing.append(f"{topic} (recorder not subscribed)")
    return missing


def wait_until_ready(spin_once: Callable[[], None], blockers: Callable[[], List[str]],
                     timeout_s: float, settle_s: float, error: Type[Exception]) -> float:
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
