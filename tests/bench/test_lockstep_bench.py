"""bench.lockstep: the fractions of the floor against issue 15's goals, and the step budget
(where a lockstep step's microseconds go, from timed calls)."""

from __future__ import annotations

import pytest

from bench import Figure
from bench.lockstep import FRACTION_GOALS, _PublishTimer, _with_floor, step_budget
from bench.pingpong import Floor


def _publishes(ns, calls):
    timer = _PublishTimer()
    timer.ns.update(ns)
    timer.calls.update(calls)
    return timer


def test_the_parts_add_up_to_their_callback_and_the_callbacks_and_executor_to_the_step():
    steps = 4
    # 4 steps in 2 ms of wall time: 500 us a step.
    budget = step_budget(
        steps,
        2e-3,
        10_000.0,
        0.3,
        callbacks={"sim": [100_000] * 4, "controller": [80_000] * 4, "recorder": [10_000] * 12},
        inner={"plant": ("sim", [20_000] * 4), "update": ("controller", [30_000] * 4)},
        publishes=_publishes(
            {"/a/joint_states": 4 * 40_000, "/a/current_command": 4 * 25_000, "/a/diagnostics": 7_000},
            {"/a/joint_states": 4, "/a/current_command": 4, "/a/diagnostics": 1},
        ),
        publishers_of={"/a/joint_states": "sim", "/a/current_command": "controller"},
    )
    us = {label: value for label, value, _ in budget}
    assert us["wall time per step"] == pytest.approx(500.0)
    assert us["the floor's round trip (1 process)"] == pytest.approx(100.0)
    assert us["the goal's step (0.3 of the floor)"] == pytest.approx(1e6 / 3000.0)
    assert us["sim"] == pytest.approx(100.0)
    assert us["sim: plant"] == pytest.approx(20.0)
    assert us["sim: publish /a/joint_states"] == pytest.approx(40.0)
    assert us["sim: the rest (message fields, Python calls)"] == pytest.approx(40.0)
    assert us["controller: the rest (message fields, Python calls)"] == pytest.approx(25.0)
    # A callback without timed parts has no rest row; a publish of no loop callback is left out.
    assert us["recorder"] == pytest.approx(30.0)
    assert not any(label.startswith("recorder:") or "diagnostics" in label for label in us)
    assert us["executor: waits, takes, deserialisation, other callbacks"] == pytest.approx(
        500.0 - 100.0 - 80.0 - 30.0
    )
    calls = {label: extra.get("calls_per_step") for label, _, extra in budget}
    assert calls["recorder"] == 3.0 and calls["sim: publish /a/joint_states"] == 1.0


def test_without_a_floor_the_budget_has_no_floor_rows():
    budget = step_budget(2, 1e-3, None, 0.3, {"sim": [1000, 1000]}, {}, _PublishTimer(), {})
    assert [label for label, _, _ in budget] == [
        "wall time per step",
        "sim",
        "executor: waits, takes, deserialisation, other callbacks",
    ]


def test_the_publish_timer_times_every_publish_per_topic_and_restores_the_class():
    from rclpy.publisher import Publisher

    original = Publisher.publish

    class FakePublisher:
        topic_name = "/ax/joint_states"
        sent = []

    def fake_publish(publisher, msg):
        publisher.sent.append(msg)

    Publisher.publish = fake_publish
    try:
        with _PublishTimer() as timer:
            fake = FakePublisher()
            Publisher.publish(fake, 1)
            Publisher.publish(fake, 2)
        assert Publisher.publish is fake_publish
        assert fake.sent == [1, 2]
        assert timer.calls == {"/ax/joint_states": 2} and timer.ns["/ax/joint_states"] > 0
    finally:
        Publisher.publish = original


def test_a_graph_figure_gets_its_fraction_of_the_floor_as_a_figure_against_its_goal():
    floor = Floor(
        processes=1,
        executor="events",
        publication="SYNCHRONOUS",
        steps_per_s=9000.0,
        rounds_steps_per_s=[8000.0, 9000.0],
    )
    figure = Figure("lockstep", "(b) composed, + recorder", 2700.0, "steps/s", extra={"recorder": True})
    graph, fraction = _with_floor(figure, floor, FRACTION_GOALS[(True, True)])
    assert graph is figure and graph.extra["fraction_of_floor"] == pytest.approx(0.3)
    assert graph.extra["floor_steps_per_s"] == 9000.0 and graph.extra["fraction_goal"] == 0.3
    assert graph.extra["floor"] == "Float64 ping-pong, 1 process, events, synchronous"
    assert fraction.name.strip() == "fraction of its floor" and fraction.name.startswith(" ")
    assert fraction.value == pytest.approx(0.3) and fraction.target == ">= 0.3" and fraction.met
    slower = Figure("lockstep", "(b) composed, + recorder", 2600.0, "steps/s")
    assert _with_floor(slower, floor, 0.3)[1].met is False
    # Without a floor measured: the figure alone.
    assert _with_floor(Figure("lockstep", "x", 1.0, "steps/s"), None, 0.3) == [
        Figure("lockstep", "x", 1.0, "steps/s")
    ]
    assert FRACTION_GOALS == {(False, False): 0.8, (False, True): 0.7, (True, False): 0.4, (True, True): 0.3}
