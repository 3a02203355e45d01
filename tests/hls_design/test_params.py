"""Params-file loading and the single source of truth for the design inputs."""
from __future__ import annotations

from pathlib import Path

import pytest

from hls_design import (PARAMETER_NAMES, DesignError, ParameterFileError, default_params,
                        default_params_path, load_ros_params)
from hls_design.params import check_known, package_config_dir


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


def test_package_config_is_the_development_tree_without_ament_index():
    assert default_params_path() == package_config_dir() / "design_node.yaml"
    assert default_params_path().is_file()


def test_installed_share_directory_is_preferred(tmp_path, monkeypatch):
    prefix = tmp_path / "install"
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / "hls_design"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    config = prefix / "share" / "hls_design" / "config"
    config.mkdir(parents=True)
    (config / "design_node.yaml").write_text("design_node:\n  ros__parameters: {}\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert package_config_dir() == config
    # An index entry without the config file falls back to the sources.
    (config / "design_node.yaml").unlink()
    assert package_config_dir() == Path(__file__).resolve().parents[2] / "src" / "hls_design" / "config"


def test_config_file_declares_exactly_the_design_inputs():
    params = load_ros_params(default_params_path(), "design_node")
    assert sorted(params) == sorted(PARAMETER_NAMES)


def test_defaults_are_table1_and_the_decided_weights():
    params = default_params()
    assert params["plant.mass_kg"] == 0.49
    assert params["plant.viscous_friction_n_s_per_m"] == 5.0e3
    assert params["weight.preset"] == "case2"
    assert params["q_sqrt"] == [4000.0, 50.0]
    assert params["gamma_factor"] == 1.1
    assert params["sample_time"] == 1.0e-4
    # A fresh copy every time: callers may mutate it.
    params["q_sqrt"].append(1.0)
    assert default_params()["q_sqrt"] == [4000.0, 50.0]


def test_nested_and_dotted_keys_flatten_and_exponent_floats_parse(tmp_path):
    path = write(tmp_path, """
design_node:
  ros__parameters:
    plant:
      mass_kg: 0.5
    weight.preset: eq9
    sample_time: 1e-4
    q_sqrt: [4000, 50]
""")
    params = load_ros_params(path, "design_node")
    assert params == {"plant.mass_kg": 0.5, "weight.preset": "eq9", "sample_time": 1e-4,
                      "q_sqrt": [4000, 50]}
    assert isinstance(params["sample_time"], float)


def test_wildcard_section_applies_and_node_section_wins(tmp_path):
    path = write(tmp_path, """
/**:
  ros__parameters:
    gamma_factor: 1.3
    reduced_order: 3
/design_node:
  ros__parameters:
    gamma_factor: 1.2
other_node:
  ros__parameters:
    gamma_factor: 9.0
""")
    params = load_ros_params(path, "design_node")
    assert params == {"gamma_factor": 1.2, "reduced_order": 3}


def test_missing_key_names_file_and_key(tmp_path):
    path = write(tmp_path, "design_node:\n  ros__parameters:\n    gamma_factor: 1.2\n")
    params = load_ros_params(path, "design_node")
    with pytest.raises(ParameterFileError) as info:
        params["plant.mass_kg"]
    assert str(path) in str(info.value) and "plant.mass_kg" in str(info.value)
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("text, fragment", [
    ("design_node: [1, 2\n", "not valid YAML"),
    ("- a\n- b\n", "must be a mapping"),
    ("someone_else:\n  ros__parameters: {a: 1}\n", "no section for node 'design_node'"),
    ("design_node:\n  parameters: {a: 1}\n", "ros__parameters"),
    ("design_node:\n  ros__parameters:\n    q_sqrt: [[1, 2], [3, 4]]\n", "nested lists"),
    ("design_node:\n  ros__parameters:\n    gamma_factor:\n", "no value"),
])
def test_malformed_files_raise_naming_the_file(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(ParameterFileError) as info:
        load_ros_params(path, "design_node")
    assert fragment in str(info.value)
    assert str(path) in str(info.value)


def test_missing_file_is_a_parameter_file_error(tmp_path):
    with pytest.raises(ParameterFileError, match="cannot read"):
        load_ros_params(tmp_path / "absent.yaml", "design_node")


def test_unknown_names_are_rejected_with_a_suggestion():
    with pytest.raises(DesignError) as info:
        check_known({"plant.mas_kg": 1.0}, PARAMETER_NAMES)
    assert info.value.parameter == "plant.mas_kg"
    assert "plant.mass_kg" in str(info.value)
