"""Benchmark 1: closed-loop lockstep throughput through the ROS graph.

Figures (case2 / step scenario, 10 kHz control, 10 plant sub-steps):

* baseline, no ROS: a Python loop stepping ``SimulatorCore`` (``BallscrewPlant``), the
  ``ReferenceProfile`` and ``ControllerRuntime`` one period at a time — the Python work of
  the three nodes without messages — and the fused njit ``simulate_closed_loop``;
* (a) the graph as separate processes (sim + controller + reference + design node), without
  and with the recorder, under several executor / Fast DDS publication settings;
* (b) the same nodes composed in one process (``hls_bringup.composed``), without and with
  the recorder;
* the per-call wall time of the sim's command callback and the controller's measurement
  callback inside the composed graph (messages included), and the controller's own
  ``compute_time_s`` from the bag.

Steps per second are counted from the simulator's resume to its 'finished', as ``hls run``
counts them; the real-time factor is steps/s over 10,000 steps/s.

Floors (:mod:`bench.pingpong`), measured in the same run with the graph's executor, loop
QoS and publication mode: an rclpy ``Float64`` ping-pong between two processes, measured
just before and just after the process variants, and within one process, before and
after the composed variants (the best of all rounds is the floor; every round is in
``extra``). Each graph figure carries ``extra.floor_steps_per_s`` and
``extra.fraction_of_floor`` (steps/s over the floor's round trips/s): the processes
variants against the 2-process floor of their executor and publication mode, the composed
variants against the 1-process floor of theirs. One step is at least one round trip (a
measurement out, a command back), so 1.0 is the most the graph could reach; a fraction
travels between machines where the absolute figure does not.

Graph floors (:class:`bench.pingpong.GraphStep`), measured alongside each ping-pong floor:
one step is the graph's own five publications (``/clock``, ``joint_states``, ``true_state``
from the simulator's side; ``current_command``, ``controller_state`` from the controller's
side, with the graph's message types), each taken by the subscriptions that take it in the
variant (the loop's two, the controller's ``TimeSource`` on ``/clock``, and with the
recorder its six: five ``raw=True`` and its ``TimeSource``; a composed graph with a shared
clock drops the controller's), all with empty callbacks. The processes variants are
divided by the 2-process graph floor of their executor, publication mode and recorder (the
recorder's readers in a process of their own), the composed ones by the 1-process graph
floor of theirs (and of their shared clock): ``extra.graph_floor_steps_per_s`` and
``extra.fraction_of_graph_floor``. What the fraction of the graph floor misses of 1.0 is the
suite's own code in a step (plant, controller, recorder writes, message fields, and the
nodes' timers); what the graph floor misses of the ping-pong floor is the transport of the
step's extra messages and subscriptions.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from . import Figure, figure_printer, percentile

__all__ = ["run", "python_loop_rate", "fused_loop_rate", "lockstep_graph", "Floors"]

CASE, SCENARIO = "case2", "step"
CONTROL_RATE_HZ = 10_000.0
COMMAND = "python -m bench lockstep"
#: Issue 15's goals as fractions of the floor: ``{(composed, recorder): fraction}``.
FRACTION_GOALS = {(False, False): 0.8, (False, True): 0.7, (True, False): 0.4, (True, True): 0.3}
COMPOSED_RECORDER_GOAL = FRACTION_GOALS[(True, True)]
#: ``observation_batch_steps`` of the batched runs: 10 ms of the 10 kHz loop per batch.
OBSERVATION_BATCH_STEPS = 100


def _gains_and_plant():
    from ballscrew_sim.plant import PlantParameters
    from hls_controller.gains import ControllerGains
    from hls_design.design import design_from_params

    result = design_from_params({"weight.preset": "case2"})
    return ControllerGains.from_design(result, revision=1), PlantParameters.from_file()


def python_loop_rate(n_steps: int) -> Dict[str, float]:
    """The three nodes' per-step Python work without ROS, stepped by a Python loop.

    Returns
    -------
    dict
        ``steps_per_s`` of the plain loop, and from a second, instrumented pass the mean
        per-step wall time [µs] of the simulator core (advance + measure), the reference
        and the controller runtime.
    """
    from ballscrew_sim.simulator import SimSettings, SimulatorCore
    from hls_controller.controller_config import REFERENCE_NODE_NAME, ReferenceNodeConfig, default_params
    from hls_controller.runtime import ControllerRuntime

    gains, plant = _gains_and_plant()
    reference_params = default_params(REFERENCE_NODE_NAME)
    reference_params.update({"profile": "step", "amplitude_m": 1.0e-3, "start_time_s": 0.01})
    profile = ReferenceNodeConfig.from_params(reference_params).profile

    def fresh():
        core = SimulatorCore(plant, SimSettings(mode="lockstep"))
        runtime = ControllerRuntime()
        runtime.set_gains(gains)
        core.begin()
        return core, runtime

    core, runtime = fresh()
    ts = plant.control_period_s
    for _ in range(200):  # warm the kernels' dispatch
        runtime.set_reference(profile.evaluate(core.time_s)[0])
        core.on_command(runtime.step(core.time_s, core.position_m, core.velocity_m_s))
    core, runtime = fresh()
    start = time.perf_counter()
    for k in range(n_steps):
        t = k * ts
        runtime.set_reference(profile.evaluate(t)[0])
        core.on_command(runtime.step(t, core.position_m, core.velocity_m_s))
    elapsed = time.perf_counter() - start

    core, runtime = fresh()
    clock = time.perf_counter_ns
    sim_ns = ref_ns = ctrl_ns = 0
    for k in range(n_steps):
        t = k * ts
        t0 = clock()
        runtime.set_reference(profile.evaluate(t)[0])
        t1 = clock()
        command = runtime.step(t, core.position_m, core.velocity_m_s)
        t2 = clock()
        core.on_command(command)
        t3 = clock()
        ref_ns += t1 - t0
        ctrl_ns += t2 - t1
        sim_ns += t3 - t2
    return {
        "steps_per_s": n_steps / elapsed,
        "sim_core_us": sim_ns / n_steps / 1e3,
        "reference_us": ref_ns / n_steps / 1e3,
        "controller_us": ctrl_ns / n_steps / 1e3,
    }


def fused_loop_rate(n_steps: int) -> float:
    """Control steps per second of ``simulate_closed_loop`` (compiled, warmed up)."""
    import numpy as np

    from hls_tools.closed_loop import simulate_closed_loop

    gains, plant = _gains_and_plant()
    reference = np.full(n_steps, plant.initial_position_m)
    reference[100:] += 1.0e-3
    simulate_closed_loop(gains, plant, reference[:100])
    start = time.perf_counter()
    simulate_closed_loop(gains, plant, reference)
    return n_steps / (time.perf_counter() - start)


def lockstep_graph(
    duration_s: float, bag_path: Optional[Path], recorder: bool, observation_batch_steps: int = 1
):
    """The ``hls run --case case2 --scenario step`` graph, ``duration_s`` of sim time, with the
    simulator's and the controller's ``observation_batch_steps``."""
    from hls_bringup.graph import Scenario, graph_description

    from .graphrun import graph_without

    graph = graph_description(CASE, SCENARIO, bag_path=bag_path)
    graph.node("ballscrew_sim").run_parameters["stop_time_s"] = duration_s
    if observation_batch_steps > 1:
        for node in ("ballscrew_sim", "hls_controller"):
            graph.node(node).parameters["observation_batch_steps"] = observation_batch_steps
    graph = Scenario(graph.case, graph.scenario, duration_s, graph.nodes)
    return graph if recorder else graph_without(graph, ["recorder"])


def _process_run(
    work: Path, duration_s: float, recorder: bool, executor: str, publication: str
) -> Tuple[float, Dict[str, int]]:
    from .graphrun import run_lockstep_processes

    work.mkdir(parents=True)
    graph = lockstep_graph(duration_s, work / "bag" if recorder else None, recorder)
    result = run_lockstep_processes(
        graph, work, env={"HLS_EXECUTOR": executor, "RMW_FASTRTPS_PUBLICATION_MODE": publication}
    )
    return result.steps_per_s, result.exit_codes


class _CallTimer:
    """Wraps a method of a class (before its objects are built) to time every call."""

    def __init__(self, cls, name: str) -> None:
        self.cls, self.name = cls, name
        self.original = getattr(cls, name)
        self.times_ns: List[int] = []

    def __enter__(self) -> "_CallTimer":
        original, times, clock = self.original, self.times_ns, time.perf_counter_ns

        def timed(obj, *args, **kwargs):
            start = clock()
            result = original(obj, *args, **kwargs)
            times.append(clock() - start)
            return result

        setattr(self.cls, self.name, timed)
        return self

    def __exit__(self, *exc_info) -> None:
        setattr(self.cls, self.name, self.original)


class _PublishTimer:
    """Times every ``rclpy`` ``Publisher.publish`` (patched on the class) per topic: in a
    synchronous composed graph a publish includes Fast DDS's delivery to the readers of the
    same process (serialisation, history, the readers' notification), not their callbacks."""

    def __init__(self) -> None:
        self.ns: Dict[str, int] = {}
        self.calls: Dict[str, int] = {}

    def __enter__(self) -> "_PublishTimer":
        from rclpy.publisher import Publisher

        self.original = original = Publisher.publish
        ns, calls, clock, names = self.ns, self.calls, time.perf_counter_ns, {}

        def timed(publisher, msg) -> None:
            start = clock()
            original(publisher, msg)
            spent = clock() - start
            name = names.get(id(publisher))
            if name is None:
                name = names[id(publisher)] = publisher.topic_name
            ns[name] = ns.get(name, 0) + spent
            calls[name] = calls.get(name, 0) + 1

        Publisher.publish = timed
        return self

    def __exit__(self, *exc_info) -> None:
        from rclpy.publisher import Publisher

        Publisher.publish = self.original


def step_budget(
    steps: int,
    elapsed_s: float,
    floor_steps_per_s: Optional[float],
    goal_fraction: float,
    callbacks: Dict[str, List[int]],
    inner: Dict[str, Tuple[str, List[int]]],
    publishes: _PublishTimer,
    publishers_of: Dict[str, str],
    graph_floor_steps_per_s: Optional[float] = None,
) -> List[Tuple[str, float, Dict[str, object]]]:
    """Where one lockstep step's wall microseconds go in a composed graph.

    Parameters
    ----------
    steps, elapsed_s : int, float
        Steps of the timed run and its wall time (resume to finish).
    floor_steps_per_s : float or None
        The same run's 1-process ping-pong floor (round trips/s).
    goal_fraction : float
        The goal as a fraction of the floor (the goal's step is ``1 / (goal * floor)``).
    callbacks : dict
        ``{callback label: per-call ns}`` of the callbacks that run each step.
    inner : dict
        ``{label: (callback label it runs in, per-call ns)}``: timed calls inside them.
    publishes : _PublishTimer
        Per-topic publish time; ``publishers_of[topic]`` names the callback that publishes it.
    graph_floor_steps_per_s : float, optional
        The same run's 1-process graph floor of the timed graph's setting (steps/s): the
        step's messages with empty callbacks.

    Returns
    -------
    list of (label, us per step, extra)
        The step; the floor's round trip, the graph floor's step (when given; the transport's
        and the executor's share of a step) and the goal's step; each callback, then its timed
        parts (``"callback: part"``) and its untimed rest; and the executor's part: the
        step's wall time that no callback took (waits, takes, deserialisation, timers).
        The parts of a callback add up to it, the callbacks and the executor to the step.
    """

    def per_step(ns: float) -> float:
        return ns / 1e3 / steps

    step_us = elapsed_s * 1e6 / steps
    rows: List[Tuple[str, float, Dict[str, object]]] = [("wall time per step", step_us, {})]
    if floor_steps_per_s:
        rows.append(("the floor's round trip (1 process)", 1e6 / floor_steps_per_s, {}))
    if graph_floor_steps_per_s:
        rows.append(("the graph floor's step (1 process)", 1e6 / graph_floor_steps_per_s, {}))
    if floor_steps_per_s:
        rows.append(
            (
                f"the goal's step ({goal_fraction:g} of the floor)",
                1e6 / (goal_fraction * floor_steps_per_s),
                {},
            )
        )
    in_callbacks = 0.0
    for label, times in callbacks.items():
        total = per_step(sum(times))
        in_callbacks += total
        rows.append((label, total, {"calls_per_step": len(times) / steps}))
        parts = [(name, per_step(sum(t)), len(t)) for name, (parent, t) in inner.items() if parent == label]
        parts += [
            (f"publish {topic}", per_step(publishes.ns[topic]), publishes.calls[topic])
            for topic, parent in publishers_of.items()
            if parent == label
        ]
        if not parts:
            continue
        for name, us, calls in parts:
            rows.append((f"{label}: {name}", us, {"calls_per_step": calls / steps}))
        rows.append(
            (f"{label}: the rest (message fields, Python calls)", total - sum(us for _, us, _ in parts), {})
        )
    rows.append(("executor: waits, takes, deserialisation, other callbacks", step_us - in_callbacks, {}))
    return rows


def _composed_run(
    work: Path,
    duration_s: float,
    recorder: bool,
    synchronous: bool,
    share_clock: bool,
    timers: Tuple[_CallTimer, ...] = (),
    observation_batch_steps: int = 1,
) -> Dict[str, object]:
    import os

    from hls_bringup.composed import ComposedGraph

    work.mkdir(parents=True)
    graph = lockstep_graph(duration_s, work / "bag" if recorder else None, recorder, observation_batch_steps)
    # Explicit either way: ComposedGraph only sets the mode when it is unset.
    os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] = "SYNCHRONOUS" if synchronous else "ASYNCHRONOUS"
    with ComposedGraph(
        graph, work / "params", synchronous_publication=synchronous, share_sim_clock=share_clock
    ) as composed:
        composed.wait_ready()
        start, cpu = time.monotonic(), time.process_time()
        progress = composed.run()
        elapsed, cpu = time.monotonic() - start, time.process_time() - cpu
        bag = composed.finish()
    return {
        "steps_per_s": progress.steps / elapsed,
        "cpu_us_per_step": cpu / progress.steps * 1e6,
        "steps": progress.steps,
        "bag": bag,
    }


class Floors:
    """The ping-pong and graph floors of one benchmark run, measured on demand and kept per
    setting.

    ``measure(processes, executor, publication)`` adds a ping-pong measurement (best of
    ``rounds`` runs of ``n`` round trips); ``best(...)`` is the best over every measurement
    of that setting so far, the floor the graph figures are divided by.
    ``measure_graph(processes, executor, publication, recorder, shared_clock)`` and
    ``best_graph(...)`` do the same for the graph floor (runs of ``graph_n`` steps, default
    ``n``), which counts the graph's messages of one step (:class:`bench.pingpong.GraphStep`).
    """

    def __init__(self, n: int, rounds: int, log_dir: Path, graph_n: Optional[int] = None) -> None:
        self.n, self.rounds, self.log_dir = n, rounds, Path(log_dir)
        self.graph_n = graph_n or n
        self.measured: Dict[Tuple[int, str, str], list] = {}
        self.graph_measured: Dict[tuple, list] = {}

    def measure(self, processes: int, executor: str, publication: str):
        from .pingpong import one_process_floor, two_process_floor

        if processes == 2:
            floor = two_process_floor(
                self.n,
                self.rounds,
                executor,
                publication,
                log_dir=self.log_dir / f"pingpong_{executor}_{publication}",
            )
        else:
            floor = one_process_floor(self.n, self.rounds, executor, publication)
        self.measured.setdefault((processes, executor, publication), []).append(floor)
        print(
            f"  floor: {floor.describe()}: {floor.steps_per_s:,.0f} round trips/s "
            f"(rounds: {', '.join(f'{r:,.0f}' for r in floor.rounds_steps_per_s)})",
            flush=True,
        )
        return floor

    def best(self, processes: int, executor: str, publication: str):
        floors = self.measured.get((processes, executor, publication), [])
        return max(floors, key=lambda f: f.steps_per_s) if floors else None

    @staticmethod
    def graph_key(
        processes: int, executor: str, publication: str, recorder: bool, shared_clock: bool = False
    ) -> tuple:
        """The graph floor's setting: separate processes share no clock (each has its own
        ``TimeSource``), and without the recorder there is none to share."""
        from .pingpong import GraphStep

        return (processes, executor, publication, GraphStep(recorder, shared_clock and processes == 1))

    def measure_graph(
        self, processes: int, executor: str, publication: str, recorder: bool, shared_clock: bool = False
    ):
        """Measure the graph floor of a setting (as :meth:`measure`); returns it."""
        from .pingpong import one_process_graph_floor, two_process_graph_floor

        key = self.graph_key(processes, executor, publication, recorder, shared_clock)
        step = key[3]
        if processes == 2:
            floor = two_process_graph_floor(
                self.graph_n,
                self.rounds,
                executor,
                publication,
                step.recorder,
                log_dir=self.log_dir / f"graph_{executor}_{publication}_{int(step.recorder)}",
            )
        else:
            floor = one_process_graph_floor(
                self.graph_n, self.rounds, executor, publication, step.recorder, step.shared_clock
            )
        self.graph_measured.setdefault(key, []).append(floor)
        print(
            f"  floor: {floor.describe()}: {floor.steps_per_s:,.0f} steps/s "
            f"(rounds: {', '.join(f'{r:,.0f}' for r in floor.rounds_steps_per_s)})",
            flush=True,
        )
        return floor

    def best_graph(
        self, processes: int, executor: str, publication: str, recorder: bool, shared_clock: bool = False
    ):
        """The best graph floor of that setting so far (None before one is measured)."""
        floors = self.graph_measured.get(
            self.graph_key(processes, executor, publication, recorder, shared_clock), []
        )
        return max(floors, key=lambda f: f.steps_per_s) if floors else None

    def figures(self) -> List[Figure]:
        """One figure per floor setting, ping-pong then graph floors: the best, every
        measurement's rounds in ``extra``."""
        kinds = (
            (self.measured, "floor_steps_per_s", "hls_common.qos.DATA_QOS (reliable, keep last 10000)"),
            (
                self.graph_measured,
                "graph_floor_steps_per_s",
                "hls_common.qos.DATA_QOS (reliable, keep last 10000) on every topic; the "
                "time sources' /clock: best effort, depth 1",
            ),
        )
        rows = []
        for measured, key, qos in kinds:
            for floors in measured.values():
                best = max(floors, key=lambda f: f.steps_per_s)
                rows.append(
                    Figure(
                        "lockstep",
                        f"floor: {best.describe()}",
                        best.steps_per_s,
                        "steps/s",
                        command=COMMAND,
                        extra={
                            **best.extra(),
                            key: best.steps_per_s,
                            "measurements_steps_per_s": [f.rounds_steps_per_s for f in floors],
                            "qos": qos,
                        },
                    )
                )
        return rows


def _with_floor(figure: Figure, floor, goal: float, graph_floor=None) -> List[Figure]:
    """``figure`` with ``extra.floor_steps_per_s`` and ``extra.fraction_of_floor``, and the
    fraction as a figure of its own against its ``goal`` (issue 15's goals are fractions).

    With a ``graph_floor`` (:class:`bench.pingpong.GraphFloor`, the same messages per step as
    the graph), also ``extra.graph_floor_steps_per_s`` and ``extra.fraction_of_graph_floor``,
    and that fraction as a figure (no goal: what it misses of 1.0 is the suite's own code).
    """
    rows = [figure]
    if floor is not None:
        fraction = figure.value / floor.steps_per_s
        figure.extra["floor_steps_per_s"] = floor.steps_per_s
        figure.extra["fraction_of_floor"] = fraction
        figure.extra["fraction_goal"] = goal
        figure.extra["floor"] = floor.describe()
        rows.append(
            Figure(
                "lockstep",
                "    fraction of its floor",
                fraction,
                "",
                target=f">= {goal:g}",
                met=fraction >= goal,
                command=COMMAND,
                extra={"floor_steps_per_s": floor.steps_per_s},
            )
        )
    if graph_floor is not None:
        fraction = figure.value / graph_floor.steps_per_s
        figure.extra["graph_floor_steps_per_s"] = graph_floor.steps_per_s
        figure.extra["fraction_of_graph_floor"] = fraction
        figure.extra["graph_floor"] = graph_floor.describe()
        rows.append(
            Figure(
                "lockstep",
                "    fraction of its graph floor",
                fraction,
                "",
                command=COMMAND,
                extra={
                    "graph_floor_steps_per_s": graph_floor.steps_per_s,
                    "graph_floor": graph_floor.describe(),
                },
            )
        )
    return rows


def _controller_compute_times(bag: Path) -> Tuple[float, float]:
    from hls_tools.bag import read_bag

    data = read_bag(bag)
    times = data.controller_state["compute_time_s"] * 1e6
    return percentile(times, 50), percentile(times, 99)


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run benchmark 1 and print its figures; ``quick``: shorter runs, fewer variants."""
    import os

    figures: List[Figure] = []
    add = figure_printer(figures)

    duration_s = 0.5 if quick else 2.0
    n_steps = int(round(duration_s * CONTROL_RATE_HZ))
    print(f"lockstep: {CASE}/{SCENARIO}, {duration_s:g} s of sim time = {n_steps} steps per run")
    base = _baselines(n_steps, add)
    work_root = Path(tempfile.mkdtemp(prefix="hls_bench_lockstep_"))
    saved_mode = os.environ.get("RMW_FASTRTPS_PUBLICATION_MODE")
    try:
        # The graph floors run several times slower than the ping-pong: shorter rounds.
        floors = Floors(min(n_steps, 10_000), 3, work_root / "floors", graph_n=1500 if quick else 5000)
        _process_graphs(work_root, duration_s, quick, floors, base, add)
        _composed_graphs(work_root, duration_s, quick, floors, base, add)
        _batched_observation(work_root, duration_s, 3 if quick else 5, floors, add)
        for figure in floors.figures():
            add(figure)
        _step_budget(work_root, duration_s, floors, add)
    finally:
        if saved_mode is None:
            os.environ.pop("RMW_FASTRTPS_PUBLICATION_MODE", None)
        else:
            os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] = saved_mode
        shutil.rmtree(work_root, ignore_errors=True)
    if out_dir is not None:
        _plot(figures, Path(out_dir) / "lockstep.png")
    return figures


#: The loop without ROS, against which every graph's rate is a ratio.
BASELINE = "Python loop without ROS"


def _baselines(n_steps: int, add) -> float:
    """The loops without ROS (the Python loop, its parts, the fused loop); the Python loop's
    rate [steps/s]."""
    loop = python_loop_rate(n_steps)
    fused = fused_loop_rate(max(n_steps, 100_000))
    base = loop["steps_per_s"]
    add(
        Figure(
            "lockstep",
            "baseline: Python loop SimulatorCore+ControllerRuntime",
            base,
            "steps/s",
            command=COMMAND,
            extra={k: v for k, v in loop.items()},
        )
    )
    add(Figure("lockstep", "  sim core per step (advance+measure)", loop["sim_core_us"], "us"))
    add(
        Figure(
            "lockstep",
            "  controller runtime per step",
            loop["controller_us"],
            "us",
            target="< 50",
            met=loop["controller_us"] < 50,
        )
    )
    add(Figure("lockstep", "  reference profile per step", loop["reference_us"], "us"))
    add(
        Figure(
            "lockstep",
            "baseline: fused njit closed_loop",
            fused,
            "steps/s",
            baseline=BASELINE,
            ratio=fused / base,
            command=COMMAND,
        )
    )

    return base


def _process_graphs(
    work_root: Path, duration_s: float, quick: bool, floors: "Floors", base: float, add
) -> None:
    """(a) The graph in separate processes, each variant against its floors (measured before
    and after the runs)."""
    import rclpy

    # (a) separate processes. The default environment of `hls run` first.
    process_variants = [("events", "SYNCHRONOUS", False), ("events", "SYNCHRONOUS", True)]
    if not quick:
        process_variants = (
            [("single_threaded", "ASYNCHRONOUS", False), ("events", "ASYNCHRONOUS", False)]
            + process_variants
            + [("events", "ASYNCHRONOUS", True)]
        )
    process_settings = list(dict.fromkeys((e, p) for e, p, _ in process_variants))
    process_graph_settings = list(dict.fromkeys(process_variants))
    for executor, publication in process_settings:
        floors.measure(2, executor, publication)
    for executor, publication, recorder in process_graph_settings:
        floors.measure_graph(2, executor, publication, recorder)
    graph_rows = []
    rclpy.init()
    try:
        for i, (executor, publication, recorder) in enumerate(process_variants):
            rate, codes = _process_run(work_root / f"proc{i}", duration_s, recorder, executor, publication)
            figure = _steps_figure(
                f"(a) processes, {executor}, {publication.lower()}{', + recorder' if recorder else ''}",
                rate,
                5000,
                BASELINE,
                rate / base,
                {"exit_codes": codes, "executor": executor, "publication": publication, "recorder": recorder},
            )
            graph_rows.append((figure, (2, executor, publication)))
    finally:
        rclpy.shutdown()
    # Again after the graph runs: a load change during them shows as two floors.
    for executor, publication in process_settings:
        floors.measure(2, executor, publication)
    for executor, publication, recorder in process_graph_settings:
        floors.measure_graph(2, executor, publication, recorder)
    for figure, key in graph_rows:
        recorder = figure.extra["recorder"]
        for row in _with_floor(
            figure,
            floors.best(*key),
            FRACTION_GOALS[(False, recorder)],
            floors.best_graph(*key, recorder),
        ):
            add(row)


def _composed_graphs(
    work_root: Path, duration_s: float, quick: bool, floors: "Floors", base: float, add
) -> None:
    """(b) The graph composed in one process, each variant against its floors, with the
    controller's compute time from the bag when the recorder runs."""
    composed_variants = [(False, True, True), (True, True, True)]
    if not quick:
        composed_variants = [(True, False, False), (True, True, False)] + composed_variants
    composed_settings = list(
        dict.fromkeys(
            ("events", "SYNCHRONOUS" if synchronous else "ASYNCHRONOUS")
            for _, synchronous, _ in composed_variants
        )
    )
    composed_graph_settings = list(
        dict.fromkeys(
            Floors.graph_key(
                1, "events", "SYNCHRONOUS" if synchronous else "ASYNCHRONOUS", recorder, share_clock
            )
            for recorder, synchronous, share_clock in composed_variants
        )
    )
    for executor, publication in composed_settings:
        floors.measure(1, executor, publication)
    for _, executor, publication, step in composed_graph_settings:
        floors.measure_graph(1, executor, publication, step.recorder, step.shared_clock)
    composed_rows = []
    for i, (recorder, synchronous, share_clock) in enumerate(composed_variants):
        result = _composed_run(work_root / f"comp{i}", duration_s, recorder, synchronous, share_clock)
        rate = float(result["steps_per_s"])
        label = _composed_label(recorder, synchronous, share_clock)
        rows = [
            (
                _steps_figure(
                    label,
                    rate,
                    10_000,
                    BASELINE,
                    rate / base,
                    {"recorder": recorder, "synchronous": synchronous, "shared_clock": share_clock},
                ),
                (1, "events", "SYNCHRONOUS" if synchronous else "ASYNCHRONOUS"),
            ),
            (_realtime_factor(rate), None),
        ]
        if recorder and result["bag"] is not None:
            p50, p99 = _controller_compute_times(Path(result["bag"]))
            rows += [
                (
                    Figure(
                        "lockstep",
                        "    controller compute_time_s (bag) p50",
                        p50,
                        "us",
                        target="< 50",
                        met=p50 < 50,
                    ),
                    None,
                ),
                (Figure("lockstep", "    controller compute_time_s (bag) p99", p99, "us"), None),
            ]
        composed_rows += rows
    for executor, publication in composed_settings:
        floors.measure(1, executor, publication)
    for _, executor, publication, step in composed_graph_settings:
        floors.measure_graph(1, executor, publication, step.recorder, step.shared_clock)
    for figure, key in composed_rows:
        if key:
            recorder = figure.extra["recorder"]
            rows = _with_floor(
                figure,
                floors.best(*key),
                FRACTION_GOALS[(True, recorder)],
                floors.best_graph(*key, recorder, figure.extra["shared_clock"]),
            )
        else:
            rows = [figure]
        for row in rows:
            add(row)


def _steps_figure(
    label: str, rate: float, target_steps_per_s: int, baseline: str, ratio: float, extra: Dict[str, Any]
) -> Figure:
    """A graph's steps per wall second against ``baseline``, with its 10 kHz real-time
    factor (``rtf_10khz``) first in ``extra``."""
    return Figure(
        "lockstep",
        label,
        rate,
        "steps/s",
        target=f">= {target_steps_per_s}",
        met=rate >= target_steps_per_s,
        baseline=baseline,
        ratio=ratio,
        command=COMMAND,
        extra={"rtf_10khz": rate / CONTROL_RATE_HZ, **extra},
    )


def _composed_label(recorder: bool, synchronous: bool, share_clock: bool) -> str:
    """``'(b) composed, events, synchronous, shared clock, + recorder'``: a composed variant."""
    return (
        f"(b) composed, events, {'synchronous' if synchronous else 'asynchronous'}"
        f"{', shared clock' if share_clock else ''}{', + recorder' if recorder else ''}"
    )


def _realtime_factor(rate: float) -> Figure:
    """The real-time factor at 10 kHz of a graph figure of ``rate`` steps/s, as its sub-figure."""
    return Figure(
        "lockstep",
        "    real-time factor at 10 kHz",
        rate / CONTROL_RATE_HZ,
        "",
        target=">= 1.0",
        met=rate >= CONTROL_RATE_HZ,
    )


def _batched_observation(work_root: Path, duration_s: float, rounds: int, floors: "Floors", add) -> None:
    """The composed graph with the recorder, its observation per step and in batches of
    :data:`OBSERVATION_BATCH_STEPS` (``true_state_batch``, ``controller_state_batch``), in
    ``rounds`` interleaved pairs of runs: the best of each, their ratio, and the CPU time per
    step of the process (the graph is one thread, so it is the step's cost whatever the
    host's load does to the wall time)."""
    runs: Dict[int, List[Dict[str, object]]] = {1: [], OBSERVATION_BATCH_STEPS: []}
    for i in range(rounds):
        for batch in runs:
            runs[batch].append(
                _composed_run(
                    work_root / f"batched{i}_{batch}",
                    duration_s,
                    True,
                    True,
                    True,
                    observation_batch_steps=batch,
                )
            )
    best = {batch: max(float(r["steps_per_s"]) for r in rs) for batch, rs in runs.items()}
    cpu = {batch: min(float(r["cpu_us_per_step"]) for r in rs) for batch, rs in runs.items()}
    per_step, batched = best[1], best[OBSERVATION_BATCH_STEPS]
    same_graph = f"the same graph, observation per step (best of {rounds} interleaved rounds each)"
    figure = _steps_figure(
        f"{_composed_label(True, True, True)}, observation in batches of {OBSERVATION_BATCH_STEPS}",
        batched,
        10_000,
        same_graph,
        batched / per_step,
        {
            "recorder": True,
            "synchronous": True,
            "shared_clock": True,
            "observation_batch_steps": OBSERVATION_BATCH_STEPS,
            "rounds_steps_per_s": [float(r["steps_per_s"]) for r in runs[OBSERVATION_BATCH_STEPS]],
            "per_step_rounds_steps_per_s": [float(r["steps_per_s"]) for r in runs[1]],
        },
    )
    # The ping-pong floor only: the graph floor counts five per-step messages, no floor of
    # a batched step.
    for row in _with_floor(figure, floors.best(1, "events", "SYNCHRONOUS"), COMPOSED_RECORDER_GOAL):
        add(row)
    add(_realtime_factor(batched))
    add(
        Figure(
            "lockstep",
            "    CPU time per step (least of the rounds)",
            cpu[OBSERVATION_BATCH_STEPS],
            "us",
            baseline="the same graph, observation per step",
            ratio=cpu[OBSERVATION_BATCH_STEPS] / cpu[1],
        )
    )


def _step_budget(work_root: Path, duration_s: float, floors: "Floors", add) -> None:
    """Where a composed step's time goes (the loop callbacks, the numerics and publishes in
    them, the recorder's writes, the rest), and the callbacks' per-call wall time."""
    # Per-call wall time of the two loop callbacks inside the composed graph.
    from ballscrew_sim.sim_node import SimNode
    from hls_controller.controller_node import ControllerNode
    from hls_controller.reference_node import ReferenceNode

    # The step budget (the same timed run): the loop callbacks, the numerics and the
    # publishes inside them, the recorder's writes, and what is left for the executor.
    from ballscrew_sim.simulator import SimulatorCore
    from hls_controller.runtime import ControllerRuntime
    from hls_tools.bag.writer import BagWriter

    with (
        _CallTimer(SimNode, "_on_command") as sim_timer,
        _CallTimer(ControllerNode, "_on_measurement") as ctrl_timer,
        _CallTimer(ReferenceNode, "_on_clock") as ref_timer,
        _CallTimer(SimulatorCore, "on_command") as core_timer,
        _CallTimer(ControllerRuntime, "step") as runtime_timer,
        _CallTimer(BagWriter, "write") as write_timer,
        _PublishTimer() as publish_timer,
    ):
        timed = _composed_run(work_root / "timed", min(duration_s, 0.5), True, True, True)
    floor = floors.best(1, "events", "SYNCHRONOUS")
    graph_floor = floors.best_graph(1, "events", "SYNCHRONOUS", True, True)
    sim_label, ctrl_label = "sim _on_command", "controller _on_measurement"
    budget = step_budget(
        int(timed["steps"]),
        int(timed["steps"]) / float(timed["steps_per_s"]),
        floor.steps_per_s if floor else None,
        COMPOSED_RECORDER_GOAL,
        {
            sim_label: sim_timer.times_ns,
            ctrl_label: ctrl_timer.times_ns,
            "recorder RecorderNode writes (BagWriter.write)": write_timer.times_ns,
        },
        {
            "plant sub-steps and the measurement (SimulatorCore.on_command)": (
                sim_label,
                core_timer.times_ns,
            ),
            "controller update (ControllerRuntime.step)": (ctrl_label, runtime_timer.times_ns),
        },
        publish_timer,
        _loop_publishers(publish_timer),
        graph_floor_steps_per_s=graph_floor.steps_per_s if graph_floor else None,
    )
    print(
        f"  step budget of the composed graph (synchronous, shared clock, + recorder; "
        f"timed run: {float(timed['steps_per_s']):,.0f} steps/s):"
    )
    for i, (label, us, extra) in enumerate(budget):
        add(
            Figure(
                "lockstep",
                f"{'  ' if i else ''}step budget: {label}",
                us,
                "us",
                command=COMMAND,
                extra={**extra, "steps_per_s": timed["steps_per_s"]},
            )
        )
    for label, timer in (
        ("sim _on_command (3 publishes)", sim_timer),
        ("controller _on_measurement (2 publishes)", ctrl_timer),
        ("reference _on_clock (1 publish)", ref_timer),
    ):
        if not timer.times_ns:  # the trajectory reference has no per-step callback
            print(f"  composed callback: {label}: not called")
            continue
        us = [t / 1e3 for t in timer.times_ns]
        add(
            Figure(
                "lockstep",
                f"composed callback: {label} p50",
                percentile(us, 50),
                "us",
                target="< 50",
                met=percentile(us, 50) < 50,
                extra={"p99_us": percentile(us, 99), "calls": len(us)},
            )
        )


def _loop_publishers(publishes: _PublishTimer) -> Dict[str, str]:
    """``{topic: the loop callback that publishes it}`` for the topics a timed run published
    (the simulator's measurement, clock and true state; the controller's command and state),
    matched by the topic's last name (the graph's namespace is in front)."""
    from hls_common import topics

    owner_of = {
        name.rsplit("/", 1)[-1]: owner
        for owner, names in (
            ("sim _on_command", (topics.JOINT_STATES, topics.CLOCK, topics.PLANT_STATE)),
            ("controller _on_measurement", (topics.CURRENT_COMMAND, topics.CONTROLLER_STATE)),
        )
        for name in names
    }
    return {
        topic: owner_of[topic.rsplit("/", 1)[-1]]
        for topic in publishes.ns
        if topic.rsplit("/", 1)[-1] in owner_of
    }


def _plot(figures: List[Figure], path: Path) -> None:
    """Three panels: each graph variant as a fraction of its floor against its goal (and, as a
    dot, of its graph floor); the step budget of the timed composed run as one stacked bar
    against the floor's round trip, the graph floor's step and the goal's step; the absolute
    steps/s of every variant, baseline and floor (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    graphs = [f for f in figures if "fraction_of_floor" in f.extra]
    budget = {
        f.name.strip().removeprefix("step budget: "): f.value
        for f in figures
        if f.name.strip().startswith("step budget: ")
    }
    absolute = [f for f in figures if f.unit == "steps/s"]
    fig, (ax_f, ax_b, ax_a) = plt.subplots(
        3,
        1,
        figsize=(11, 0.32 * (len(graphs) + len(absolute)) + 8),
        layout="constrained",
        gridspec_kw={"height_ratios": [max(len(graphs), 1), 5.5, max(len(absolute), 1)]},
    )
    y = range(len(graphs))
    ax_f.barh(
        y,
        [f.extra["fraction_of_floor"] for f in graphs],
        color=["tab:green" if f.name.startswith("(b)") else "tab:blue" for f in graphs],
    )
    ax_f.scatter(
        [f.extra.get("fraction_goal", float("nan")) for f in graphs],
        y,
        marker="|",
        s=300,
        color="k",
        zorder=3,
        label="goal",
    )
    ax_f.scatter(
        [f.extra.get("fraction_of_graph_floor", float("nan")) for f in graphs],
        y,
        marker="o",
        s=30,
        color="tab:orange",
        zorder=3,
        label="of the graph floor",
    )
    ax_f.set_yticks(y, [f.name for f in graphs], fontsize=8)
    ax_f.set_xlim(0, 1)
    ax_f.invert_yaxis()
    ax_f.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=2)
    ax_f.set_title(
        "Lockstep steps/s as a fraction of the ping-pong floor (bars; 1.0: one round "
        "trip per step)\nand of the graph floor (dots: the step's messages, empty "
        "callbacks) of the same run",
        fontsize=10,
    )

    parts = [
        (k, v)
        for k, v in budget.items()
        if k.startswith(("sim _on_command: ", "controller _on_measurement: ", "recorder ", "executor: "))
    ]
    left = 0.0
    colours = plt.get_cmap("tab20").colors
    short = {
        "sim _on_command: ": "sim: ",
        "controller _on_measurement: ": "controller: ",
        " (message fields, Python calls)": "",
        ", other callbacks": "",
    }
    for i, (name, us) in enumerate(parts):
        for long, brief in short.items():
            name = name.replace(long, brief)
        ax_b.barh(
            1,
            us,
            left=left,
            height=0.8,
            color=colours[i % len(colours)],
            edgecolor="white",
            label=f"{name}: {us:.0f} us",
        )
        left += us
    floor = "the floor's round trip (1 process)"
    if floor in budget:
        ax_b.axvline(
            budget[floor], color="k", linestyle=":", linewidth=1.2, label=f"{floor}: {budget[floor]:.0f} us"
        )
    graph_floor = "the graph floor's step (1 process)"
    if graph_floor in budget:
        ax_b.axvline(
            budget[graph_floor],
            color="tab:orange",
            linestyle="-.",
            linewidth=1.2,
            label=f"{graph_floor}: {budget[graph_floor]:.0f} us",
        )
    goal = next((k for k in budget if k.startswith("the goal's step")), None)
    if goal:
        ax_b.axvline(
            budget[goal],
            color="tab:red",
            linestyle="--",
            linewidth=1.2,
            label=f"{goal}: {budget[goal]:.0f} us",
        )
    ax_b.set_ylim(0.5, 1.5)
    ax_b.set_yticks([])
    ax_b.set_xlabel("us per step")
    ax_b.set_title(
        f"Step budget of the composed graph with the recorder "
        f"({budget.get('wall time per step', float('nan')):.0f} us per step)",
        fontsize=10,
    )
    ax_b.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.3))

    names = [f.name.replace("baseline: ", "") for f in absolute]
    ax_a.barh(
        range(len(absolute)),
        [f.value for f in absolute],
        color=[
            "tab:gray"
            if "baseline" in f.name or f.name.startswith("floor")
            else "tab:blue"
            if f.name.startswith("(a)")
            else "tab:green"
            for f in absolute
        ],
    )
    ax_a.set_yticks(range(len(absolute)), names, fontsize=8)
    ax_a.set_xscale("log")
    ax_a.axvline(CONTROL_RATE_HZ, color="k", linestyle="--", linewidth=1)
    ax_a.set_xlabel("control steps (round trips) per wall second; dashed: 10 kHz real time")
    ax_a.set_title("Absolute throughput (does not travel between machines)", fontsize=10)
    ax_a.invert_yaxis()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"  wrote {path}")
