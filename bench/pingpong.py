"""The lockstep benchmark's floors: an rclpy ``Float64`` ping-pong, and the graph floor (the
graph's messages of one step with empty callbacks), each between processes and within one.

One lockstep step of the graph is at least one round trip: the simulator publishes a
measurement, the controller answers with a command, and only then does the simulator
advance. A ping-pong of one ``std_msgs/Float64`` with nothing else to do is therefore the
most steps per second rclpy can give the graph on this machine, at this moment, with the
graph's own settings:

* the executor of the graph's nodes (:func:`hls_common.executors.make_executor`, the
  ``HLS_EXECUTOR`` choice, spun with ``spin_once``);
* the loop's reliable QoS (:data:`hls_common.qos.DATA_QOS`) on both topics;
* the Fast DDS publication mode (``RMW_FASTRTPS_PUBLICATION_MODE``, SYNCHRONOUS as the
  tests and ``hls run`` set it).

``two_process_floor`` runs both sides as child processes (``python -m bench.pingpong
pong`` and ``... ping``), as the graph runs the simulator and the controller;
``one_process_floor`` puts both sides on one executor in one context of this process, as
``hls_bringup.composed`` does.
Each returns the best of ``rounds`` timed runs of ``n`` round trips (a shared machine only
ever adds time). Like the graph, every answer is a callback that publishes the next message.

The graph floor (``two_process_graph_floor``, ``one_process_graph_floor``) counts what one
lockstep step of the ``case2/step`` graph really sends instead of one round trip of
``Float64``: the same five publications a step, with the graph's message types (so the
serialisation is the graph's), each taken by the same subscriptions as in the graph
(:class:`GraphStep`), and callbacks that do no work of the suite. Its simulator side
publishes step k's ``/clock`` (``rosgraph_msgs/Clock``), ``joint_states``
(``sensor_msgs/JointState``, one joint) and ``true_state`` (``hls_interfaces/PlantState``);
its controller side answers the measurement with ``current_command``
(``hls_interfaces/CurrentCommand``, the measurement's stamp) and ``controller_state``
(``hls_interfaces/ControllerState``); step k's command makes the simulator side publish step
k+1. ``/clock`` is also taken by an empty callback in the controller's place (its rclpy
``TimeSource`` under ``use_sim_time``, best effort, depth 1), and with the recorder every topic
by a ``raw=True`` subscription with an empty callback (the recorder writes the raw CDR), plus
the recorder's own ``TimeSource``. A graph's steps/s over its graph floor is the share of a
step that the suite's own code (plant, controller, recorder writes, message fields) leaves
to the transport and the executor; the ping-pong floor over the graph floor is what the
extra messages of a step cost. The floor's topics are the graph's names under
:data:`GRAPH_NAMESPACE`; between processes the recorder's subscriptions are in a third
process, as the graph runs the recorder, and every process keeps its own time source (the
composed graph's shared clock exists only within one process).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from hls_common import topics

__all__ = [
    "Floor",
    "two_process_floor",
    "one_process_floor",
    "PING_TOPIC",
    "PONG_TOPIC",
    "GraphStep",
    "GraphFloor",
    "two_process_graph_floor",
    "one_process_graph_floor",
    "GRAPH_PUBLICATIONS",
    "GRAPH_NAMESPACE",
]

PING_TOPIC = "/bench/pingpong/ping"
PONG_TOPIC = "/bench/pingpong/pong"
PUBLICATION_ENV = "RMW_FASTRTPS_PUBLICATION_MODE"
EXECUTOR_ENV = "HLS_EXECUTOR"


@dataclass
class Floor:
    """Round trips per wall second of a Float64 ping-pong (best of the rounds).

    Attributes
    ----------
    processes : int
        2 (answer in a child process) or 1 (both sides on one executor).
    executor, publication : str
        Executor choice and Fast DDS publication mode used.
    steps_per_s : float
        Best round trips per second over the rounds.
    rounds_steps_per_s : list of float
        Every round's figure.
    round_trips : int
        Round trips per round.
    """

    processes: int
    executor: str
    publication: str
    steps_per_s: float
    rounds_steps_per_s: List[float] = field(default_factory=list)
    round_trips: int = 0

    def extra(self) -> Dict[str, object]:
        return {
            "floor_processes": self.processes,
            "floor_executor": self.executor,
            "floor_publication": self.publication,
            "floor_round_trips": self.round_trips,
            "floor_rounds_steps_per_s": self.rounds_steps_per_s,
        }

    def describe(self) -> str:
        """``'Float64 ping-pong, 1 process, events, synchronous'``: what and how."""
        return f"Float64 ping-pong, {self._setting()}"

    def _setting(self) -> str:
        return (
            f"{self.processes} process{'es' if self.processes == 2 else ''}, {self.executor}, "
            f"{self.publication.lower()}"
        )


class _Pinger:
    """The timing side: publishes ping k, and on pong k publishes ping k+1 (in the callback)."""

    def __init__(self, node) -> None:
        from std_msgs.msg import Float64

        from hls_common.qos import DATA_QOS

        self.node = node
        self.message = Float64()
        self.publisher = node.create_publisher(Float64, PING_TOPIC, DATA_QOS)
        node.create_subscription(Float64, PONG_TOPIC, self._on_pong, DATA_QOS)
        self.received = -1
        self.target = -1

    def _on_pong(self, msg) -> None:
        k = int(msg.data)
        if k != self.received + 1:  # a stale answer of a warm-up ping: not this run's
            return
        self.received = k
        if k < self.target:
            self.message.data = float(k + 1)
            self.publisher.publish(self.message)

    def ready(self) -> bool:
        """Always: the answered warm-up ping is the ping-pong's only connection check."""
        return True

    def start(self, count: int) -> None:
        """Begin a run of ``count`` round trips numbered 0..count-1."""
        self.received = -1
        self.target = count - 1
        self.message.data = 0.0
        self.publisher.publish(self.message)

    @property
    def done(self) -> bool:
        return self.received >= self.target


def _add_ponger(node) -> None:
    """The answering side: echo every ping as a pong, from the subscription callback."""
    from std_msgs.msg import Float64

    from hls_common.qos import DATA_QOS

    publisher = node.create_publisher(Float64, PONG_TOPIC, DATA_QOS)
    answer = Float64()

    def on_ping(msg) -> None:
        answer.data = msg.data
        publisher.publish(answer)

    node.create_subscription(Float64, PING_TOPIC, on_ping, DATA_QOS)


def _run_rounds(
    pinger,
    spin_once,
    n: int,
    rounds: int,
    alive=lambda: None,
    connect_timeout_s: float = 30.0,
    run_timeout_s: float = 120.0,
    what: str = "ping-pong floor",
) -> List[float]:
    """Wait for the answering side, warm up, then time ``rounds`` runs of ``n`` round trips.

    ``pinger`` is a timing side (:class:`_Pinger`, :class:`_GraphSim`): ``start(count)``,
    ``done``, ``received``, and ``ready()``, which holds the connecting message back until
    its publishers are matched to every reader they must have.
    """
    deadline = time.monotonic() + connect_timeout_s
    # Connected: a warm-up ping answered (discovery of both topics in both directions).
    while True:
        alive()
        if pinger.ready():
            pinger.start(1)
            wait_until = time.monotonic() + 0.5
            while not pinger.done and time.monotonic() < wait_until:
                spin_once(0.05)
            if pinger.done:
                break
        else:
            spin_once(0.05)
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what}: no answer from the answering side")
    # Drain late answers of the connection pings before numbering restarts.
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        spin_once(0.02)
    rates = []
    for i in range(rounds + 1):  # the first run warms the path up and is not counted
        count = min(n, 1000) if i == 0 else n
        pinger.start(count)
        start = time.perf_counter()
        limit = time.monotonic() + run_timeout_s
        while not pinger.done:
            spin_once(0.1)
            if time.monotonic() > limit:
                alive()
                raise RuntimeError(
                    f"{what}: {pinger.received + 1} of {count} round trips after {run_timeout_s:g} s"
                )
        elapsed = time.perf_counter() - start
        if i > 0:
            rates.append(count / elapsed)
    return rates


def _environment(executor: str, publication: str) -> Dict[str, str]:
    return {EXECUTOR_ENV: executor, PUBLICATION_ENV: publication}


def _two_process_rates(
    timing: Sequence[str],
    serving: Sequence[Tuple[str, Sequence[str]]],
    executor: str,
    publication: str,
    log_dir: Path,
    timeout_s: float,
    what: str,
) -> List[float]:
    """Start the ``serving`` children (``(name, arguments of python -m bench.pingpong)``), then
    the timing child ``python -m bench.pingpong *timing``; its rounds' steps/s.

    Every child gets ``HLS_EXECUTOR`` and the publication mode in its environment; all are
    stopped by their pids (the serving ones with SIGINT, the timing one killed if it is still
    running).
    """
    import json
    import subprocess

    from . import Processes, python_command

    env = dict(os.environ)
    env.update(_environment(executor, publication))
    with Processes(log_dir) as procs:
        for name, args in serving:
            procs.start(name, python_command("bench.pingpong", *args), _environment(executor, publication))
        timer = subprocess.Popen(
            python_command("bench.pingpong", *timing),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            text=True,
        )
        try:
            out, _ = timer.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timer.kill()
            out, _ = timer.communicate(timeout=10)
            raise RuntimeError(f"{what}: the timing side did not finish in {timeout_s:g} s:\n{out[-2000:]}")
        finally:
            if timer.poll() is None:  # interrupted while waiting: not left behind
                timer.kill()
                timer.wait(10)
        procs.check_alive()
    lines = [line for line in out.splitlines() if line.startswith("{")]
    if timer.returncode != 0 or not lines:
        raise RuntimeError(f"{what}: the timing side exited with {timer.returncode}:\n{out[-2000:]}")
    return json.loads(lines[-1])["rounds_steps_per_s"]


def two_process_floor(
    n: int,
    rounds: int = 3,
    executor: str = "events",
    publication: str = "SYNCHRONOUS",
    log_dir: Optional[Path] = None,
    timeout_s: float = 300.0,
) -> Floor:
    """Ping-pong round trips per second between two processes.

    Both sides are child processes (``python -m bench.pingpong pong`` and ``... ping N
    ROUNDS``), started with ``HLS_EXECUTOR`` and the publication mode in their environment
    as the graph's nodes are (in the graph the loop runs between the simulator and the
    controller, both children of the benchmark). The timing side prints its result as one
    JSON line; both are stopped by their pids.

    Parameters
    ----------
    n : int
        Round trips per timed round.
    rounds : int
        Timed rounds (the best is the floor).
    executor : {'events', 'single_threaded'}
    publication : {'SYNCHRONOUS', 'ASYNCHRONOUS'}
    log_dir : Path, optional
        Where the children's logs go (default: a temporary directory).
    timeout_s : float
        The timing side is killed after this long.

    Returns
    -------
    Floor
    """
    import tempfile

    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="hls_bench_pingpong_"))
    rates = _two_process_rates(
        ["ping", str(n), str(rounds)],
        [("pong", ["pong"])],
        executor,
        publication,
        log_dir,
        timeout_s,
        "ping-pong floor",
    )
    return Floor(2, executor, publication, max(rates), rates, n)


def _time_main(node_name: str, side: Callable, n: int, rounds: int) -> int:
    """Child process: time the timing side ``side(node)`` against the answering process(es);
    print one JSON line."""
    import json

    import rclpy

    from hls_common.executors import make_executor

    rclpy.init()
    node = rclpy.create_node(node_name)
    spinner = make_executor(os.environ.get(EXECUTOR_ENV, "events"))
    spinner.add_node(node)
    try:
        timing = side(node)
        rates = _run_rounds(timing, lambda t: spinner.spin_once(timeout_sec=t), n, rounds)
    finally:
        spinner.remove_node(node)
        node.destroy_node()
        spinner.shutdown()
        rclpy.shutdown()
    print(json.dumps({"rounds_steps_per_s": rates}), flush=True)
    return 0


def _one_process_rates(
    build: Callable, n: int, rounds: int, executor: str, publication: str, what: str
) -> List[float]:
    """Rounds' steps/s of sides on one executor in a context of their own.

    ``build(make_node)`` creates the sides on nodes that ``make_node(name)`` creates (on the
    executor) and returns the timing side. The context is created after
    ``RMW_FASTRTPS_PUBLICATION_MODE`` is set to ``publication`` (restored afterwards).
    """
    import rclpy
    from rclpy.context import Context

    from hls_common.executors import make_executor

    saved = os.environ.get(PUBLICATION_ENV)
    os.environ[PUBLICATION_ENV] = publication
    context = Context()
    try:
        rclpy.init(context=context)
        spinner = make_executor(executor, context)
        nodes = []

        def make_node(name: str):
            node = rclpy.create_node(name, context=context)
            nodes.append(node)
            spinner.add_node(node)
            return node

        try:
            timing = build(make_node)
            rates = _run_rounds(timing, lambda t: spinner.spin_once(timeout_sec=t), n, rounds, what=what)
        finally:
            for node in nodes:
                spinner.remove_node(node)
                node.destroy_node()
            spinner.shutdown()
    finally:
        if context.ok():
            rclpy.shutdown(context=context)
        if saved is None:
            os.environ.pop(PUBLICATION_ENV, None)
        else:
            os.environ[PUBLICATION_ENV] = saved
    return rates


def one_process_floor(
    n: int, rounds: int = 3, executor: str = "events", publication: str = "SYNCHRONOUS"
) -> Floor:
    """Ping-pong round trips per second with both sides on one executor in this process.

    A context of its own (as ``hls_bringup.composed.ComposedGraph`` has), created after
    ``RMW_FASTRTPS_PUBLICATION_MODE`` is set to ``publication`` (restored afterwards).
    Parameters and result as :func:`two_process_floor`.
    """

    def build(make_node):
        pinger = _Pinger(make_node("bench_ping"))
        _add_ponger(make_node("bench_pong"))
        return pinger

    rates = _one_process_rates(build, n, rounds, executor, publication, "ping-pong floor")
    return Floor(1, executor, publication, max(rates), rates, n)


def _serve_main(node_name: str, add: Callable) -> int:
    """Child process: ``add(node)`` (an answering side, or readers), then spin until
    SIGINT/SIGTERM (spin_once loop, never spin())."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from hls_common.executors import make_executor

    rclpy.init()
    node = rclpy.create_node(node_name)
    side = add(node)  # noqa: F841 - kept alive with the node
    spinner = make_executor(os.environ.get(EXECUTOR_ENV, "events"))
    spinner.add_node(node)
    try:
        while rclpy.ok():
            spinner.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        spinner.remove_node(node)
        node.destroy_node()
        spinner.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def _ping_main(n: int, rounds: int) -> int:
    """Child process: time the ping side against a pong process; print one JSON line."""
    return _time_main("bench_ping", _Pinger, n, rounds)


def _pong_main() -> int:
    """Child process: answer pings until SIGINT/SIGTERM (spin_once loop, never spin())."""
    return _serve_main("bench_pong", _add_ponger)


# -- the graph floor: the graph's messages of one step, and no work of the suite -----------

#: The graph floor's topics are these names under this namespace (not the graph's).
GRAPH_NAMESPACE = "/bench/graph_floor"
#: Stamp of step k: k control periods of 100 us (10 kHz), as the lockstep simulator stamps.
GRAPH_STEP_NS = 100_000
#: The nodes of the graph that publish or take a message every step.
SIM, CONTROLLER, RECORDER = "sim", "controller", "recorder"
#: How a subscription takes its message: the loop's own (deserialised, its callback answers),
#: an rclpy ``TimeSource`` under ``use_sim_time`` (``/clock``, best effort, depth 1,
#: deserialised), the recorder's (``raw=True``: the serialised CDR, written as it is).
LOOP, TIME_SOURCE, RECORDING = "loop", "time source", "recording"

#: One lockstep step of the graph, in the order of publication: ``(topic, message type,
#: publishing node)``. The simulator's ``_publish_measurement`` (``ballscrew_sim.sim_node``)
#: sends ``/clock``, then ``joint_states``, then ``true_state``; the controller's
#: ``_on_measurement`` (``hls_controller.controller_node``) answers with ``current_command``,
#: then ``controller_state``. The reference node (output ``trajectory`` in ``case2/step``)
#: and the design node publish nothing per step.
GRAPH_PUBLICATIONS: Tuple[Tuple[str, str, str], ...] = (
    (topics.CLOCK, "rosgraph_msgs/msg/Clock", SIM),
    (topics.JOINT_STATES, "sensor_msgs/msg/JointState", SIM),
    (topics.PLANT_STATE, "hls_interfaces/msg/PlantState", SIM),
    (topics.CURRENT_COMMAND, "hls_interfaces/msg/CurrentCommand", CONTROLLER),
    (topics.CONTROLLER_STATE, "hls_interfaces/msg/ControllerState", CONTROLLER),
)


@dataclass(frozen=True)
class GraphStep:
    """What one lockstep step of the ``case2/step`` graph publishes, and which subscriptions
    take each message.

    Every step: the five :data:`GRAPH_PUBLICATIONS`; ``joint_states`` taken by the controller
    (the loop), ``current_command`` by the simulator (the loop), ``/clock`` by the
    controller's ``TimeSource`` (``use_sim_time``); ``true_state`` and ``controller_state``
    by nobody. With the recorder, every one of the five also by the recorder (``raw=True``)
    and ``/clock`` by the recorder's ``TimeSource`` too. With a shared clock (the composed
    graph's ``share_sim_clock``, which only changes anything when the recorder is there as
    well) the recorder's ``TimeSource`` drives every sim-time clock and the controller has
    no ``/clock`` subscription.

    Attributes
    ----------
    recorder : bool
        The graph has the recorder.
    shared_clock : bool
        One ``TimeSource`` for all sim-time clocks (``ComposedGraph(share_sim_clock=True)``);
        stored as False without the recorder (the controller is then the only node on sim time).
    """

    recorder: bool = False
    shared_clock: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "shared_clock", bool(self.shared_clock and self.recorder))

    @property
    def publications(self) -> Tuple[Tuple[str, str, str], ...]:
        """``(topic, message type, publishing node)`` of every message of a step."""
        return GRAPH_PUBLICATIONS

    @property
    def readers(self) -> Tuple[Tuple[str, str, str], ...]:
        """``(topic, reading node, kind)`` of every subscription that takes a message each step."""
        rows = [(topics.JOINT_STATES, CONTROLLER, LOOP), (topics.CURRENT_COMMAND, SIM, LOOP)]
        if not self.shared_clock:
            rows.append((topics.CLOCK, CONTROLLER, TIME_SOURCE))
        if self.recorder:
            rows.append((topics.CLOCK, RECORDER, TIME_SOURCE))
            rows += [(topic, RECORDER, RECORDING) for topic, _, _ in GRAPH_PUBLICATIONS]
        return tuple(rows)

    def reader_count(self, topic: str) -> int:
        """Subscriptions that take ``topic`` every step."""
        return sum(1 for name, _, _ in self.readers if name == topic)

    def describe(self) -> str:
        """``'5 publications, 9 subscriptions, + recorder'`` (of one step)."""
        return (
            f"{len(self.publications)} publications, {len(self.readers)} subscriptions"
            f"{', + recorder' if self.recorder else ''}{', shared clock' if self.shared_clock else ''}"
        )


@dataclass
class GraphFloor(Floor):
    """Steps per wall second of the graph floor (best of the rounds): one step is the
    graph's five publications, taken by the graph's subscriptions (``step``), with no work of
    the suite in any callback. Attributes as :class:`Floor` (``round_trips``: steps per
    round), and ``step``, the :class:`GraphStep` counted."""

    step: GraphStep = field(default_factory=GraphStep)

    def extra(self) -> Dict[str, object]:
        return {
            **super().extra(),
            "floor_kind": "graph",
            "floor_recorder": self.step.recorder,
            "floor_shared_clock": self.step.shared_clock,
            "floor_publications_per_step": len(self.step.publications),
            "floor_subscriptions_per_step": len(self.step.readers),
            "floor_readers": [f"{topic} <- {node} ({kind})" for topic, node, kind in self.step.readers],
        }

    def describe(self) -> str:
        """``'graph step (5 publications, 3 subscriptions), 2 processes, events, synchronous'``."""
        return f"graph step ({self.step.describe()}), {self._setting()}"


def graph_topic(topic: str) -> str:
    """The graph floor's name for a graph topic: ``joint_states`` -> ``/bench/graph_floor/joint_states``."""
    return f"{GRAPH_NAMESPACE}/{topic.lstrip('/')}"


def _graph_types() -> Dict[str, type]:
    """``{topic: message class}`` of :data:`GRAPH_PUBLICATIONS` (the graph's own types)."""
    import importlib

    types = {}
    for topic, type_name, _ in GRAPH_PUBLICATIONS:
        package, kind, name = type_name.split("/")
        types[topic] = getattr(importlib.import_module(f"{package}.{kind}"), name)
    return types


def _ignore(msg) -> None:
    """The callback of a subscription that only takes its message: no work of the suite."""


def _graph_publishers(node, step: GraphStep, side: str) -> Dict[str, tuple]:
    """``{topic: (publisher, readers it must have)}`` of the messages ``side`` publishes."""
    from hls_common.qos import DATA_QOS

    types = _graph_types()
    return {
        topic: (node.create_publisher(types[topic], graph_topic(topic), DATA_QOS), step.reader_count(topic))
        for topic, _, publisher in GRAPH_PUBLICATIONS
        if publisher == side
    }


def _matched(publishers: Dict[str, tuple]) -> bool:
    """Every publisher is matched to as many readers as the step has for its topic."""
    return all(pub.get_subscription_count() >= readers for pub, readers in publishers.values())


def _add_graph_readers(node, step: GraphStep, reader: str) -> None:
    """The subscriptions of ``reader`` in ``step`` that only take their message (the time
    sources' and the recorder's), with empty callbacks and the graph's QoS."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hls_common.qos import DATA_QOS

    types = _graph_types()
    for topic, name, kind in step.readers:
        if name != reader or kind == LOOP:
            continue
        if kind == TIME_SOURCE:  # as rclpy.time_source.TimeSource subscribes
            node.create_subscription(
                types[topic],
                graph_topic(topic),
                _ignore,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            )
        else:  # the recorder: every topic, reliable, deep (recording_qos), raw CDR
            node.create_subscription(types[topic], graph_topic(topic), _ignore, DATA_QOS, raw=True)


class _GraphSim:
    """The simulator's side of the graph floor, the timing side: publishes step k's
    ``/clock``, ``joint_states`` and ``true_state`` (stamped k * 100 us), and on step k's
    ``current_command`` publishes step k+1 (in the callback). Only the stamps change."""

    def __init__(self, node, step: GraphStep) -> None:
        from hls_common.qos import DATA_QOS

        types = _graph_types()
        self.publishers = _graph_publishers(node, step, SIM)
        self._clock_pub = self.publishers[topics.CLOCK][0]
        self._measurement_pub = self.publishers[topics.JOINT_STATES][0]
        self._truth_pub = self.publishers[topics.PLANT_STATE][0]
        self._clock = types[topics.CLOCK]()
        self._measurement = types[topics.JOINT_STATES]()  # one joint, as the simulator's
        self._measurement.name = [topics.JOINT_NAME]
        self._measurement.position = [0.0]
        self._measurement.velocity = [0.0]
        self._measurement.effort = [0.0]
        self._truth = types[topics.PLANT_STATE]()
        node.create_subscription(
            types[topics.CURRENT_COMMAND], graph_topic(topics.CURRENT_COMMAND), self._on_command, DATA_QOS
        )
        _add_graph_readers(node, step, SIM)
        self.received = -1
        self.target = -1

    def _publish(self, k: int) -> None:
        sec, nanosec = divmod(k * GRAPH_STEP_NS, 1_000_000_000)
        clock = self._clock.clock
        clock.sec, clock.nanosec = sec, nanosec
        for message in (self._measurement, self._truth):
            message.header.stamp.sec = sec
            message.header.stamp.nanosec = nanosec
        self._clock_pub.publish(self._clock)
        self._measurement_pub.publish(self._measurement)
        self._truth_pub.publish(self._truth)

    def _on_command(self, msg) -> None:
        stamp = msg.header.stamp
        k = (stamp.sec * 1_000_000_000 + stamp.nanosec) // GRAPH_STEP_NS
        if k != self.received + 1:  # a stale answer of a warm-up step: not this run's
            return
        self.received = k
        if k < self.target:
            self._publish(k + 1)

    def ready(self) -> bool:
        """Every reader of the simulator's topics is matched (as the simulator waits)."""
        return _matched(self.publishers)

    def start(self, count: int) -> None:
        """Begin a run of ``count`` steps numbered 0..count-1."""
        self.received = -1
        self.target = count - 1
        self._publish(0)

    @property
    def done(self) -> bool:
        return self.received >= self.target


class _GraphController:
    """The controller's side of the graph floor: on each ``joint_states``, ``current_command``
    and then ``controller_state`` with the measurement's stamp (in the callback). A
    measurement that arrives before its publishers are matched to all their readers is not
    answered (the timing side asks again)."""

    def __init__(self, node, step: GraphStep) -> None:
        from hls_common.qos import DATA_QOS

        types = _graph_types()
        self.publishers = _graph_publishers(node, step, CONTROLLER)
        self._command_pub = self.publishers[topics.CURRENT_COMMAND][0]
        self._state_pub = self.publishers[topics.CONTROLLER_STATE][0]
        self._command = types[topics.CURRENT_COMMAND]()
        self._state = types[topics.CONTROLLER_STATE]()
        node.create_subscription(
            types[topics.JOINT_STATES], graph_topic(topics.JOINT_STATES), self._on_measurement, DATA_QOS
        )
        _add_graph_readers(node, step, CONTROLLER)
        self._matched = False

    def _on_measurement(self, msg) -> None:
        if not self._matched:
            self._matched = _matched(self.publishers)
            if not self._matched:
                return
        stamp = msg.header.stamp
        command, state = self._command, self._state
        command.header.stamp = stamp
        self._command_pub.publish(command)
        state.header.stamp = stamp
        self._state_pub.publish(state)


def one_process_graph_floor(
    n: int,
    rounds: int = 3,
    executor: str = "events",
    publication: str = "SYNCHRONOUS",
    recorder: bool = False,
    shared_clock: bool = False,
) -> GraphFloor:
    """Graph-floor steps per second with every side on one executor in this process.

    The simulator's side, the controller's side and (``recorder``) the recorder's readers
    are three nodes in a context of their own, as ``hls_bringup.composed.ComposedGraph``
    composes the graph; ``shared_clock`` as its ``share_sim_clock`` (:class:`GraphStep`).

    Parameters
    ----------
    n : int
        Steps per timed round.
    rounds : int
        Timed rounds (the best is the floor).
    executor : {'events', 'single_threaded'}
    publication : {'SYNCHRONOUS', 'ASYNCHRONOUS'}
    recorder, shared_clock : bool
        The graph counted (:class:`GraphStep`).

    Returns
    -------
    GraphFloor
    """
    step = GraphStep(recorder, shared_clock)

    def build(make_node):
        sim = _GraphSim(make_node("bench_graph_sim"), step)
        _GraphController(make_node("bench_graph_controller"), step)
        if step.recorder:
            _add_graph_readers(make_node("bench_graph_recorder"), step, RECORDER)
        return sim

    rates = _one_process_rates(build, n, rounds, executor, publication, "graph floor")
    return GraphFloor(1, executor, publication, max(rates), rates, n, step)


def two_process_graph_floor(
    n: int,
    rounds: int = 3,
    executor: str = "events",
    publication: str = "SYNCHRONOUS",
    recorder: bool = False,
    log_dir: Optional[Path] = None,
    timeout_s: float = 300.0,
) -> GraphFloor:
    """Graph-floor steps per second with the simulator's and the controller's sides in two
    processes (and the recorder's readers in a third, as the graph runs the recorder).

    Child processes as in :func:`two_process_floor`: ``python -m bench.pingpong
    graph-controller STEP``, ``... graph-recorder STEP`` and the timing side ``... graph-sim N
    ROUNDS STEP`` (``STEP``: ``recorder`` or ``no-recorder``). Each process has its own
    ``TimeSource``, so there is no shared clock. Parameters as
    :func:`one_process_graph_floor` (and ``log_dir``, ``timeout_s`` as
    :func:`two_process_floor`).

    Returns
    -------
    GraphFloor
    """
    import tempfile

    step = GraphStep(recorder)
    setting = _step_argument(step)
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="hls_bench_graph_floor_"))
    serving = [("graph_controller", ["graph-controller", setting])]
    if step.recorder:
        serving.append(("graph_recorder", ["graph-recorder", setting]))
    rates = _two_process_rates(
        ["graph-sim", str(n), str(rounds), setting],
        serving,
        executor,
        publication,
        log_dir,
        timeout_s,
        "graph floor",
    )
    return GraphFloor(2, executor, publication, max(rates), rates, n, step)


def _step_argument(step: GraphStep) -> str:
    return "recorder" if step.recorder else "no-recorder"


def _step_from_argument(text: str) -> GraphStep:
    if text not in ("recorder", "no-recorder"):
        raise SystemExit(f"graph floor: 'recorder' or 'no-recorder', not {text!r}")
    return GraphStep(recorder=text == "recorder")


def fraction(value: float, floor: Optional[Floor]) -> float:
    """``value / floor.steps_per_s`` (NaN without a floor)."""
    if floor is None or not floor.steps_per_s > 0:
        return math.nan
    return value / floor.steps_per_s


if __name__ == "__main__":
    arguments = sys.argv[1:]
    if arguments == ["pong"]:
        sys.exit(_pong_main())
    if arguments[:1] == ["ping"]:
        sys.exit(_ping_main(int(arguments[1]), int(arguments[2])))
    if arguments[:1] == ["graph-controller"]:
        graph_step = _step_from_argument(arguments[1])
        sys.exit(_serve_main("bench_graph_controller", lambda node: _GraphController(node, graph_step)))
    if arguments[:1] == ["graph-recorder"]:
        graph_step = _step_from_argument(arguments[1])
        sys.exit(
            _serve_main("bench_graph_recorder", lambda node: _add_graph_readers(node, graph_step, RECORDER))
        )
    if arguments[:1] == ["graph-sim"]:
        graph_step = _step_from_argument(arguments[3])
        sys.exit(
            _time_main(
                "bench_graph_sim",
                lambda node: _GraphSim(node, graph_step),
                int(arguments[1]),
                int(arguments[2]),
            )
        )
    # ``python -m bench.pingpong [N]``: every floor with the graph's default settings.
    from . import isolate_ros, machine_load

    isolate_ros()
    os.environ.setdefault(PUBLICATION_ENV, "SYNCHRONOUS")
    count = int(arguments[0]) if arguments else 5000
    for floor in (
        two_process_floor(count),
        one_process_floor(count),
        two_process_graph_floor(count),
        two_process_graph_floor(count, recorder=True),
        one_process_graph_floor(count),
        one_process_graph_floor(count, recorder=True, shared_clock=True),
    ):
        print(f"{floor.describe()}: {floor.steps_per_s:,.0f} steps/s {floor.rounds_steps_per_s}")
    print(machine_load())
