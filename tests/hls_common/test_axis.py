"""The axis file: one description of an axis that the design, the simulator, the feed-forward
and hls commission read; errors name the file and the field; a node's own value wins."""

from __future__ import annotations

import pytest

from hls_common.axis import (
    AXIS_FIELDS,
    NODE_PARAMETERS,
    Axis,
    AxisError,
    axis_comments,
    default_axis_path,
    load_axis,
    with_axis_values,
)
from hls_common.errors import ParameterFileError


def write(tmp_path, text: str, name: str = "axis.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_default_axis_is_the_papers_table():
    axis = load_axis()
    assert default_axis_path().name == "axis.yaml"
    assert axis["plant.mass_kg"] == 0.49 and axis["plant.viscous_friction_n_s_per_m"] == 5.0e3
    assert axis["friction.static_n"] == 100.0 and axis["compliance.enabled"] is False
    assert axis.force_per_ampere_n_per_a == pytest.approx(0.34 / 6.37e-4)
    assert set(axis) == set(AXIS_FIELDS)
    # Every field is described in the file (the nodes' parameter descriptions come from it).
    comments = axis_comments()
    assert all(comments.get(name) for name in AXIS_FIELDS if name != "compliance.enabled"), [
        name for name in AXIS_FIELDS if not comments.get(name)
    ]


def test_a_file_may_list_a_subset_and_round_trips(tmp_path):
    path = write(tmp_path, "axis:\n  plant: {mass_kg: 0.7}\n  friction: {static_n: 120.0}\n")
    axis = load_axis(path)
    assert axis["plant.mass_kg"] == 0.7 and axis["friction.static_n"] == 120.0
    assert axis["friction.coulomb_n"] == 80.0  # the default axis's
    written = axis.write(tmp_path / "out.yaml", comments={"plant.mass_kg": "identified"}, header="a test")
    assert load_axis(written).fields == axis.fields
    assert "mass_kg: 0.7  # identified" in written.read_text()


@pytest.mark.parametrize(
    "text, where, message",
    [
        ("axis:\n  plant: {mass: 0.7}\n", "axis.plant.mass", "did you mean 'axis.plant.mass_kg'"),
        ("axis:\n  friction: {static_n: 50.0, coulomb_n: 80.0}\n", "axis.friction.static_n", "must be >="),
        ("axis:\n  plant: {mass_kg: -1.0}\n", "axis.plant.mass_kg", "must be > 0"),
        ("axis:\n  plant: {mass_kg: heavy}\n", "axis.plant.mass_kg", "must be a number"),
        ("axis:\n  compliance: {enabled: 1}\n", "axis.compliance.enabled", "true or false"),
        (
            "axis:\n  compliance: {enabled: true, motor_mass_kg: 0.6}\n",
            "axis.compliance.motor_mass_kg",
            "less than plant.mass_kg",
        ),
        ("axis:\n  envelope: {travel_max_m: 0.2}\n", "axis.envelope.travel_min_m", "part of the travel"),
        ("axis:\n  envelope: {current_a: 3.0}\n", "axis.envelope.current_a", "drive's limit"),
        ("plant: {mass_kg: 0.7}\n", "bad.yaml", "top-level mapping 'axis'"),
    ],
)
def test_bad_files_are_refused_naming_the_field(tmp_path, text, where, message):
    path = write(tmp_path, text, "bad.yaml")
    with pytest.raises(AxisError) as info:
        load_axis(path)
    assert where in info.value.parameter and message in str(info.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ParameterFileError, match="nowhere.yaml"):
        load_axis(tmp_path / "nowhere.yaml")


def test_a_node_takes_what_it_is_not_given_from_its_axis_file(tmp_path):
    path = write(tmp_path, "axis:\n  plant: {mass_kg: 0.7}\n  friction: {static_n: 130.0}\n")
    given = {"axis_file": str(path), "plant.mass_kg": 0.55, "mode": "lockstep"}
    sim = with_axis_values("ballscrew_sim", given)
    assert sim["plant.mass_kg"] == 0.55  # the node's own value wins
    assert sim["friction.static_n"] == 130.0  # the axis file's
    assert sim["plant.current_limit_a"] == 2.0  # drive.current_limit_a of the same file
    assert sim["mode"] == "lockstep"
    controller = with_axis_values("hls_controller", {"axis_file": str(path)})
    assert controller["feedforward.static_n"] == 130.0
    assert with_axis_values("design_node", {})["plant.mass_kg"] == 0.49
    # Every field a node takes exists.
    assert all(field in AXIS_FIELDS for table in NODE_PARAMETERS.values() for field in table.values())


def test_axis_replace_is_validated():
    with pytest.raises(AxisError, match="did you mean"):
        load_axis().replace({"plant.mas_kg": 1.0})
    assert load_axis().replace({"plant.mass_kg": 0.8})["plant.mass_kg"] == 0.8
    with pytest.raises(AxisError, match="is missing"):
        Axis({"plant.mass_kg": 1.0})


def test_the_nodes_read_the_axis_file_they_are_given(rclpy_context, tmp_path):
    """The simulator, the design node and the controller declare their axis parameters from
    the axis file of their axis_file parameter; an explicit parameter wins."""
    from rclpy.parameter import Parameter

    from ballscrew_sim.sim_node import SimNode
    from hls_controller.controller_node import ControllerNode
    from hls_design.design_node import DesignNode

    path = write(
        tmp_path,
        "axis:\n  plant: {mass_kg: 0.7, viscous_friction_n_s_per_m: 4000.0}\n  friction: {static_n: 130.0}\n",
    )
    sim = SimNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("axis_file", value=str(path)),
            Parameter("friction.coulomb_n", value=70.0),
        ],
    )
    try:
        assert sim.core.plant.params.mass_kg == 0.7
        assert sim.core.plant.params.static_friction_n == 130.0
        assert sim.core.plant.params.coulomb_friction_n == 70.0
    finally:
        sim.destroy_node()
    design = DesignNode(context=rclpy_context, parameter_overrides=[Parameter("axis_file", value=str(path))])
    try:
        assert design.get_parameter("plant.mass_kg").value == 0.7
        assert design.get_parameter("plant.viscous_friction_n_s_per_m").value == 4000.0
    finally:
        design.destroy_node()
    controller = ControllerNode(
        context=rclpy_context, parameter_overrides=[Parameter("axis_file", value=str(path))]
    )
    try:
        assert controller.get_parameter("feedforward.static_n").value == 130.0
        assert controller.get_parameter("feedforward.coulomb_n").value == 80.0
    finally:
        controller.destroy_node()
