"""bench.pingpong's graph floor: one step is the lockstep graph's messages of one step, taken by
the graph's subscriptions, with empty callbacks; bench.lockstep divides the graph figures by it.

* :class:`GraphStep` counts what the composed graph's own nodes publish and subscribe to
  each step (checked against a short composed run, with and without the recorder);
* each step of the floor publishes those five messages once and delivers each to every one of
  its readers, in one process and across processes;
* the lockstep benchmark reports both fractions and one figure per graph-floor setting.

No timing is asserted: only that the figures exist and are positive.
"""

from __future__ import annotations

import collections
import math

import pytest

from bench import Figure
from bench.lockstep import FRACTION_GOALS, Floors, _PublishTimer, _with_floor, step_budget
from bench.pingpong import (
    CONTROLLER,
    GRAPH_NAMESPACE,
    GRAPH_PUBLICATIONS,
    LOOP,
    RECORDER,
    RECORDING,
    SIM,
    TIME_SOURCE,
    Floor,
    GraphFloor,
    GraphStep,
    graph_topic,
)
from hls_common import topics

#: The graph's node names for the floor's sides.
ROLES = {"ballscrew_sim": SIM, "hls_controller": CONTROLLER, "recorder": RECORDER}


def test_the_step_is_five_publications_and_the_graphs_readers_of_each():
    assert [(t, p) for t, _, p in GRAPH_PUBLICATIONS] == [
        (topics.CLOCK, SIM),
        (topics.JOINT_STATES, SIM),
        (topics.PLANT_STATE, SIM),
        (topics.CURRENT_COMMAND, CONTROLLER),
        (topics.CONTROLLER_STATE, CONTROLLER),
    ]
    # The graph's own list of its per-step topics (the readiness check's) says the same.
    from hls_bringup.readiness import PER_STEP_TOPICS

    assert {t for t, _, _ in GRAPH_PUBLICATIONS} == {*PER_STEP_TOPICS, topics.CLOCK}
    plain = GraphStep()
    assert len(plain.publications) == 5
    assert sorted(plain.readers) == sorted(
        [
            (topics.JOINT_STATES, CONTROLLER, LOOP),
            (topics.CURRENT_COMMAND, SIM, LOOP),
            (topics.CLOCK, CONTROLLER, TIME_SOURCE),
        ]
    )
    assert plain.reader_count(topics.PLANT_STATE) == plain.reader_count(topics.CONTROLLER_STATE) == 0
    # Without the recorder there is no second clock to share: the same step.
    assert GraphStep(shared_clock=True) == plain and not GraphStep(shared_clock=True).shared_clock
    recorded = GraphStep(recorder=True)
    assert len(recorded.readers) == 9
    for topic, _, _ in GRAPH_PUBLICATIONS:
        assert (topic, RECORDER, RECORDING) in recorded.readers
    assert recorded.reader_count(topics.CLOCK) == 3  # the controller's and recorder's time + record
    shared = GraphStep(recorder=True, shared_clock=True)
    assert len(shared.readers) == 8 and (topics.CLOCK, CONTROLLER, TIME_SOURCE) not in shared.readers
    assert plain.describe() == "5 publications, 3 subscriptions"
    assert shared.describe() == "5 publications, 8 subscriptions, + recorder, shared clock"
    assert graph_topic(topics.CLOCK) == f"{GRAPH_NAMESPACE}/clock"
    assert graph_topic(topics.JOINT_STATES) == f"{GRAPH_NAMESPACE}/joint_states"


def _reader_kind(subscription) -> str:
    if subscription.raw:
        return RECORDING
    owner = getattr(subscription.callback, "__qualname__", "")
    return TIME_SOURCE if owner.startswith("TimeSource.") else LOOP


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("recorder, shared_clock", [(False, True), (True, True), (True, False)])
def test_the_step_counts_what_the_composed_graph_publishes_and_takes_each_step(
    tmp_path, recorder, shared_clock
):
    from hls_bringup.composed import ComposedGraph

    from bench.lockstep import lockstep_graph

    step = GraphStep(recorder, shared_clock)
    names = {topic.rsplit("/", 1)[-1]: topic for topic, _, _ in GRAPH_PUBLICATIONS}
    graph = lockstep_graph(0.005, tmp_path / "bag" if recorder else None, recorder)
    with _PublishTimer() as publishes:
        with ComposedGraph(graph, tmp_path / "params", share_sim_clock=shared_clock) as composed:
            composed.wait_ready(timeout_s=60.0)  # the recorder has subscribed to every topic
            readers, publishers = [], []
            for name, node in composed.nodes.items():
                for sub in node.subscriptions:
                    topic = names.get(sub.topic_name.rsplit("/", 1)[-1])
                    if topic is not None:
                        readers.append((topic, ROLES[name], _reader_kind(sub)))
                for pub in node.publishers:
                    topic = names.get(pub.topic_name.rsplit("/", 1)[-1])
                    if topic is not None:
                        module, kind = pub.msg_type.__module__.split(".")[:2]
                        publishers.append((topic, f"{module}/{kind}/{pub.msg_type.__name__}", ROLES[name]))
            assert sorted(readers) == sorted(step.readers)
            assert sorted(publishers) == sorted(GRAPH_PUBLICATIONS)
            publishes.calls.clear()
            progress = composed.run(stall_timeout_s=20.0)
            calls = dict(publishes.calls)
            composed.finish()
    assert progress.finished and progress.steps == 50
    per_step = {
        topic.rsplit("/", 1)[-1]: count / progress.steps
        for topic, count in calls.items()
        if topic.rsplit("/", 1)[-1] in names
    }
    assert per_step == {name: 1.0 for name in names}


@pytest.mark.ros
@pytest.mark.parametrize("recorder, shared_clock", [(False, False), (True, True), (True, False)])
def test_each_step_of_the_floor_publishes_the_five_and_delivers_each_to_all_its_readers(
    recorder, shared_clock
):
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.qos import ReliabilityPolicy

    from bench.pingpong import _add_graph_readers, _GraphController, _GraphSim
    from hls_common.executors import make_executor

    step = GraphStep(recorder, shared_clock)
    steps = 300
    context = Context()
    rclpy.init(context=context)
    spinner = make_executor("single_threaded", context)  # dispatches sub.callback as it is now
    nodes = {
        role: rclpy.create_node(f"test_graph_floor_{role}", context=context)
        for role in (SIM, CONTROLLER, RECORDER)
    }
    try:
        sim = _GraphSim(nodes[SIM], step)
        _GraphController(nodes[CONTROLLER], step)
        _add_graph_readers(nodes[RECORDER], step, RECORDER)
        counts = collections.Counter()
        found = []
        by_name = {graph_topic(topic): topic for topic, _, _ in GRAPH_PUBLICATIONS}
        for role, node in nodes.items():
            for sub in node.subscriptions:
                best_effort = sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                key = (
                    by_name[sub.topic_name],
                    role,
                    RECORDING if sub.raw else TIME_SOURCE if best_effort else LOOP,
                )
                found.append(key)

                def counted(msg, key=key, callback=sub.callback):
                    counts[key] += 1
                    callback(msg)

                sub.callback = counted
            spinner.add_node(node)
        assert sorted(found) == sorted(step.readers)

        def spin_until(condition, timeout_s=20.0):
            deadline = time.monotonic() + timeout_s
            while not condition() and time.monotonic() < deadline:
                spinner.spin_once(timeout_sec=0.05)
            return condition()

        assert spin_until(sim.ready)
        connected = False
        for _ in range(40):  # the controller answers once its publishers are matched too
            sim.start(1)
            if spin_until(lambda: sim.done, 0.5):
                connected = True
                break
        assert connected
        spin_until(lambda: False, 0.2)  # late answers of the connection
        counts.clear()
        with _PublishTimer() as publishes:
            sim.start(steps)
            assert spin_until(lambda: sim.done)
            spin_until(lambda: False, 0.3)  # the last step's controller_state to the recorder
        assert publishes.calls == {graph_topic(topic): steps for topic, _, _ in GRAPH_PUBLICATIONS}
        for key in step.readers:
            assert counts[key] == steps, (key, counts)
        assert set(counts) == set(step.readers)
    finally:
        for node in nodes.values():
            spinner.remove_node(node)
            node.destroy_node()
        spinner.shutdown()
        rclpy.shutdown(context=context)


@pytest.mark.ros
def test_the_one_process_graph_floor_gives_positive_steps_per_second():
    from bench.pingpong import one_process_graph_floor

    floor = one_process_graph_floor(200, rounds=2, recorder=True, shared_clock=True)
    assert isinstance(floor, GraphFloor) and floor.processes == 1 and floor.round_trips == 200
    assert len(floor.rounds_steps_per_s) == 2 and floor.steps_per_s == max(floor.rounds_steps_per_s)
    assert floor.steps_per_s > 0 and math.isfinite(floor.steps_per_s)
    extra = floor.extra()
    assert extra["floor_publications_per_step"] == 5 and extra["floor_subscriptions_per_step"] == 8
    assert extra["floor_kind"] == "graph" and extra["floor_recorder"] is True
    assert floor.describe() == (
        "graph step (5 publications, 8 subscriptions, + recorder, shared "
        "clock), 1 process, events, synchronous"
    )


@pytest.mark.ros
@pytest.mark.slow
def test_the_two_process_graph_floor_runs_its_sides_and_the_recorder_as_children(tmp_path):
    from bench.pingpong import two_process_graph_floor

    floor = two_process_graph_floor(200, rounds=1, recorder=True, log_dir=tmp_path, timeout_s=120)
    assert floor.processes == 2 and floor.step == GraphStep(recorder=True)
    assert len(floor.rounds_steps_per_s) == 1 and floor.steps_per_s > 0
    assert {path.name for path in tmp_path.iterdir()} == {"graph_controller.log", "graph_recorder.log"}
    assert floor.extra()["floor_subscriptions_per_step"] == 9


def _graph_floor(processes=1, steps_per_s=4500.0, recorder=True, shared_clock=True):
    return GraphFloor(
        processes,
        "events",
        "SYNCHRONOUS",
        steps_per_s,
        [4000.0, steps_per_s],
        1500,
        GraphStep(recorder, shared_clock),
    )


def test_a_graph_figure_gets_both_fractions_and_the_graph_floor_its_own_figure(tmp_path):
    floor = Floor(1, "events", "SYNCHRONOUS", 9000.0, [9000.0], 5000)
    figure = Figure(
        "lockstep",
        "(b) composed, + recorder",
        2700.0,
        "steps/s",
        extra={"recorder": True, "shared_clock": True},
    )
    rows = _with_floor(figure, floor, FRACTION_GOALS[(True, True)], _graph_floor())
    assert [row.name.strip() for row in rows] == [
        "(b) composed, + recorder",
        "fraction of its floor",
        "fraction of its graph floor",
    ]
    assert figure.extra["fraction_of_floor"] == pytest.approx(0.3)
    assert figure.extra["fraction_of_graph_floor"] == pytest.approx(0.6)
    assert figure.extra["graph_floor_steps_per_s"] == 4500.0
    assert figure.extra["graph_floor"].startswith("graph step (5 publications, 8 subscriptions")
    assert rows[2].value == pytest.approx(0.6) and rows[2].target == "" and rows[2].met is None
    # A graph floor alone still gives its fraction.
    alone = _with_floor(Figure("lockstep", "x", 900.0, "steps/s"), None, 0.3, _graph_floor())
    assert len(alone) == 2 and alone[0].extra["fraction_of_graph_floor"] == pytest.approx(0.2)
    assert "fraction_of_floor" not in alone[0].extra

    floors = Floors(5000, 3, tmp_path, graph_n=1500)
    floors.measured[(1, "events", "SYNCHRONOUS")] = [floor]
    key = Floors.graph_key(1, "events", "SYNCHRONOUS", True, True)
    floors.graph_measured[key] = [_graph_floor(steps_per_s=4200.0), _graph_floor()]
    assert floors.best_graph(1, "events", "SYNCHRONOUS", True, True).steps_per_s == 4500.0
    assert floors.best_graph(1, "events", "SYNCHRONOUS", True, False) is None
    # Processes share no clock: asked with one, the key is the unshared one.
    assert Floors.graph_key(2, "events", "SYNCHRONOUS", True, True)[3] == GraphStep(True, False)
    rows = floors.figures()
    assert [row.name for row in rows] == [
        "floor: Float64 ping-pong, 1 process, events, synchronous",
        "floor: graph step (5 publications, 8 subscriptions, + recorder, shared clock), "
        "1 process, events, synchronous",
    ]
    graph_row = rows[1]
    assert graph_row.value == 4500.0 and graph_row.unit == "steps/s"
    assert graph_row.extra["graph_floor_steps_per_s"] == 4500.0
    assert graph_row.extra["measurements_steps_per_s"] == [[4000.0, 4200.0], [4000.0, 4500.0]]
    assert graph_row.extra["floor_subscriptions_per_step"] == 8


def test_the_step_budget_shows_the_graph_floors_step_between_the_floor_and_the_goal():
    budget = step_budget(
        2, 1e-3, 10_000.0, 0.3, {"sim": [1000, 1000]}, {}, _PublishTimer(), {}, graph_floor_steps_per_s=4000.0
    )
    labels = [label for label, _, _ in budget]
    assert labels[:4] == [
        "wall time per step",
        "the floor's round trip (1 process)",
        "the graph floor's step (1 process)",
        "the goal's step (0.3 of the floor)",
    ]
    assert budget[2][1] == pytest.approx(250.0)
