"""Benchmark ``liveview``: what the live view delivers to a client, and what it costs the loop.

The ``case2``/``step`` lockstep graph as separate processes (no recorder, so that the loop
and the live view are all that run), in four variants:

1. without the live view: the loop's own rate, the baseline of the cost figures;
2. with the live view and no client connected;
3. with the live view and a connected client subscribed to every channel, default
   decimation (``max_rate_hz`` 100 Hz for the loop topics);
4. the same with decimation off (``max_rate_hz`` 0 for every topic).

Figures: the lockstep steps/s of 2-4 as a ratio to 1 (the cost of the live view); the
message rate the client receives on ``/ballscrew/controller_state`` with decimation on
(against the configured 100 Hz) and off (against the rate the controller publishes, one
message per step), and the fraction of the published messages the client received.
Each variant runs once per round, the rounds interleave the variants (a load change on the
machine hits all of them), and the fastest run of each is kept.
The client is the suite's test client (``tests/hls_tools/foxglove_client.py``), in a thread
of this process.
"""

from __future__ import annotations

import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

from . import Figure, figure_printer

CASE, SCENARIO = "case2", "step"
COMMAND = "python -m bench liveview"
TOPIC = "/ballscrew/controller_state"
LOOP_TOPICS = ("joint_states", "true_state", "current_command", "controller_state")
DEFAULT_RATE_HZ = 100.0


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class _ClientThread:
    """A Foxglove client that subscribes to every channel as it is advertised and counts
    arrivals, in a thread, until :meth:`stop`."""

    def __init__(self, url: str) -> None:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from tests.hls_tools.foxglove_client import FoxgloveClient

        self.client = FoxgloveClient(url)
        self.subscribed: set = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.error: Optional[BaseException] = None

    def start(self, timeout_s: float = 30.0) -> "_ClientThread":
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.client.connect()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self.client.pump(timeout_s=0.05)
                new = [t for t in self.client.channels if t not in self.subscribed]
                if new:
                    self.client.subscribe(*new)
                    self.subscribed.update(new)
        except BaseException as err:  # noqa: BLE001 - reported by the caller
            self.error = err

    def wait_subscribed(self, topics: List[str], timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not set(topics) <= self.subscribed:
            if time.monotonic() > deadline or self.error is not None:
                raise RuntimeError(
                    f"live view: subscribed to {sorted(self.subscribed)}, not {topics} ({self.error!r})"
                )
            time.sleep(0.05)
        time.sleep(0.3)  # the subscriptions reach the server

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)
        self.client.close()

    def arrivals(self, topic: str) -> List[float]:
        return [r.arrival_s for r in list(self.client.received.get(topic, []))]


def _graph(duration_s: float, view: bool, port: int, rate_hz: Optional[float]):
    from hls_bringup.graph import Scenario, graph_description

    from .graphrun import graph_without

    graph = graph_description(CASE, SCENARIO, view=view)
    graph.node("ballscrew_sim").run_parameters["stop_time_s"] = duration_s
    if view:
        bridge = graph.node("foxglove_bridge").run_parameters
        bridge.update({"port": port, "discovery_period_s": 0.1})
        if rate_hz is not None:
            bridge.update({f"max_rate_hz.{t}": rate_hz for t in LOOP_TOPICS})
    graph = Scenario(graph.case, graph.scenario, duration_s, graph.nodes, [], graph.namespaces)
    return graph_without(graph, ["recorder"])


def _run(
    work: Path, duration_s: float, view: bool, client: bool, rate_hz: Optional[float] = None
) -> Dict[str, float]:
    from .graphrun import run_lockstep_processes

    port = _free_port()
    graph = _graph(duration_s, view, port, rate_hz)
    watcher: Dict[str, _ClientThread] = {}

    def connect() -> None:
        if client:
            watcher["client"] = _ClientThread(f"ws://127.0.0.1:{port}").start()
            watcher["client"].wait_subscribed([f"/ballscrew/{t}" for t in LOOP_TOPICS])

    work.mkdir(parents=True)
    try:
        run = run_lockstep_processes(
            graph, work, env={"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"}, before_go=connect
        )
        result = {
            "steps_per_s": run.steps_per_s,
            "steps": float(run.steps),
            "wall_time_s": run.wall_time_s,
            "exit_codes_ok": float(all(c == 0 for c in run.exit_codes.values())),
        }
        if client:
            time.sleep(1.0)  # what is still on its way
            arrivals = watcher["client"].arrivals(TOPIC)
            during = [a for a in arrivals if run.t_go <= a <= run.t_done]
            result.update(
                received=float(len(arrivals)),
                received_during=float(len(during)),
                client_rate_hz=len(during) / max(run.wall_time_s, 1e-9),
            )
    finally:
        if "client" in watcher:
            watcher["client"].stop()
    return result


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run the benchmark and print its figures; ``quick``: 0.5 s of sim time per run."""
    import rclpy

    figures: List[Figure] = []
    add = figure_printer(figures)

    duration_s = 0.5 if quick else 2.0
    rounds = 2 if quick else 3
    print(
        f"liveview: {CASE}/{SCENARIO} lockstep, separate processes, no recorder, "
        f"{duration_s:g} s of sim time = {int(duration_s * 1e4)} steps per run; the four "
        f"variants interleaved, {rounds} rounds, the fastest run of each kept"
    )
    work = Path(tempfile.mkdtemp(prefix="hls_bench_liveview_"))
    variants = {
        "alone": dict(view=False, client=False),
        "idle": dict(view=True, client=False),
        "on": dict(view=True, client=True),
        "off": dict(view=True, client=True, rate_hz=0.0),
    }
    best: Dict[str, Dict[str, float]] = {}
    rclpy.init()
    try:
        for i in range(rounds):
            for name, options in variants.items():
                result = _run(work / f"{name}{i}", duration_s, **options)
                print(f"    round {i + 1}: {name:<5} {result['steps_per_s']:,.0f} steps/s", flush=True)
                if name not in best or result["steps_per_s"] > best[name]["steps_per_s"]:
                    best[name] = result
    finally:
        rclpy.shutdown()
    alone, idle, on, off = (best[name] for name in variants)
    base = alone["steps_per_s"]
    baseline = "lockstep without the live view (same run)"
    add(
        Figure(
            "liveview",
            "baseline: lockstep steps/s without the live view",
            base,
            "steps/s",
            command=COMMAND,
            extra=alone,
        )
    )
    for name, result in (
        ("lockstep, live view, no client", idle),
        ("lockstep, live view + client, decimation on (100 Hz)", on),
        ("lockstep, live view + client, decimation off", off),
    ):
        add(
            Figure(
                "liveview",
                name,
                result["steps_per_s"],
                "steps/s",
                baseline=baseline,
                ratio=result["steps_per_s"] / base,
                command=COMMAND,
                extra=result,
            )
        )
    add(
        Figure(
            "liveview",
            f"client rate {TOPIC}, decimation on",
            on["client_rate_hz"],
            "msg/s",
            baseline="max_rate_hz (100 Hz)",
            ratio=on["client_rate_hz"] / DEFAULT_RATE_HZ,
            command=COMMAND,
            extra=on,
        )
    )
    published_hz = off["steps_per_s"]  # one controller state per step
    add(
        Figure(
            "liveview",
            f"client rate {TOPIC}, decimation off",
            off["client_rate_hz"],
            "msg/s",
            baseline="published rate (same run)",
            ratio=off["client_rate_hz"] / published_hz,
            command=COMMAND,
            extra=off,
        )
    )
    add(
        Figure(
            "liveview",
            "  received / published, decimation off",
            off["received"] / off["steps"],
            "",
            command=COMMAND,
        )
    )
    add(
        Figure(
            "liveview",
            "  received / published, decimation on",
            on["received"] / on["steps"],
            "",
            command=COMMAND,
        )
    )
    return figures
