"""Every parameter of every node is typed, described (with its unit) and, where it has one,
ranged, as ``ros2 param describe`` shows it: checked through the DescribeParameters service."""

from __future__ import annotations

import os

import pytest

from hls_common.parameters import describe, parameter_comments, unit_of

#: Parameters "not set" until given: the controller's standalone gains (dynamic typing).
NOT_SET_UNTIL_GIVEN = {
    f"controller.{n}" for n in ("a", "b", "c", "d", "n_states", "n_inputs", "n_outputs", "sample_time")
}


def test_units_come_from_the_names_and_comments_from_the_file(tmp_path):
    assert unit_of("plant.mass_kg") == "kg" and unit_of("plant.viscous_friction_n_s_per_m") == "N·s/m"
    assert unit_of("speed_m_s") == "m/s" and unit_of("profile") is None
    assert describe("plant.mass_kg", "table mass M") == "table mass M [kg]"
    path = tmp_path / "node.yaml"
    path.write_text(
        "# header, not a description\n/**/node:\n  ros__parameters:\n"
        "    a_s: 1.0      # on the line\n"
        "    # above the key\n    b_m: 2.0\n"
        "    group:        # opens the group\n      c_a: 3.0\n"
        "      d_n: 4.0    # its own\n"
        "    e: 5\n"
    )
    assert parameter_comments(path) == {
        "a_s": "on the line",
        "b_m": "above the key",
        "group.c_a": "opens the group",
        "group.d_n": "its own",
        "e": "",
    }


@pytest.mark.ros
def test_describe_parameters_leaves_nothing_undescribed(rclpy_context, tmp_path):
    import rclpy
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ballscrew_sim.sim_node import SimNode
    from hls_controller.controller_node import ControllerNode
    from hls_controller.reference_node import ReferenceNode
    from hls_design.design_node import DesignNode
    from hls_tools.recorder_node import RecorderNode

    nodes = [
        SimNode(context=rclpy_context),
        ControllerNode(context=rclpy_context),
        ReferenceNode(context=rclpy_context),
        DesignNode(context=rclpy_context),
        RecorderNode(
            context=rclpy_context,
            parameter_overrides=[Parameter("bag_path", value=str(tmp_path / f"bag{os.getpid()}"))],
        ),
    ]
    client = rclpy.create_node("describer", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    for node in (*nodes, client):
        executor.add_node(node)

    def call(service_type, name, request):
        cli = client.create_client(service_type, name)
        assert cli.wait_for_service(timeout_sec=10.0), name
        future = cli.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        return future.result()

    described = {}
    try:
        for node in nodes:
            fqn = node.get_fully_qualified_name()
            names = list(
                call(ListParameters, f"{fqn}/list_parameters", ListParameters.Request()).result.names
            )
            descriptors = call(
                DescribeParameters, f"{fqn}/describe_parameters", DescribeParameters.Request(names=names)
            ).descriptors
            assert len(descriptors) == len(names) > 10, fqn
            for d in descriptors:
                where = f"{fqn} {d.name}"
                assert d.description.strip(), f"{where}: no description"
                unit = unit_of(d.name)
                assert unit is None or f"[{unit}]" in d.description, f"{where}: no unit"
                if fqn == "/ballscrew/hls_controller" and d.name in NOT_SET_UNTIL_GIVEN:
                    assert d.dynamic_typing, where
                else:
                    assert d.type != ParameterType.PARAMETER_NOT_SET and not d.dynamic_typing, where
                described[(fqn, d.name)] = d
    finally:
        for node in nodes:
            node.destroy_node()
        client.destroy_node()
    sim, ctl = "/ballscrew/ballscrew_sim", "/ballscrew/hls_controller"
    mass = described[(sim, "plant.mass_kg")]
    assert mass.type == ParameterType.PARAMETER_DOUBLE and mass.floating_point_range[0].from_value == 0.0
    assert described[(sim, "substeps")].integer_range[0].from_value == 1
    assert described[(sim, "mode")].read_only and described[(ctl, "control_period_s")].read_only
    assert described[("/recorder", "bag_path")].read_only
    assert described[(ctl, "feedforward.gain")].floating_point_range[0].to_value == 2.0
    gamma = described[("/ballscrew/design_node", "gamma_factor")]
    assert gamma.floating_point_range[0].from_value == 1.0 and "gamma_min" in gamma.description


def test_a_value_of_the_wrong_type_is_refused_naming_the_parameter(rclpy_context):
    from rclpy.parameter import Parameter

    from ballscrew_sim.errors import PlantParameterError
    from ballscrew_sim.sim_node import SimNode

    with pytest.raises(
        PlantParameterError,
        match=r"^plant.mass_kg: must be a double, got 1 "
        r"\(write 1.0\)",
    ):
        SimNode(context=rclpy_context, parameter_overrides=[Parameter("plant.mass_kg", value=1)])
    with pytest.raises(PlantParameterError, match=r"^plant.mass_kg: must be within \[0, inf\]"):
        SimNode(context=rclpy_context, parameter_overrides=[Parameter("plant.mass_kg", value=-1.0)])
