"""Params-file loading and the single source of truth for the design inputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from hls_design import PARAMETER_NAMES, DesignError, default_params, default_params_path, load_ros_params
from hls_design.params import check_known

REPO = Path(__file__).resolve().parents[2]


def test_the_defaults_file_is_the_package_config():
    assert default_params_path().samefile(REPO / "src" / "hls_design" / "config" / "design_node.yaml")


def test_config_file_declares_exactly_the_design_inputs():
    """The file and the axis file declare the design inputs between them, each one once."""
    from hls_common.axis import NODE_PARAMETERS

    params = load_ros_params(default_params_path(), "design_node")
    from_axis = set(NODE_PARAMETERS["design_node"])
    assert not from_axis & set(params)
    assert sorted([*params, *from_axis]) == sorted(PARAMETER_NAMES)
    assert sorted(default_params()) == sorted(PARAMETER_NAMES)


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


def test_unknown_names_are_rejected_with_a_suggestion():
    with pytest.raises(DesignError) as info:
        check_known({"plant.mas_kg": 1.0}, PARAMETER_NAMES)
    assert info.value.parameter == "plant.mas_kg"
    assert str(info.value) == ("plant.mas_kg: is not a design parameter (did you mean 'plant.mass_kg'?)")


def test_the_old_name_of_the_screw_constant_is_refused_with_the_new_one():
    with pytest.raises(DesignError, match="did you mean 'plant.screw_constant_m_per_rad'"):
        check_known({"plant.screw_lead_m_per_rad": 6.37e-4}, PARAMETER_NAMES)
