"""design_node as a process: parameters over the ROS services, /hls/design, refusals."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from hls_design import OUTPUT_PARAMETER_NAMES, design_from_params

pytestmark = pytest.mark.ros

SERVICE_TIMEOUT_S = 30.0


class Probe:
    """A client node in the test process: parameter services, /hls/design, events."""

    def __init__(self, context):
        import rclpy
        from rcl_interfaces.msg import ParameterEvent
        from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import (
            DurabilityPolicy,
            HistoryPolicy,
            QoSProfile,
            ReliabilityPolicy,
            qos_profile_parameter_events,
        )
        from hls_interfaces.msg import DesignRecord

        self.node = rclpy.create_node("design_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.get_client = self.node.create_client(GetParameters, "/ballscrew/design_node/get_parameters")
        self.set_client = self.node.create_client(SetParameters, "/ballscrew/design_node/set_parameters")
        self.atomic_client = self.node.create_client(
            SetParametersAtomically, "/ballscrew/design_node/set_parameters_atomically"
        )
        self.designs = []
        self.events = []
        self.node.create_subscription(
            ParameterEvent,
            "/parameter_events",
            lambda m: self.events.append(m) if m.node == "/ballscrew/design_node" else None,
            qos_profile_parameter_events,
        )
        self._design_qos = QoSProfile(
            depth=1,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self._record = DesignRecord

    def subscribe_design(self):
        self.node.create_subscription(
            self._record, "/ballscrew/design_record", self.designs.append, self._design_qos
        )

    def wait_for_services(self):
        for client in (self.get_client, self.set_client, self.atomic_client):
            assert client.wait_for_service(timeout_sec=SERVICE_TIMEOUT_S), client.srv_name

    def call(self, client, request, timeout=15.0):
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f"no answer from {client.srv_name}"
        return future.result()

    def spin_until(self, predicate, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def get(self, names):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        response = self.call(self.get_client, GetParameters.Request(names=list(names)))
        values = [parameter_value_to_python(v) for v in response.values]
        return {
            name: (list(v) if hasattr(v, "__len__") and not isinstance(v, str) else v)
            for name, v in zip(names, values)
        }

    def set(self, values):
        """One SetParameters call (the service applies each parameter on its own)."""
        from rcl_interfaces.srv import SetParameters

        request = SetParameters.Request(parameters=[_parameter(k, v) for k, v in values.items()])
        return self.call(self.set_client, request).results

    def set_atomically(self, values):
        from rcl_interfaces.srv import SetParametersAtomically

        request = SetParametersAtomically.Request(parameters=[_parameter(k, v) for k, v in values.items()])
        return self.call(self.atomic_client, request).result

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def _parameter(name, value):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value).to_parameter_msg()


@pytest.fixture
def probe(rclpy_context):
    client = Probe(rclpy_context)
    try:
        yield client
    finally:
        client.close()


def test_design_node_serves_redesigns_and_refuses(node_processes, probe):
    proc = node_processes.start("design_node")
    probe.wait_for_services()
    probe.subscribe_design()  # after start-up: transient local must still deliver

    first = probe.get(OUTPUT_PARAMETER_NAMES)
    assert first["design_revision"] == 1
    n, p, m = first["controller.n_states"], first["controller.n_inputs"], first["controller.n_outputs"]
    assert (n, p, m) == (4, 2, 1)
    assert len(first["controller.a"]) == n * n and len(first["controller.b"]) == n * p
    assert len(first["controller.c"]) == m * n and len(first["controller.d"]) == m * p
    reference = design_from_params({})
    assert first["analysis.gamma_min"] == pytest.approx(reference.gamma_min, rel=1e-12)
    np.testing.assert_allclose(
        np.reshape(first["controller.a"], (n, n)), reference.controller_discrete.A, rtol=1e-12, atol=0
    )
    assert first["analysis.discrete_closed_loop_stable"] is True
    assert json.loads(first["design_json"])["design_revision"] == 1

    assert probe.spin_until(lambda: probe.designs), "no /ballscrew/design_record message"
    record = probe.designs[-1]
    assert record.schema_version == record.SCHEMA_VERSION == 1 and record.revision == 1
    np.testing.assert_array_equal(record.controller.a, first["controller.a"])
    assert record.controller.n_states == first["controller.n_states"]
    assert record.gamma == first["analysis.gamma"] and record.weight_preset == "case2"
    inputs = {p.name for p in record.parameters}
    assert {"weight.preset", "q_sqrt", "plant.mass_kg"} <= inputs

    # Change a weight: a new revision with new gains, all outputs in one parameter event.
    probe.events.clear()
    (result,) = probe.set({"weight.preset": "eq9"})
    assert result.successful, result.reason
    second = probe.get(OUTPUT_PARAMETER_NAMES + ("weight.preset",))
    assert second["design_revision"] == 2 and second["weight.preset"] == "eq9"
    eq9 = design_from_params({"weight.preset": "eq9"})
    assert second["analysis.crossover_rad_s"] == pytest.approx(
        eq9.continuous_margins.crossover_rad_s, rel=1e-9
    )
    assert not np.allclose(second["controller.a"], first["controller.a"])
    assert probe.spin_until(lambda: probe.designs and probe.designs[-1].revision == 2)
    assert probe.spin_until(
        lambda: any(any(c.name == "design_revision" for c in e.changed_parameters) for e in probe.events)
    )
    revision_event = next(
        e for e in probe.events if any(c.name == "design_revision" for c in e.changed_parameters)
    )
    assert {c.name for c in revision_event.changed_parameters} == set(OUTPUT_PARAMETER_NAMES)

    # An invalid change is refused with the reason, and revision 2 stays in force.
    (refused,) = probe.set({"sample_time": 1e-3})
    assert not refused.successful
    assert refused.reason.startswith("sample_time:") and "UNSTABLE" in refused.reason
    # Below its descriptor's range: rclpy refuses it, naming the parameter and the range.
    (refused,) = probe.set({"gamma_factor": 0.9})
    assert not refused.successful and "gamma_factor out of range Min: 1.0" in refused.reason
    kept = probe.get(OUTPUT_PARAMETER_NAMES + ("sample_time", "gamma_factor"))
    assert kept["design_revision"] == 2
    assert kept["sample_time"] == 1e-4 and kept["gamma_factor"] == 1.1
    assert kept["controller.a"] == second["controller.a"]

    # Coupled inputs go together through set_parameters_atomically.
    outcome = probe.set_atomically(
        {"weight.preset": "custom", "weight.numerator": [8.0, 10.0], "weight.denominator": [0.01, 1.0, 0.0]}
    )
    assert outcome.successful, outcome.reason
    third = probe.get(("design_revision", "analysis.gamma_min"))
    custom = design_from_params({"weight.preset": "custom", "weight.numerator": [8.0, 10.0]})
    assert third["design_revision"] == 3
    assert third["analysis.gamma_min"] == pytest.approx(custom.gamma_min, rel=1e-12)
    assert proc.poll() is None, node_processes.log_text(proc)


def test_outputs_cannot_be_overwritten_by_a_client(node_processes, probe, tmp_path):
    params = tmp_path / "design.yaml"
    params.write_text("/**/design_node:\n  ros__parameters:\n    weight:\n      preset: case1\n")
    proc = node_processes.start("design_node", ["--ros-args", "--params-file", str(params)])
    probe.wait_for_services()
    before = probe.get(OUTPUT_PARAMETER_NAMES + ("weight.preset",))
    assert before["weight.preset"] == "case1"  # the params file reached the node
    assert before["controller.n_states"] == 3  # case1: W (1) + C∞ reduced to 2

    for name, value in (
        ("controller.a", [0.0] * 9),
        ("design_revision", 99),
        ("analysis.gamma", 1.0),
        ("design_json", "{}"),
    ):
        (result,) = probe.set({name: value})
        assert not result.successful
        assert result.reason.startswith(f"{name}:") and "read-only output" in result.reason
    # Mixed with a valid input change, the whole atomic set is refused.
    outcome = probe.set_atomically({"weight.preset": "eq9", "controller.b": [0.0] * 6})
    assert not outcome.successful and "controller.b" in outcome.reason
    after = probe.get(OUTPUT_PARAMETER_NAMES + ("weight.preset",))
    assert after == before
    # Nor can a design input be undeclared (a NOT_SET value would delete it): it is typed.
    (result,) = probe.set({"gamma_factor": None})
    assert not result.successful
    assert probe.get(("gamma_factor",))["gamma_factor"] == 1.1
    assert proc.poll() is None, node_processes.log_text(proc)


def test_invalid_start_up_parameters_exit_with_the_reason(node_processes, tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("/**/design_node:\n  ros__parameters:\n    sample_time: 1.0e-3\n")
    proc = node_processes.start("design_node", ["--ros-args", "--params-file", str(params)])
    assert proc.wait(timeout=60) == 1
    log = node_processes.log_text(proc)
    assert "sample_time" in log and "UNSTABLE" in log
