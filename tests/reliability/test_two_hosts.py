"""Simulator and controller on two "hosts": network namespaces made by the test.

Namespace A holds the simulator and the recorder, namespace B the controller, a fault
relay and the reference node. A veth pair joins them with addresses of a private /30 that
exists only inside the two namespaces; the host's own interfaces are never touched. DDS
runs over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: shared memory would bypass the
link) with subnet discovery plus static peers. Everything is torn down in the fixture.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest

from .graph import (
    PERIOD_S,
    assert_safe_commands,
    bag_messages,
    controller_params,
    design_json,
    sim_params,
    write_params,
)

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90), pytest.mark.serial]

BIN = Path(sys.executable).parent
RELAY = Path(__file__).with_name("relay_node.py")
RESUME = Path(__file__).with_name("resume_when_matched.py")
SUBNET = "10.213.{}.{}"


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=10)


class TwoHosts:
    """Two namespaces, a veth pair, and processes started inside them (stopped by pid)."""

    def __init__(self, tmp_path: Path) -> None:
        tag = os.getpid() % 10000
        self.ns = {"A": f"hlsA{tag}", "B": f"hlsB{tag}"}
        self.veth = {"A": f"hvA{tag}", "B": f"hvB{tag}"}
        third = 1 + os.getpid() % 250
        self.address = {"A": SUBNET.format(third, 1), "B": SUBNET.format(third, 2)}
        self.tmp_path = tmp_path
        self.procs: List[subprocess.Popen] = []

    def create(self) -> None:
        for side in "AB":
            result = _run("ip", "netns", "add", self.ns[side])
            if result.returncode != 0:
                pytest.skip(f"the kernel refuses network namespaces: {result.stderr.strip()}")
        steps = [
            (
                "ip",
                "link",
                "add",
                self.veth["A"],
                "netns",
                self.ns["A"],
                "type",
                "veth",
                "peer",
                "name",
                self.veth["B"],
                "netns",
                self.ns["B"],
            )
        ]
        for side in "AB":
            ns, dev = self.ns[side], self.veth[side]
            steps += [
                ("ip", "-n", ns, "link", "set", "lo", "up"),
                ("ip", "-n", ns, "addr", "add", f"{self.address[side]}/30", "dev", dev),
                ("ip", "-n", ns, "link", "set", dev, "up", "multicast", "on"),
                ("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev),
            ]
        for step in steps:
            result = _run(*step)
            assert result.returncode == 0, f"{' '.join(step)}: {result.stderr}"

    def destroy(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)
        for side in "AB":
            _run("ip", "netns", "del", self.ns[side])  # removes the veth pair with it

    def env(self, side: str) -> Dict[str, str]:
        other = "B" if side == "A" else "A"
        return {
            **os.environ,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "ROS_STATIC_PEERS": self.address[other],
            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
        }

    def start(self, side: str, argv: List[str], log_name: str) -> subprocess.Popen:
        log = open(self.tmp_path / f"{log_name}.log", "wb")
        proc = subprocess.Popen(
            ["ip", "netns", "exec", self.ns[side], *argv],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env(side),
            start_new_session=True,
        )
        self.procs.append(proc)
        return proc

    def node(
        self, side: str, executable: str, node_name: str, flat: dict, *extra: str, log_name: str = ""
    ) -> subprocess.Popen:
        params = write_params(self.tmp_path / f"{log_name or node_name}.yaml", node_name, flat)
        return self.start(
            side,
            [str(BIN / executable), "--ros-args", "--params-file", str(params), *extra],
            log_name or node_name,
        )

    @staticmethod
    def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        if proc.poll() is None:
            os.killpg(proc.pid, sig)  # the session of `ip netns exec` and its child
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def link_bytes(self, side: str) -> int:
        out = _run("ip", "-n", self.ns[side], "-s", "-j", "link", "show", self.veth[side]).stdout
        stats = json.loads(out)[0]["stats64"]
        return int(stats["rx"]["bytes"]) + int(stats["tx"]["bytes"])


@pytest.fixture
def two_hosts(tmp_path):
    hosts = TwoHosts(tmp_path)
    try:
        hosts.create()
        yield hosts
    finally:
        hosts.destroy()


def _statuses(bag: Path, prefix: str) -> list:
    return [s for _, m in bag_messages(bag, "/diagnostics") for s in m.status if s.name.startswith(prefix)]


def _values(status) -> Dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _run_graph(hosts: TwoHosts, relay_args: List[str], run_s: float):
    tmp = hosts.tmp_path
    design = tmp / "design.json"
    design.write_text(design_json())
    bag = tmp / "bag"
    recorder = hosts.node("A", "recorder", "recorder", {"bag_path": str(bag), "discovery_period_s": 0.1})
    relay = hosts.start(
        "B",
        [
            sys.executable,
            str(RELAY),
            "--input",
            "/ballscrew/joint_states",
            "--output",
            "/ballscrew/joint_states_relayed",
            "--counts",
            str(tmp / "relay.json"),
            *relay_args,
        ],
        "relay",
    )
    hosts.node(
        "B",
        "controller_node",
        "hls_controller",
        controller_params(design, diagnostics_period_s=0.25),
        "-r",
        "/ballscrew/joint_states:=/ballscrew/joint_states_relayed",
    )
    hosts.node(
        "B",
        "reference_node",
        "reference_node",
        {"profile": "step", "amplitude_m": 1.0e-4, "start_time_s": 0.0, "publish_period_s": 0.05},
    )
    hosts.node("A", "sim_node", "ballscrew_sim", sim_params(stop_time_s=run_s, start_paused=True))
    resume = hosts.start("A", [sys.executable, str(RESUME), "40"], "resume")
    assert resume.wait(60) == 0, "the graph was not discovered across the link"
    time.sleep(0.5)
    sim_log = tmp / "ballscrew_sim.log"
    deadline = time.monotonic() + 3 * run_s + 10.0  # a loaded machine steps slower than real time
    while time.monotonic() < deadline and "finished after" not in sim_log.read_text(errors="replace"):
        time.sleep(0.2)
    assert "finished after" in sim_log.read_text(errors="replace"), "the simulator did not finish"
    time.sleep(1.0)  # the last diagnostics and the recorder's queue
    for proc in list(hosts.procs)[::-1]:
        if proc is not recorder:
            hosts.stop(proc)
    assert hosts.stop(recorder) == 0
    counts = json.loads((tmp / "relay.json").read_text())
    assert relay.returncode == 0
    return bag, counts


def test_delay_jitter_loss_and_blackout_across_two_namespaces(two_hosts):
    """1-3 ms of delay and jitter and 3 % loss on the measurement path, then a 0.5 s
    blackout: the loop stays stable, the losses are counted (relay, simulator), the
    controller's watchdog commands 0 A during the blackout and the loop resumes."""
    run_s = 5.0
    before = two_hosts.link_bytes("A")
    bag, relay = _run_graph(
        two_hosts,
        [
            "--delay-ms",
            "1.0",
            "--jitter-ms",
            "2.0",
            "--drop",
            "0.03",
            "--blackout-at-s",
            "3.0",
            "--blackout-s",
            "0.5",
        ],
        run_s,
    )
    assert two_hosts.link_bytes("A") - before > 1_000_000, "DDS did not run over the veth link"
    joint = bag_messages(bag, "/ballscrew/joint_states")
    steps = len(joint)
    # On a loaded machine the real-time simulator runs slower than the wall clock; the
    # check is that the bag has every step the simulator took, not the step rate.
    stamps = np.array(
        [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / PERIOD_S) for _, m in joint]
    )
    assert steps >= 0.5 * run_s / PERIOD_S and np.all(np.diff(stamps) == 1), (
        f"{steps} measurements recorded, gaps: {np.count_nonzero(np.diff(stamps) != 1)}"
    )
    # Under load the simulator steps slower than 1/PERIOD_S, so fewer fall in the blackout.
    assert relay["dropped_random"] > 0 and relay["dropped_blackout"] >= 0.05 / PERIOD_S

    commands = [m.current_a for _, m in bag_messages(bag, "/ballscrew/current_command")]
    assert_safe_commands(commands)
    watchdog = [s for s in _statuses(bag, "/ballscrew/hls_controller") if "watchdog" in s.message]
    assert watchdog and watchdog[0].level == watchdog[0].ERROR, "no watchdog error"
    assert 0.0 in commands

    sim_last = _statuses(bag, "/ballscrew/ballscrew_sim")[-1]
    values = _values(sim_last)
    missed = int(values["missed_deadlines"])
    late = int(values["late_commands"])
    lost = relay["dropped_random"] + relay["dropped_blackout"]
    assert missed < 0.8 * steps, f"the loop did not run: {missed} of {steps} periods without a command"
    assert missed >= 0.8 * lost, f"simulator counted {missed} missed periods for {lost} lost"

    truth = bag_messages(bag, "/ballscrew/true_state")
    stamp = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in truth])
    position = np.array([m.position_m for _, m in truth])
    final = position[stamp > stamp[-1] - 0.5]
    target = 0.05 + 1.0e-4
    assert np.all(np.isfinite(position)) and np.all((position >= 0.0) & (position <= 0.1))
    excursion = np.max(np.abs(position - 0.05))
    print(
        f"two hosts: {steps} steps, relay {relay}, simulator missed {missed} late {late}; "
        f"max excursion {excursion * 1e3:.3f} mm, final error {abs(position[-1] - target) * 1e6:.1f} um"
    )
    # The simulator's command timeout (0 A after 50 ms without a command) and the newest-only
    # loop QoS keep the table near its 0.1 mm step through the faults.
    assert excursion < 1e-3, "the table ran away during the faults"
    assert np.max(np.abs(final - target)) < 0.1e-3, "the loop did not recover after the blackout"


@pytest.mark.skipif(
    shutil.which("iptables") is None,
    reason="iptables is not installed (Debian package 'iptables'; the kernel has no tc netem)",
)
def test_random_packet_loss_inside_a_namespace(two_hosts):
    """5 % of the UDP packets into the controller's namespace dropped by iptables: the loop
    skips what is lost (best-effort loop subscriptions) instead of answering a burst of
    late repairs, stays stable near its set point, and the bag still has every step."""
    result = _run(
        "ip",
        "netns",
        "exec",
        two_hosts.ns["B"],
        "iptables",
        "-A",
        "INPUT",
        "-p",
        "udp",
        "-m",
        "statistic",
        "--mode",
        "random",
        "--probability",
        "0.05",
        "-j",
        "DROP",
    )
    assert result.returncode == 0, result.stderr
    run_s = 4.0
    bag, _relay = _run_graph(two_hosts, [], run_s)
    counters = _run(
        "ip", "netns", "exec", two_hosts.ns["B"], "iptables", "-L", "INPUT", "-v", "-n", "-x"
    ).stdout
    dropped_packets = int(counters.splitlines()[2].split()[0])
    assert dropped_packets > 0
    commands = [m.current_a for _, m in bag_messages(bag, "/ballscrew/current_command")]
    assert_safe_commands(commands)
    truth = bag_messages(bag, "/ballscrew/true_state")
    stamps = np.array(
        [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / PERIOD_S) for _, m in truth]
    )
    position = np.array([m.position_m for _, m in truth])
    assert np.all(np.diff(stamps) == 1), "the bag (recorded beside the simulator) misses steps"
    values = _values(_statuses(bag, "/ballscrew/ballscrew_sim")[-1])
    print(
        f"iptables dropped {dropped_packets} packets; {len(commands)} commands for {len(truth)} steps; simulator missed "
        f"{values['missed_deadlines']} late {values['late_commands']}; max excursion "
        f"{np.max(np.abs(position - 0.05)) * 1e6:.1f} um"
    )
    assert np.all(np.isfinite(position)) and np.max(np.abs(position - 0.05)) < 1e-3
    # The loop ran: the controller answered most periods, in time or late. How many come in
    # time depends on the host's DDS round trips, which differ by 2x between the test
    # machines; a controller cut off by the loss would leave nearly every period without one.
    missed = int(values["missed_deadlines"])
    assert len(commands) >= 0.5 * len(truth) and missed < 0.9 * len(truth), (
        f"the loop did not run: {len(commands)} commands for {len(truth)} steps, {missed} "
        "periods without a command in time"
    )
