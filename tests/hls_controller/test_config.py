"""Parameter files, validation of node parameters, and the no-rclpy rule for the core."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hls_controller import controller_state as cs
from hls_controller.controller_config import (
    CONTROLLER_NODE_NAME,
    REFERENCE_NODE_NAME,
    ControllerNodeConfig,
    ReferenceNodeConfig,
    default_params,
    default_params_path,
)
from hls_controller.gains import gains_from_params
from hls_common.errors import ParameterError, ParameterFileError
from hls_controller.errors import ControllerConfigError, ControllerError
from hls_controller.gains_sources import GainsUnavailable, gains_from_design_json, gains_from_design_values

from .helpers import design

CORE_MODULES = [
    "kernel",
    "gains",
    "anti_windup",
    "discrete_controller",
    "runtime",
    "controller_state",
    "references",
    "trajectory",
    "pid",
    "feedforward",
    "gains_sources",
    "gains_acquisition",
    "controller_config",
    "controller_record",
    "validation",
    "errors",
]


@pytest.mark.slow
def test_core_modules_do_not_import_rclpy():
    code = (
        "import sys\n"
        + "".join(f"import hls_controller.{m}\n" for m in CORE_MODULES)
        + "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        + "print(','.join(bad))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""


def test_package_files_give_valid_defaults():
    assert default_params_path(CONTROLLER_NODE_NAME).name == "controller_node.yaml"
    assert default_params_path(CONTROLLER_NODE_NAME).is_file()
    config = ControllerNodeConfig.from_params(default_params(CONTROLLER_NODE_NAME))
    assert config.gains_source == "design_node"
    assert config.options.current_limit_a == 2.0
    assert config.options.anti_windup == "observer"
    assert not config.options.feedforward.enabled
    reference = ReferenceNodeConfig.from_params(default_params(REFERENCE_NODE_NAME))
    assert reference.profile.initial_position_m == 0.05


@pytest.mark.parametrize(
    "name, value",
    [
        ("gains_source", "matlab"),
        ("current_limit_a", -2.0),
        ("current_limit_a", "2"),
        ("anti_windup", "clamp"),
        ("travel_min_m", 0.2),
        ("watchdog_timeout_s", -1.0),
        ("feedforward.coulomb_n", 120.0),
        ("pid.phase_margin_deg", 95.0),
        ("bumpless", 1),
        ("executor", "multi"),
        ("diagnostics_period_s", 0.0),
        ("realtime_priority", 120),
        ("realtime_priority", "50"),
        ("loop_qos", "best_effort"),
    ],
)
def test_invalid_controller_parameters_are_named(name, value):
    flat = default_params(CONTROLLER_NODE_NAME)
    flat[name] = value
    with pytest.raises(ControllerConfigError, match=name.split(".")[-1]):
        ControllerNodeConfig.from_params(flat)


def test_integral_numbers_are_accepted_for_floats():
    flat = default_params(CONTROLLER_NODE_NAME)
    flat["current_limit_a"] = 1
    assert ControllerNodeConfig.from_params(flat).options.current_limit_a == 1.0


def test_malformed_file_names_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("hls_controller: {ros__parameters: [1, 2\n")
    with pytest.raises(ParameterFileError, match="bad.yaml"):
        default_params(CONTROLLER_NODE_NAME, bad)
    other = tmp_path / "other.yaml"
    other.write_text("someone_else: {ros__parameters: {a: 1}}\n")
    with pytest.raises(ParameterFileError, match="hls_controller"):
        default_params(CONTROLLER_NODE_NAME, other)
    typo = tmp_path / "typo.yaml"
    typo.write_text("hls_controller: {ros__parameters: {current_limit: 1.0}}\n")
    with pytest.raises(ParameterError, match="did you mean 'current_limit_a'"):
        default_params(CONTROLLER_NODE_NAME, typo)


def test_reference_outside_the_travel_is_refused():
    flat = default_params(REFERENCE_NODE_NAME)
    flat.update(profile="step", amplitude_m=0.06)
    with pytest.raises(ControllerError, match="outside the travel"):
        ReferenceNodeConfig.from_params(flat)


def _served(result, revision=5):
    served = result.served_parameters()
    return {"design_revision": revision, **{k: served[k] for k in served if k.startswith("controller.")}}


def test_served_design_parameters_rebuild_the_discrete_controller():
    result = design("case2")
    gains = gains_from_design_values(_served(result))
    disc = result.to_dict()["controller_discrete"]
    assert gains.revision == 5
    assert gains.a.tolist() == disc["a"] and gains.c.tolist() == disc["c"]


def test_incomplete_or_inconsistent_served_sets_are_refused_whole():
    values = _served(design("case2"))
    with pytest.raises(GainsUnavailable, match="design_revision"):
        gains_from_design_values({**values, "design_revision": None})
    with pytest.raises(GainsUnavailable, match="controller.c"):
        gains_from_design_values({**values, "controller.c": None})
    with pytest.raises(GainsUnavailable, match="controller.a"):
        gains_from_design_values({**values, "controller.n_states": 3})


def test_design_json_file(tmp_path):
    path = tmp_path / "design.json"
    path.write_text(json.dumps({**design("case1").to_dict(), "design_revision": 2}))
    gains = gains_from_design_json(str(path))
    assert gains.revision == 2 and gains.source == "design_json"
    path.write_text("{not json")
    with pytest.raises(GainsUnavailable, match="design_json_path"):
        gains_from_design_json(str(path))
    with pytest.raises(GainsUnavailable, match="cannot read"):
        gains_from_design_json(str(tmp_path / "missing.json"))


def test_standalone_parameter_gains_need_the_whole_set():
    with pytest.raises(ControllerConfigError, match="controller.a"):
        gains_from_params({})


def test_controller_state_fields():
    assert cs.LABEL.split("|") == list(cs.FIELDS)
    assert cs.field_indices(cs.LABEL)["command_a"] == cs.COMMAND_A
    assert cs.FIELDS[:3] == ("stamp_s", "reference_m", "reference_velocity_m_s")
    with pytest.raises(ValueError):
        cs.field_indices("a||b")
