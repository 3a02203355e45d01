"""The simulator node over DDS: lockstep counts, identity with the offline kernel,
services, parameter validation, timeouts, bad commands, real-time mode."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

STOP_STEPS = 400
KP_A_PER_M, KI_PER_S, STEP_M = 4700.0, 400.0, 1e-4


def pi_law(params):
    """The test's own controller: PI on the encoder position after a 0.1 mm step."""
    state = {"integral": 0.0}
    reference = params.initial_position_m + STEP_M

    def command(position_m: float) -> float:
        error = reference - position_m
        state["integral"] += error * params.control_period_s
        return KP_A_PER_M * (error + KI_PER_S * state["integral"])

    return command


def spin_until(executor, predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()


class Probe:
    """Test-side node: records the simulator's topics, answers measurements with a law.

    It takes the controller's name (``/ballscrew/hls_controller``): the simulator applies
    commands from the claimed controller only."""

    def __init__(self, context, law=None, name="hls_controller", namespace="/ballscrew"):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from hls_interfaces.msg import CurrentCommand, PlantState
        from sensor_msgs.msg import JointState

        from hls_common.qos import DATA_QOS

        self.node = Node(name, namespace=namespace, context=context)
        self.law = law
        self.measurements, self.truths, self.clocks, self.diagnostics = [], [], [], []
        self.command = CurrentCommand()
        self.publisher = self.node.create_publisher(CurrentCommand, "/ballscrew/current_command", DATA_QOS)
        self.node.create_subscription(JointState, "/ballscrew/joint_states", self._on_measurement, DATA_QOS)
        self.node.create_subscription(PlantState, "/ballscrew/true_state", self.truths.append, DATA_QOS)
        self.node.create_subscription(Clock, "/clock", self.clocks.append, DATA_QOS)
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", lambda m: self.diagnostics.extend(m.status), 100
        )

    def _on_measurement(self, message) -> None:
        self.measurements.append(message)
        if self.law is not None:
            self.command.header.stamp = message.header.stamp  # the measurement it answers
            self.command.current_a = float(self.law(message.position[0]))
            self.publisher.publish(self.command)

    def has_status(self, message: str) -> bool:
        return any(s.message == message for s in self.diagnostics)

    def last_values(self) -> dict:
        return {kv.key: kv.value for kv in self.diagnostics[-1].values}

    def holds_the_claim(self) -> bool:
        """Whether the simulator's last /diagnostics names this node as the claim's holder.

        Matching on the data topic comes before the simulator sees the node's name on the
        graph; a command that arrives in between is refused (0 A), so a test that compares
        bit for bit waits for this first."""
        if not self.diagnostics or not self.diagnostics[-1].values:
            return False
        holder = self.last_values().get("command_claim", "")
        return holder.startswith(self.node.get_fully_qualified_name())

    def call(self, executor, service_type, name, request, timeout_s=10.0):
        client = self.node.create_client(service_type, name)
        assert spin_until(executor, client.service_is_ready, timeout_s), f"{name} not available"
        future = client.call_async(request)
        assert spin_until(executor, future.done, timeout_s), f"{name} did not answer"
        return future.result()


def stamp_ns(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def test_lockstep_process_exact_counts_and_identity_with_offline(node_processes, rclpy_context, params):
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import SetBool

    from ballscrew_sim.plant import BallscrewPlant

    stop_time = STOP_STEPS * params.control_period_s
    sim = node_processes.start(
        "sim_node",
        [
            "--ros-args",
            "-p",
            "start_paused:=true",
            "-p",
            "lockstep_republish:=false",
            "-p",
            f"stop_time_s:={stop_time!r}",
        ],
    )
    probe = Probe(rclpy_context, pi_law(params))
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe.node)
    assert spin_until(executor, lambda: probe.publisher.get_subscription_count() > 0, 20.0), (
        node_processes.log_text(sim)
    )
    assert spin_until(executor, probe.holds_the_claim, 20.0), node_processes.log_text(sim)
    response = probe.call(executor, SetBool, "/ballscrew/ballscrew_sim/pause", SetBool.Request(data=False))
    assert response.success and response.message == "running"
    assert spin_until(executor, lambda: probe.has_status("finished"), 60.0), node_processes.log_text(sim)
    spin_until(executor, lambda: False, 0.3)  # anything still in flight would show up

    # Exactly one /clock, joint_states and true_state per step, stamped t_k = k Ts.
    assert len(probe.measurements) == len(probe.truths) == len(probe.clocks) == STOP_STEPS
    period_ns = round(params.control_period_s * 1e9)
    assert [stamp_ns(m) for m in probe.measurements] == [k * period_ns for k in range(STOP_STEPS)]
    assert [stamp_ns(m) for m in probe.truths] == [k * period_ns for k in range(STOP_STEPS)]
    assert [c.clock.sec * 10**9 + c.clock.nanosec for c in probe.clocks] == [
        k * period_ns for k in range(STOP_STEPS)
    ]
    assert all(m.name == ["ballscrew"] for m in probe.measurements[:3])
    values = probe.last_values()
    assert values["step_count"] == str(STOP_STEPS) and values["finished"] == "true"

    # The same law on the stepwise plant reproduces the ROS run bit for bit.
    plant, law = BallscrewPlant(params), pi_law(params)
    for k in range(STOP_STEPS):
        position, velocity = plant.measure()
        assert probe.measurements[k].position[0] == position
        assert probe.measurements[k].velocity[0] == velocity
        assert probe.truths[k].position_m == plant.position_m
        assert probe.truths[k].friction_force_n == plant.friction_n
        assert probe.truths[k].motor_force_n == plant.motor_force_n
        assert probe.truths[k].stuck == plant.stuck
        assert probe.measurements[k].effort[0] == plant.motor_force_n
        plant.advance(law(position))
    assert max(m.position[0] for m in probe.measurements) > params.initial_position_m + STEP_M  # it moved

    # SIGINT ends the node promptly and cleanly.
    started = time.monotonic()
    assert node_processes.stop(sim, signal.SIGINT, timeout=10.0) == 0
    assert time.monotonic() - started < 5.0


def test_invalid_parameter_at_start_exits_nonzero_naming_it(node_processes):
    sim = node_processes.start("sim_node", ["--ros-args", "-p", "friction.static_n:=50.0"])
    assert sim.wait(60) != 0
    log = node_processes.log_text(sim)
    assert "friction.static_n" in log and "Coulomb" in log


@pytest.fixture
def composed(rclpy_context):
    """Simulator node and probe in this process, one executor (composition)."""
    from ballscrew_sim.sim_node import SimNode
    from hls_common.executors import make_executor

    created = []

    def build(overrides: dict, law=None):
        from rclpy.parameter import Parameter

        sim = SimNode(
            context=rclpy_context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]
        )
        probe = Probe(rclpy_context, law)
        executor = make_executor("events", context=rclpy_context)
        executor.add_node(sim)
        executor.add_node(probe.node)
        created.append((executor, sim, probe))
        assert spin_until(executor, lambda: probe.publisher.get_subscription_count() > 0, 10.0)
        return sim, probe, executor

    yield build
    for executor, sim, probe in created:
        executor.remove_node(sim)
        executor.remove_node(probe.node)
        sim.destroy_node()
        probe.node.destroy_node()


def test_parameter_changes_are_validated_through_the_service(composed, params):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    sim, probe, executor = composed({"start_paused": True})

    def set_double(name, value):
        request = SetParameters.Request(
            parameters=[
                ParameterMsg(
                    name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
                )
            ]
        )
        return probe.call(
            executor, SetParameters, "/ballscrew/ballscrew_sim/set_parameters", request
        ).results[0]

    result = set_double("friction.static_n", 50.0)
    assert not result.successful and "friction.static_n" in result.reason
    assert sim.core.plant.params.static_friction_n == params.static_friction_n
    assert sim.get_parameter("friction.static_n").value == params.static_friction_n
    result = set_double("plant.mass_kg", -1.0)
    assert not result.successful and "plant.mass_kg" in result.reason
    result = set_double("control_period_s", 2e-4)
    assert not result.successful  # read-only after start
    result = set_double("friction.static_n", 120.0)
    assert result.successful
    assert sim.core.plant.params.static_friction_n == 120.0
    assert sim.core.plant.param_array[3] == 120.0


def test_bad_command_is_held_and_reported(composed, params):
    commands = iter([0.3, 0.3, math.nan, 0.3] + [0.0] * 100)
    sim, probe, executor = composed(
        {"stop_time_s": 10 * params.control_period_s}, law=lambda _: next(commands)
    )
    sim.reset()  # the measurement at construction went out before the probe matched
    assert spin_until(executor, lambda: probe.has_status("finished"), 10.0)
    assert sim.core.plant.step == 10 and sim.core.rejected_commands == 1
    errors = [s for s in probe.diagnostics if s.level == b"\x02"]
    assert errors and {kv.key: kv.value for kv in errors[0].values}["rejected_commands"] == "1"


def test_timeout_republishes_the_pending_measurement(composed):
    sim, probe, executor = composed({"lockstep_timeout_s": 0.2})
    assert spin_until(executor, lambda: len(probe.measurements) >= 2, 5.0)
    assert {stamp_ns(m) for m in probe.measurements} == {0}  # the same measurement again
    assert len(probe.clocks) <= 1 and sim.core.plant.step == 0
    assert spin_until(executor, lambda: any(s.message == "lockstep timeout" for s in probe.diagnostics), 3.0)
    warn = next(s for s in probe.diagnostics if s.message == "lockstep timeout")
    assert warn.level == b"\x01" and int({kv.key: kv.value for kv in warn.values}["timeouts"]) >= 1


def test_a_first_measurement_held_back_says_what_it_waits_for(rclpy_context, capfd):
    """A reader of the measurement and no controller: the first measurement is held back,
    and the log names the command topic with no publisher matched."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from ballscrew_sim.sim_node import _HELD_MEASUREMENT_REPORT_S, SimNode
    from hls_common.executors import make_executor
    from hls_common.qos import DATA_QOS

    sim = SimNode(context=rclpy_context)
    reader = Node("measurement_reader", namespace="/ballscrew", context=rclpy_context)
    measurements = []
    reader.create_subscription(JointState, "/ballscrew/joint_states", measurements.append, DATA_QOS)
    executor = make_executor("events", context=rclpy_context)
    executor.add_node(sim)
    executor.add_node(reader)
    log = []

    def said() -> bool:
        log.append(capfd.readouterr().err)
        return "first measurement held back for" in "".join(log)

    try:
        assert spin_until(executor, said, _HELD_MEASUREMENT_REPORT_S + 8.0), "".join(log)
    finally:
        executor.remove_node(sim)
        executor.remove_node(reader)
        sim.destroy_node()
        reader.destroy_node()
    assert "waiting for: /ballscrew/current_command: 0 of 1 publishers matched" in "".join(log)
    assert measurements == [] and sim.core.plant.step == 0


def test_reset_and_pause_services(composed, params):
    from std_srvs.srv import SetBool, Trigger

    sim, probe, executor = composed({}, law=lambda _: 0.4)
    sim.reset()
    assert spin_until(executor, lambda: sim.core.plant.step > 50, 10.0)
    paused = probe.call(executor, SetBool, "/ballscrew/ballscrew_sim/pause", SetBool.Request(data=True))
    assert paused.success and paused.message == "paused"
    step = sim.core.plant.step
    spin_until(executor, lambda: False, 0.2)
    assert sim.core.plant.step <= step + 1  # at most the command already in flight
    reply = probe.call(executor, Trigger, "/ballscrew/ballscrew_sim/reset", Trigger.Request())
    assert reply.success and "paused" in reply.message
    assert sim.core.plant.step == 0 and sim.core.plant.position_m == params.initial_position_m
    count = len(probe.measurements)
    probe.call(executor, SetBool, "/ballscrew/ballscrew_sim/pause", SetBool.Request(data=False))
    assert spin_until(executor, lambda: sim.core.plant.step > 20, 10.0)
    assert stamp_ns(probe.measurements[count]) == 0  # the run restarted at t = 0


def test_realtime_mode_holds_the_last_command_and_counts_misses(composed):
    sim, probe, executor = composed(
        {"mode": "realtime", "control_period_s": 2e-3, "substeps": 21, "diagnostics_period_s": 0.2}
    )
    assert spin_until(executor, lambda: sim.core.plant.step >= 50, 10.0)
    assert sim.core.missed_deadlines >= 40  # nobody answers
    assert spin_until(
        executor, lambda: any(s.message == "late or missing commands" for s in probe.diagnostics), 3.0
    )
    # Stamps advance by one period per step.
    stamps = np.array([stamp_ns(m) for m in probe.measurements[-10:]])
    assert np.all(np.diff(stamps) == 2_000_000)


def test_declared_defaults_come_from_the_params_file(rclpy_context, tmp_path):
    from ballscrew_sim.params import load_sim_params
    from ballscrew_sim.sim_node import SimNode

    sim = SimNode(context=rclpy_context)
    try:
        flat = load_sim_params()
        assert {name: sim.get_parameter(name).value for name in flat} == flat
    finally:
        sim.destroy_node()
    custom = tmp_path / "sim_node.yaml"
    custom.write_text(
        (
            "ballscrew_sim:\n  ros__parameters:\n    start_paused: true\n"
            "    friction: {static_n: 150.0, coulomb_n: 90.0, stribeck_velocity_m_s: 2.0e-3}\n"
        )
    )
    sim = SimNode(params_file=custom, context=rclpy_context)
    try:
        assert sim.core.plant.params.static_friction_n == 150.0
        assert sim.core.plant.params.mass_kg == 0.49  # not in the file: the package default
        assert sim.core.paused
    finally:
        sim.destroy_node()


def test_bad_override_raises_naming_the_parameter(rclpy_context):
    from rclpy.parameter import Parameter

    from ballscrew_sim.errors import PlantParameterError
    from ballscrew_sim.sim_node import SimNode

    with pytest.raises(PlantParameterError) as info:
        SimNode(context=rclpy_context, parameter_overrides=[Parameter("substeps", value=0)])
    assert info.value.parameter == "substeps"
    with pytest.raises(PlantParameterError, match="^plant.mass_kg: must be a double, got .heavy."):
        SimNode(context=rclpy_context, parameter_overrides=[Parameter("plant.mass_kg", value="heavy")])


def test_help_answers_without_starting_ros():
    import subprocess

    from tests.ros_harness import executable

    result = subprocess.run([executable("sim_node"), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "usage: sim_node" in result.stdout
    assert "sim_node.yaml" in result.stdout
    result = subprocess.run(
        [executable("sim_node"), "--no-such-option"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2 and "unrecognized arguments" in result.stderr
