"""Start the whole graph of one experiment on a ROS 2 Jazzy install.

    ros2 launch hls_bringup ballscrew_graph.launch.py case:=case2 scenario:=step \
        bag_path:=/tmp/hls_case2_step [axes:=x,y]

It is deliberately thin: the nodes, their parameter files and the case/scenario overrides
come from ``hls_bringup.graph.graph_description`` (reading ``config/scenarios.yaml``),
exactly as for ``hls run``; the ``supervisor`` node runs the same start/finish logic as the
runner (wait until every subscriber is matched, resume the lockstep simulator, stop when the
scenario ends), and the launch ends when it exits. With ``axes:=x,y`` each axis's group of
nodes runs in its namespace (``/x``, ``/y``), with one recorder for all.

Parameters: the case's and scenario's overrides with the user's files merged over them
(``NodeSpec.layered_overrides``), then what the run needs, as two dictionaries, so that
their order decides (rcl applies a node's own section after every wildcard one whatever the
file order, which would let a case override beat a user's ``/**/node`` section).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from hls_bringup.graph import graph_description, load_scenarios


def _graph(context):
    case = LaunchConfiguration("case").perform(context)
    scenario_name = LaunchConfiguration("scenario").perform(context)
    bag_path = LaunchConfiguration("bag_path").perform(context) or None
    params = [p for p in LaunchConfiguration("params").perform(context).split(",") if p]
    axes = [a for a in LaunchConfiguration("axes").perform(context).split(",") if a]
    view = LaunchConfiguration("view").perform(context).lower() in ("true", "1", "yes")
    scenario = graph_description(
        case, scenario_name, bag_path=bag_path, extra_params_files=params, axes=axes, view=view
    )
    actions = [
        Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            namespace=spec.namespace,
            parameters=[*[str(p) for p in spec.params_files], spec.layered_overrides(), spec.run_parameters],
            output="screen",
        )
        for spec in scenario.nodes
    ]
    arguments = ["--duration", str(scenario.duration_s)] + (["--axes", ",".join(axes)] if axes else [])
    supervisor = Node(
        package="hls_bringup",
        executable="supervisor",
        name="supervisor",
        arguments=arguments,
        output="screen",
    )
    actions.append(supervisor)
    actions.append(
        RegisterEventHandler(
            OnProcessExit(
                target_action=supervisor, on_exit=[EmitEvent(event=Shutdown(reason="scenario finished"))]
            )
        )
    )
    return actions


def generate_launch_description():
    scenarios = load_scenarios()
    return LaunchDescription(
        [
            DeclareLaunchArgument("case", default_value="case2", description="|".join(scenarios["cases"])),
            DeclareLaunchArgument(
                "scenario", default_value="step", description="|".join(scenarios["scenarios"])
            ),
            DeclareLaunchArgument("bag_path", default_value="", description="bag directory to record"),
            DeclareLaunchArgument(
                "params", default_value="", description="extra params files, comma-separated"
            ),
            DeclareLaunchArgument(
                "axes",
                default_value="",
                description="axis names, comma-separated (namespaces /X, /Y); "
                "default: one axis in /ballscrew",
            ),
            DeclareLaunchArgument(
                "view",
                default_value="false",
                description="true: start the live view (Foxglove WebSocket "
                "server, ws://127.0.0.1:8765) with the graph",
            ),
            OpaqueFunction(function=_graph),
        ]
    )
