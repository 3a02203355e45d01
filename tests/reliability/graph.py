"""The real node graph as processes, for the fault tests: params files, a probe node.

Every process is started through the harness fixture ``node_processes`` (stopped by pid at
teardown). The probe lives in the test process and sees what a user would see: commands,
measurements, controller rows and diagnostics, with receipt times on the monotonic clock.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import yaml

#: Real-time period of the fault tests [s]. 2 ms rather than 1 ms: five Python processes
#: share two CPU cores with other jobs, and the soak script covers 1 kHz.
PERIOD_S = 2.0e-3
#: Sub-steps so that h = Ts/substeps <= M/Fv = 98 us (ballscrew_sim README).
SUBSTEPS = 21
#: Design weights valid at PERIOD_S: crossover about 160 rad/s < 0.2 x Nyquist (314 rad/s).
DESIGN_SET = {"sample_time": PERIOD_S, "q_sqrt": [300.0, 4.0]}
#: A second design for the mid-motion change (crossover about 280 rad/s).
DESIGN_SET_B = {"sample_time": PERIOD_S, "q_sqrt": [500.0, 6.25]}
CURRENT_LIMIT_A = 2.0
WATCHDOG_TIMEOUT_S = 0.05
#: SCHED_FIFO priorities of the loop and the recorder, as the real-time configuration
#: recommends (config/realtime_1khz.yaml), for tests that bound how many measurements the
#: controller may skip: without them, on the 2-core machine here, it skipped 1-2 % (loop_qos
#: latest answers only the newest), which is scheduling, not the behaviour under test. Not
#: the default of every test: two FIFO processes then starve the design node and the probe.
LOOP_PRIORITY = 50
RECORDER_PRIORITY = 40


@lru_cache(maxsize=None)
def design_json(
    q_sqrt: Tuple[float, ...] = tuple(DESIGN_SET["q_sqrt"]), sample_time: float = PERIOD_S
) -> str:
    """The hls_design result for ``q_sqrt`` at ``sample_time``, as the JSON ``hls design
    --json`` writes (computed, not stored)."""
    from hls_design import design_from_params

    return design_from_params({"sample_time": sample_time, "q_sqrt": list(q_sqrt)}).to_json()


def write_params(path: Path, node_name: str, flat: Mapping[str, Any]) -> Path:
    """A ROS params file ``{node_name: {ros__parameters: nested(flat)}}``."""
    tree: Dict[str, Any] = {}
    for name, value in flat.items():
        parts = name.split(".")
        branch = tree
        for part in parts[:-1]:
            branch = branch.setdefault(part, {})
        branch[parts[-1]] = value
    # A bare name is the root namespace for ROS; the nodes run in /ballscrew: any namespace.
    section = node_name if node_name.startswith("/") or node_name == "recorder" else f"/**/{node_name}"
    path.write_text(yaml.safe_dump({section: {"ros__parameters": tree}}))
    return path


# The nodes run their default executor (events). rclpy's single-threaded executor costs
# about 0.8 ms of Python per wake-up on a slow host of this kind: at 2 ms the simulator and
# the controller, both SCHED_FIFO, then took both cores (the simulator alone 90 % CPU
# against 20 % with events), the recorder and the probe starved, and the fault tests failed.
def sim_params(**overrides: Any) -> Dict[str, Any]:
    return {
        "mode": "realtime",
        "control_period_s": PERIOD_S,
        "substeps": SUBSTEPS,
        "diagnostics_period_s": 0.2,
        "executor": "events",
        **overrides,
    }


def controller_params(design_file: Optional[Path], **overrides: Any) -> Dict[str, Any]:
    base: Dict[str, Any] = {
        "watchdog_timeout_s": WATCHDOG_TIMEOUT_S,
        "diagnostics_period_s": 0.2,
        "executor": "events",
        "current_limit_a": CURRENT_LIMIT_A,
        "control_period_s": PERIOD_S,
    }
    if design_file is not None:
        base.update(gains_source="design_json", design_json_path=str(design_file))
    base.update(overrides)
    return base


def start_node(
    node_processes,
    tmp_path: Path,
    executable: str,
    node_name: str,
    flat: Mapping[str, Any],
    extra_args: Tuple[str, ...] = (),
    log_name: Optional[str] = None,
    prefix: Tuple[str, ...] = (),
    env: Optional[dict] = None,
):
    """Start ``executable`` with a params file written from ``flat``."""
    params = write_params(tmp_path / f"{log_name or node_name}.yaml", node_name, flat)
    args = ["--ros-args", "--params-file", str(params), *extra_args]
    return node_processes.start(executable, args, log_name=log_name or node_name, env=env)


def start_recorder(node_processes, tmp_path: Path, bag: Path, **overrides: Any):
    return start_node(
        node_processes,
        tmp_path,
        "recorder",
        "recorder",
        {"bag_path": str(bag), "discovery_period_s": 0.1, **overrides},
    )


@dataclass
class Probe:
    """Subscriber node in the test process; lists of ``(receipt_monotonic_s, value)``."""

    node: Any
    executor: Any
    commands: List[Tuple[float, float]] = field(default_factory=list)
    #: Header stamp [s] of each command: the measurement it answers.
    command_stamps: List[float] = field(default_factory=list)
    measurements: List[Tuple[float, float, float, float]] = field(default_factory=list)
    rows: List[Tuple[float, Dict[str, float]]] = field(default_factory=list)
    statuses: List[Tuple[float, Any]] = field(default_factory=list)

    @classmethod
    def create(cls, context, name: str = "reliability_probe") -> "Probe":
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from hls_interfaces.msg import ControllerState, CurrentCommand
        from std_msgs.msg import Float64

        from hls_common.qos import DATA_QOS

        node = __import__("rclpy").create_node(name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        probe = cls(node=node, executor=executor)
        now = time.monotonic
        node.create_subscription(CurrentCommand, "/ballscrew/current_command", probe._on_command, DATA_QOS)
        node.create_subscription(JointState, "/ballscrew/joint_states", probe._on_measurement, DATA_QOS)
        node.create_subscription(ControllerState, "/ballscrew/controller_state", probe._on_row, DATA_QOS)
        node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: probe.statuses.extend((now(), s) for s in m.status),
            100,
        )
        probe.reference_pub = node.create_publisher(Float64, "/ballscrew/reference", DATA_QOS)
        return probe

    def _on_command(self, m) -> None:
        self.commands.append((time.monotonic(), m.current_a))
        self.command_stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

    def _on_measurement(self, m) -> None:
        def first(values):
            return values[0] if len(values) else math.nan

        self.measurements.append(
            (
                time.monotonic(),
                m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                first(m.position),
                first(m.velocity),
            )
        )

    def _on_row(self, msg) -> None:
        from hls_controller.controller_state import FIELDS, state_row

        self.rows.append((time.monotonic(), dict(zip(FIELDS, state_row(msg)))))

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return bool(predicate())

    def spin_until_quiet(self, *received: List[Any], quiet_s: float = 0.3, timeout: float = 10.0) -> bool:
        """Spin until none of the ``received`` lists has grown for ``quiet_s``: after a
        publisher has died, everything it sent has then been taken (a probe scheduled late on
        a loaded machine can hold a second of messages in its readers' queues, and takes them
        with receipt times after the death)."""
        deadline = time.monotonic() + timeout
        sizes = [len(r) for r in received]
        quiet_since = time.monotonic()
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
            now_sizes = [len(r) for r in received]
            if now_sizes != sizes:
                sizes, quiet_since = now_sizes, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return True
        return False

    def publish_reference(self, value_m: float, timeout: float = 10.0) -> None:
        """Publish a position reference once the controller's subscription is matched (a
        reference sent before that is lost: the topic is volatile), and again every 0.2 s
        until the controller's state shows it, when its state is coming in: on a loaded host
        this writer can see the reader matched before the reader has matched it, and the
        first sample is then dropped. A set point sent twice is the same set point; a
        reference the controller refuses is left to the test's own assertions."""
        from std_msgs.msg import Float64

        matched = self.spin_until(lambda: self.reference_pub.get_subscription_count() > 0, timeout)
        assert matched, f"no subscriber matched the reference within {timeout} s"
        message = Float64(data=float(value_m))
        self.reference_pub.publish(message)
        if not self.rows:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            sent = time.monotonic()
            if self.spin_until(
                lambda: any(
                    stamp >= sent and row["reference_m"] == message.data for stamp, row in self.rows[-50:]
                ),
                0.2,
            ):
                return
            self.reference_pub.publish(message)

    def latest_status(self, prefix: str, since: float = -math.inf):
        """Latest diagnostic status whose name starts with ``prefix`` (received after ``since``)."""
        for stamp, status in reversed(self.statuses):
            if stamp >= since and status.name.startswith(prefix):
                return status
        return None

    def wait_subscribers(self, expected: Mapping[str, int], timeout: float = 20.0) -> None:
        """Wait until each topic has at least ``expected[topic]`` subscribers."""
        topics = list(expected)
        ok = self.spin_until(
            lambda: all(self.node.count_subscribers(t) >= expected[t] for t in topics), timeout
        )
        counts = {t: self.node.count_subscribers(t) for t in topics}
        assert ok, f"subscribers not matched within {timeout} s: {counts}"

    def resume_simulator(self, timeout: float = 10.0) -> None:
        """``/ballscrew_sim/pause`` (std_srvs/SetBool) with false: start a paused run."""
        from std_srvs.srv import SetBool

        client = self.node.create_client(SetBool, "/ballscrew/ballscrew_sim/pause")
        assert self.spin_until(client.service_is_ready, timeout), "no /ballscrew_sim/pause service"
        future = client.call_async(SetBool.Request(data=False))
        assert self.spin_until(future.done, timeout) and future.result().success
        self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def status_values(status) -> Dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def bag_messages(bag: Path, topic: str) -> List[Tuple[int, Any]]:
    """``(bag_timestamp_ns, message)`` of one topic, deserialised with the definitions in the
    bag (Jazzy types and the hls_interfaces messages alike)."""
    from rosbags.highlevel import AnyReader

    from hls_tools.bag import jazzy_typestore

    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [
            (timestamp, reader.deserialize(raw, connection.msgtype))
            for connection, timestamp, raw in reader.messages(connections=connections)
        ]


def assert_safe_commands(values) -> None:
    """Every command finite and within the current limit."""
    bad = [v for v in values if not (math.isfinite(v) and abs(v) <= CURRENT_LIMIT_A)]
    assert not bad, f"unsafe commands: {bad[:5]} ({len(bad)} in all)"


def dump(obj: Any) -> str:
    return json.dumps(obj, indent=1, default=str)


def set_remote_parameters(probe: Probe, node_name: str, values: Mapping[str, Any], timeout: float = 15.0):
    """``/<node_name>/set_parameters_atomically``; returns the SetParametersResult."""
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    client = probe.node.create_client(
        SetParametersAtomically, f"/ballscrew/{node_name}/set_parameters_atomically"
    )
    assert probe.spin_until(client.service_is_ready, timeout), (
        f"/ballscrew/{node_name} has no parameter service"
    )
    request = SetParametersAtomically.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
    )
    future = client.call_async(request)
    assert probe.spin_until(future.done, timeout), f"set_parameters on /{node_name} timed out"
    probe.node.destroy_client(client)
    return future.result().result


def rows_after(probe: Probe, since: float) -> List[Dict[str, float]]:
    return [row for stamp, row in probe.rows if stamp > since]


def status_of(probe: Probe, prefix: str, predicate, timeout: float):
    """Wait for a status named ``prefix...`` that satisfies ``predicate``; return it."""
    found: List[Any] = []

    def check() -> bool:
        status = probe.latest_status(prefix)
        if status is not None and predicate(status):
            found.append(status)
            return True
        return False

    assert probe.spin_until(check, timeout), (
        f"no {prefix} status as expected within {timeout} s; last: {probe.latest_status(prefix)}"
    )
    return found[-1]
