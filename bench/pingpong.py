"""The lockstep benchmark's floors: an rclpy ``Float64`` ping-pong, between processes and within one.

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
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

__all__ = ["Floor", "two_process_floor", "one_process_floor", "PING_TOPIC", "PONG_TOPIC"]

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
        return {"floor_processes": self.processes, "floor_executor": self.executor,
                "floor_publication": self.publication, "floor_round_trips": self.round_trips,
                "floor_rounds_steps_per_s": self.rounds_steps_per_s}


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


def _run_rounds(pinger: _Pinger, spin_once, n: int, rounds: int, alive=lambda: None,
                connect_timeout_s: float = 30.0, run_timeout_s: float = 120.0) -> List[float]:
    """Wait for the answering side, warm up, then time ``rounds`` runs of ``n`` round trips."""
    deadline = time.monotonic() + connect_timeout_s
    # Connected: a warm-up ping answered (discovery of both topics in both directions).
    while True:
        alive()
        pinger.start(1)
        wait_until = time.monotonic() + 0.5
        while not pinger.done and time.monotonic() < wait_until:
            spin_once(0.05)
        if pinger.done:
            break
        if time.monotonic() > deadline:
            raise RuntimeError("ping-pong floor: no answer from the pong side")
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
                raise RuntimeError(f"ping-pong floor: {pinger.received + 1} of {count} round trips "
                                   f"after {run_timeout_s:g} s")
        elapsed = time.perf_counter() - start
        if i > 0:
            rates.append(count / elapsed)
    return rates


def _environment(executor: str, publication: str) -> Dict[str, str]:
    return {EXECUTOR_ENV: executor, PUBLICATION_ENV: publication}


def two_process_floor(n: int, rounds: int = 3, executor: str = "events",
                      publication: str = "SYNCHRONOUS", log_dir: Optional[Path] = None,
                      timeout_s: float = 300.0) -> Floor:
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
    import json
    import subprocess
    import tempfile

    from . import Processes, python_command

    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="hls_bench_pingpong_"))
    env = dict(os.environ)
    env.update(_environment(executor, publication))
    with Processes(log_dir) as procs:
        procs.start("pong", python_command("bench.pingpong", "pong"),
                    _environment(executor, publication))
        ping = subprocess.Popen(python_command("bench.pingpong", "ping", str(n), str(rounds)),
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True, text=True)
        try:
            out, _ = ping.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            ping.kill()
            out, _ = ping.communicate(timeout=10)
            raise RuntimeError(f"ping-pong floor: the ping side did not finish in {timeout_s:g} s:"
                               f"\n{out[-2000:]}")
        procs.check_alive()
    lines = [line for line in out.splitlines() if line.startswith("{")]
    if ping.returncode != 0 or not lines:
        raise RuntimeError(f"ping-pong floor: ping exited with {ping.returncode}:\n{out[-2000:]}")
    rates = json.loads(lines[-1])["rounds_steps_per_s"]
    return Floor(2, executor, publication, max(rates), rates, n)


def _ping_main(n: int, rounds: int) -> int:
    """Child process: time the ping side against a pong process; print one JSON line."""
    import json

    import rclpy

    from hls_common.executors import make_executor

    rclpy.init()
    node = rclpy.create_node("bench_ping")
    spinner = make_executor(os.environ.get(EXECUTOR_ENV, "events"))
    spinner.add_node(node)
    try:
        pinger = _Pinger(node)
        rates = _run_rounds(pinger, lambda t: spinner.spin_once(timeout_sec=t), n, rounds)
    finally:
        spinner.remove_node(node)
        node.destroy_node()
        spinner.shutdown()
        rclpy.shutdown()
    print(json.dumps({"rounds_steps_per_s": rates}), flush=True)
    return 0


def one_process_floor(n: int, rounds: int = 3, executor: str = "events",
                      publication: str = "SYNCHRONOUS") -> Floor:
    """Ping-pong round trips per second with both sides on one executor in this process.

    A context of its own (as ``hls_bringup.composed.ComposedGraph`` has), created after
    ``RMW_FASTRTPS_PUBLICATION_MODE`` is set to ``publication`` (restored afterwards).
    Parameters and result as :func:`two_process_floor`.
    """
    import rclpy
    from rclpy.context import Context

    from hls_common.executors import make_executor

    saved = os.environ.get(PUBLICATION_ENV)
    os.environ[PUBLICATION_ENV] = publication
    context = Context()
    try:
        rclpy.init(context=context)
        ping_node = rclpy.create_node("bench_ping", context=context)
        pong_node = rclpy.create_node("bench_pong", context=context)
        spinner = make_executor(executor, context)
        spinner.add_node(ping_node)
        spinner.add_node(pong_node)
        try:
            pinger = _Pinger(ping_node)
            _add_ponger(pong_node)
            rates = _run_rounds(pinger, lambda t: spinner.spin_once(timeout_sec=t), n, rounds)
        finally:
            for node in (ping_node, pong_node):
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
    return Floor(1, executor, publication, max(rates), rates, n)


def _pong_main() -> int:
    """Child process: answer pings until SIGINT/SIGTERM (spin_once loop, never spin())."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from hls_common.executors import make_executor

    rclpy.init()
    node = rclpy.create_node("bench_pong")
    _add_ponger(node)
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


def fraction(value: float, floor: Optional[Floor]) -> float:
    """``value / floor.steps_per_s`` (NaN without a floor)."""
    if floor is None or not floor.steps_per_s > 0:
        return math.nan
    return value / floor.steps_per_s


if __name__ == "__main__":
    if sys.argv[1:] == ["pong"]:
        sys.exit(_pong_main())
    if sys.argv[1:2] == ["ping"]:
        sys.exit(_ping_main(int(sys.argv[2]), int(sys.argv[3])))
    # ``python -m bench.pingpong [N]``: both floors with the graph's default settings.
    from . import isolate_ros, machine_load

    isolate_ros()
    os.environ.setdefault(PUBLICATION_ENV, "SYNCHRONOUS")
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    two = two_process_floor(count)
    one = one_process_floor(count)
    print(f"2 processes: {two.steps_per_s:,.0f} round trips/s {two.rounds_steps_per_s}")
    print(f"1 process:   {one.steps_per_s:,.0f} round trips/s {one.rounds_steps_per_s}")
    print(machine_load())
