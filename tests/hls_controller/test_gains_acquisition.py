"""The gains-acquisition rules of the controller node, without ROS (hls_controller.gains_acquisition)."""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional

import numpy as np
import pytest

from hls_controller.controller_config import CONTROLLER_NODE_NAME, ControllerNodeConfig, default_params
from hls_controller.gains import ControllerGains
from hls_controller.gains_acquisition import (
    ApplyGains,
    GainsAcquisition,
    Log,
    PublishDiagnostics,
    SendRequest,
)
from hls_controller.gains_sources import DESIGN_GAINS_REQUEST, PID_REQUEST
from hls_design import design_from_params

from .helpers import gains as case2_gains


def _config(**overrides: Any) -> ControllerNodeConfig:
    return ControllerNodeConfig.from_params({**default_params(CONTROLLER_NODE_NAME), **overrides})


def _served(
    revision: int, gains: ControllerGains, names=DESIGN_GAINS_REQUEST, extra: Optional[Dict[str, Any]] = None
) -> List[Any]:
    """The values the design node answers ``names`` with (plain Python, as the node converts)."""
    values = {
        "design_revision": revision,
        "controller.a": gains.a.ravel().tolist(),
        "controller.b": gains.b.ravel().tolist(),
        "controller.c": gains.c.ravel().tolist(),
        "controller.d": gains.d.ravel().tolist(),
        "controller.n_states": gains.n_states,
        "controller.n_inputs": gains.n_inputs,
        "controller.n_outputs": 1,
        "controller.sample_time": gains.sample_time_s,
        **(extra or {}),
    }
    return [values.get(name) for name in names]


def _kinds(actions) -> List[str]:
    return [type(a).__name__ for a in actions]


def _only(actions, kind):
    found = [a for a in actions if isinstance(a, kind)]
    assert len(found) == 1, actions
    return found[0]


@pytest.fixture
def gains() -> ControllerGains:
    return case2_gains()


def test_following_the_design_node_sends_one_request_and_applies_the_answer(gains):
    machine = GainsAcquisition(_config())
    assert machine.follows_design_node and machine.service_name == "/design_node/get_parameters"
    actions = machine.start(_config(), {}, None, service_ready=True, now_s=0.0)
    request = _only(actions, SendRequest)
    assert request.names == DESIGN_GAINS_REQUEST and machine.request_pending
    # Only one request at a time: a parameter event meanwhile asks for nothing more.
    assert (
        machine.on_parameter_event("/design_node", ["design_revision"], None, service_ready=True, now_s=0.1)
        == []
    )
    applied = _only(machine.on_response(request.request_id, _served(3, gains), None, None), ApplyGains)
    assert applied.gains.revision == 3 and applied.gains.source == "design_node"
    np.testing.assert_array_equal(applied.gains.a, gains.a)
    assert not machine.request_pending
    after = machine.after_apply(applied.gains, None, applied.gains, while_running=True)
    assert _kinds(after) == ["Log", "PublishDiagnostics"]
    assert "design revision 3" in after[0].text and "bumpless switch" in after[0].text
    assert machine.problem is None


def test_waiting_for_the_service_is_said_once_at_info_level_and_retried():
    machine = GainsAcquisition(_config())
    actions = machine.start(_config(), {}, None, service_ready=False, now_s=0.0)
    assert actions == [Log("info", "waiting for /design_node (parameter service not available)")]
    # The same problem is not logged again; the retry timer asks once the service is there.
    assert machine.on_timer(0.5, None, service_ready=False, design_node_present=lambda: True) == []
    retry = machine.on_timer(1.0, None, service_ready=True, design_node_present=lambda: True)
    assert _kinds(retry) == ["SendRequest"]


def test_a_stale_answer_is_ignored_and_a_lost_request_is_sent_again(gains):
    machine = GainsAcquisition(_config())
    first = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    # Still within the timeout: nothing to do.
    assert machine.on_timer(4.0, None, service_ready=True, design_node_present=lambda: True) == []
    # Past it: the request is given up, and the next retry sends a new one.
    assert machine.on_timer(5.5, None, service_ready=True, design_node_present=lambda: True) == []
    second = _only(
        machine.on_timer(6.0, None, service_ready=True, design_node_present=lambda: True), SendRequest
    )
    assert second.request_id != first.request_id
    assert machine.on_response(first.request_id, _served(1, gains), None, None) == []
    assert _kinds(machine.on_response(second.request_id, _served(1, gains), None, None)) == ["ApplyGains"]


def test_a_source_change_supersedes_the_outstanding_request(gains, tmp_path):
    machine = GainsAcquisition(_config())
    request = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    path = tmp_path / "design.json"
    path.write_text(design_from_params({"weight.preset": "case1"}).to_json())
    json_config = _config(gains_source="design_json", design_json_path=str(path))
    applied = _only(machine.start(json_config, {}, None, service_ready=True, now_s=0.1), ApplyGains)
    assert applied.gains.source == "design_json" and machine.service_name is None
    assert machine.on_response(request.request_id, _served(1, gains), None, None) == []


def test_failures_keep_the_gains_in_force_and_say_so(gains):
    machine = GainsAcquisition(_config())
    request = _only(machine.start(_config(), {}, gains, service_ready=True, now_s=0.0), SendRequest)
    failed = machine.on_response(request.request_id, None, RuntimeError("timeout"), gains)
    assert failed == [
        Log("warning", "GetParameters on /design_node failed: timeout; keeping the gains in force")
    ]
    # A failed call is asked again at the next retry, and a short answer is reported too.
    again = _only(
        machine.on_timer(1.0, gains, service_ready=True, design_node_present=lambda: True), SendRequest
    )
    short = machine.on_response(again.request_id, [3, None], None, gains)
    assert short[0].level == "warning" and "returned 2 of 9 values" in short[0].text
    assert machine.problem.startswith("/design_node returned 2 of 9 values")


def test_a_design_not_served_yet_is_waited_for_quietly(gains):
    machine = GainsAcquisition(_config())
    request = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    actions = machine.on_response(request.request_id, [None] * len(DESIGN_GAINS_REQUEST), None, None)
    assert actions == [Log("info", "design_revision is not set: the design node serves no design yet")]
    assert _kinds(machine.on_timer(1.0, None, service_ready=True, design_node_present=lambda: True)) == [
        "SendRequest"
    ]


def test_an_inconsistent_set_is_refused_as_a_whole_and_asked_again(gains):
    machine = GainsAcquisition(_config())
    request = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    broken = _served(2, gains, extra={"controller.n_outputs": 3})
    actions = machine.on_response(request.request_id, broken, None, None)
    assert actions == [
        Log("info", "design revision 2: controller.n_outputs must be 1 (motor current), got 3")
    ]
    assert _kinds(machine.on_timer(1.0, None, service_ready=True, design_node_present=lambda: True)) == [
        "SendRequest"
    ]


def test_a_design_the_pid_rule_cannot_meet_is_not_asked_for_until_it_changes():
    config = _config(gains_source="pid")
    machine = GainsAcquisition(config)
    request = _only(machine.start(config, {}, None, service_ready=True, now_s=0.0), SendRequest)
    served = {
        "design_revision": 1,
        "analysis.crossover_rad_s": 2.0e4,
        "controller.sample_time": 1e-4,
        "controller.n_inputs": 2,
        "plant.mass_kg": 0.49,
        "plant.viscous_friction_n_s_per_m": 5.0e3,
        "plant.torque_constant_n_m_per_a": 0.34,
        "plant.screw_constant_m_per_rad": 6.37e-4,
    }
    actions = machine.on_response(request.request_id, [served[n] for n in PID_REQUEST], None, None)
    assert actions[0].level == "warning" and "pid.phase_margin_deg = 65 is not reachable" in actions[0].text
    assert actions[0].text.endswith("commanding 0 A until gains arrive")
    assert machine.on_timer(1.0, None, service_ready=True, design_node_present=lambda: True) == []
    event = machine.on_parameter_event(
        "/design_node", ["design_revision"], None, service_ready=True, now_s=2.0
    )
    assert _kinds(event) == ["SendRequest"]


def test_the_same_revision_again_changes_nothing(gains):
    machine = GainsAcquisition(_config())
    current = gains.with_revision(4, "design_node")
    request = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    applied = _only(machine.on_response(request.request_id, _served(4, gains), None, None), ApplyGains)
    machine.after_apply(applied.gains, None, current)
    again = _only(
        machine.on_parameter_event(
            "/design_node", ["design_revision"], current, service_ready=True, now_s=1.0
        ),
        SendRequest,
    )
    assert machine.on_response(again.request_id, _served(4, gains), None, current) == []


def test_a_refused_switch_keeps_the_gains_in_force(gains):
    machine = GainsAcquisition(_config())
    actions = machine.after_apply(gains, "anti_windup: placement failed", gains)
    assert actions == [
        Log("warning", "gains refused: anti_windup: placement failed; keeping the gains in force")
    ]
    assert machine.problem == "gains refused: anti_windup: placement failed"


def test_parameter_events_of_other_nodes_or_parameters_are_ignored(gains):
    machine = GainsAcquisition(_config())
    machine.start(_config(), {}, gains, service_ready=False, now_s=0.0)
    for node, names in [("/other_node", ["design_revision"]), ("/design_node", ["gamma_factor"])]:
        assert machine.on_parameter_event(node, names, gains, service_ready=True, now_s=1.0) == []


def test_the_design_node_gone_and_back(gains):
    machine = GainsAcquisition(_config())
    current = gains.with_revision(2, "design_node")
    request = _only(machine.start(_config(), {}, None, service_ready=True, now_s=0.0), SendRequest)
    machine.on_response(request.request_id, _served(2, gains), None, None)
    machine.after_apply(current, None, current)
    present = {"value": False}
    gone = machine.on_timer(1.0, current, service_ready=False, design_node_present=lambda: present["value"])
    assert gone == [
        Log("warning", "design node /design_node is gone; keeping the gains of design revision 2"),
        PublishDiagnostics(),
    ]
    assert machine.design_node_gone is not None
    # Said once, not on every retry.
    assert (
        machine.on_timer(2.0, current, service_ready=False, design_node_present=lambda: present["value"])
        == []
    )
    present["value"] = True
    back = machine.on_timer(3.0, current, service_ready=True, design_node_present=lambda: present["value"])
    assert _kinds(back) == ["Log", "SendRequest"] and "is back" in back[0].text
    assert machine.design_node_gone is None


def test_the_design_node_is_not_looked_for_without_gains_or_while_a_request_is_out(gains):
    machine = GainsAcquisition(_config())
    calls = []
    machine.start(_config(), {}, None, service_ready=True, now_s=0.0)
    machine.on_timer(1.0, None, service_ready=True, design_node_present=lambda: calls.append(1))
    assert calls == []


def test_pid_following_the_design_asks_for_the_plant_and_tunes_a_pid(gains):
    config = _config(gains_source="pid")
    machine = GainsAcquisition(config)
    request = _only(machine.start(config, {}, None, service_ready=True, now_s=0.0), SendRequest)
    assert request.names == PID_REQUEST
    design = design_from_params({})
    served = {
        "design_revision": 1,
        "analysis.crossover_rad_s": design.continuous_margins.crossover_rad_s,
        "controller.sample_time": 1e-4,
        "controller.n_inputs": 2,
        "plant.mass_kg": 0.49,
        "plant.viscous_friction_n_s_per_m": 5.0e3,
        "plant.torque_constant_n_m_per_a": 0.34,
        "plant.screw_constant_m_per_rad": 6.37e-4,
    }
    actions = machine.on_response(request.request_id, [served[n] for n in PID_REQUEST], None, None)
    assert _kinds(actions) == ["Log", "ApplyGains"] and actions[0].text.startswith("PID baseline: Kp")
    assert actions[1].gains.source == "pid" and actions[1].gains.revision == 1


def test_standalone_sources_apply_at_once(gains, tmp_path):
    params = {
        "controller.a": gains.a.ravel().tolist(),
        "controller.b": gains.b.ravel().tolist(),
        "controller.c": gains.c.ravel().tolist(),
        "controller.d": gains.d.ravel().tolist(),
        "controller.n_states": gains.n_states,
        "controller.n_inputs": gains.n_inputs,
        "controller.n_outputs": 1,
        "controller.sample_time": gains.sample_time_s,
    }
    config = _config(gains_source="parameters")
    machine = GainsAcquisition(config)
    applied = _only(machine.start(config, params, None, service_ready=False, now_s=0.0), ApplyGains)
    assert applied.gains.source == "parameters" and not machine.follows_design_node
    incomplete = machine.start(config, {**params, "controller.d": None}, None, service_ready=False, now_s=0.0)
    assert incomplete[0].level == "warning" and "controller.d not set" in incomplete[0].text
    pid = _config(gains_source="pid", **{"pid.crossover_rad_s": 2000.0})
    actions = GainsAcquisition(pid).start(pid, {}, None, service_ready=False, now_s=0.0)
    assert _kinds(actions) == ["Log", "ApplyGains"] and actions[1].gains.source == "pid"
    bad_json = tmp_path / "bad.json"
    bad_json.write_text(json.dumps({"controller_discrete": {}}))
    json_config = _config(gains_source="design_json", design_json_path=str(bad_json))
    refused = GainsAcquisition(json_config).start(json_config, {}, None, service_ready=False, now_s=0.0)
    assert refused[0].level == "warning" and "design_json_path" in refused[0].text
