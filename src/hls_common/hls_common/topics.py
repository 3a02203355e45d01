"""Topic, joint and namespace names of the graph, in one place (docs/architecture.md lists types).

Every node uses **relative** names, resolved in its namespace as ROS resolves them: the
simulator of axis ``/x`` publishes ``/x/joint_states``. A node that is not given a namespace
(``-r __ns:=/x``, ``PushRosNamespace``) runs in :data:`DEFAULT_NAMESPACE`, so a single axis
keeps the topic names ``/ballscrew/joint_states`` etc. ``/diagnostics``, ``/clock`` and
``/parameter_events`` stay global, as they are in ROS. Readers of bags and tools that look
at a graph from outside use :func:`qualify` to get an axis's absolute names.
"""

from __future__ import annotations

import re

__all__ = [
    "JOINT_NAME",
    "DEFAULT_NAMESPACE",
    "JOINT_STATES",
    "PLANT_STATE",
    "CURRENT_COMMAND",
    "REFERENCE",
    "REFERENCE_TRAJECTORY",
    "CONTROLLER_STATE",
    "DESIGN_RECORD",
    "CONTROLLER_RECORD",
    "LOOP_SAMPLES",
    "DRIVE_STATE",
    "MOVE_TO",
    "LEGACY_DESIGN",
    "LEGACY_CONTROLLER_RECORD",
    "AXIS_TOPICS",
    "DIAGNOSTICS",
    "CLOCK",
    "PARAMETER_EVENTS",
    "qualify",
    "normalise_namespace",
    "axis_namespace",
]

#: Name of the table's joint in JointState and JointTrajectory messages.
JOINT_NAME = "ballscrew"

#: Namespace of a node started without one: one axis keeps today's absolute topic names.
DEFAULT_NAMESPACE = "/ballscrew"

#: sensor_msgs/JointState, simulator -> controller: encoder position [m], measured velocity [m/s].
JOINT_STATES = "joint_states"
#: hls_interfaces/PlantState, simulator -> analysis: the plant's true state.
PLANT_STATE = "true_state"
#: hls_interfaces/CurrentCommand, controller -> simulator: motor current [A], stamped with the
#: measurement it answers.
CURRENT_COMMAND = "current_command"
#: std_msgs/Float64, any -> controller: position reference [m] (``ros2 topic pub`` convenience).
REFERENCE = "reference"
#: trajectory_msgs/JointTrajectory, reference node (or any) -> controller, latched: positions
#: [m] with their velocities [m/s].
REFERENCE_TRAJECTORY = "reference_trajectory"
#: hls_interfaces/ControllerState, controller -> analysis: one message per update.
CONTROLLER_STATE = "controller_state"
#: hls_interfaces/DesignRecord, design node -> recorder, users: the design in force, latched.
DESIGN_RECORD = "design_record"
#: hls_interfaces/ControllerRecord, controller -> recorder: the controller in force, latched.
CONTROLLER_RECORD = "controller_record"
#: hls_interfaces/LoopSamples, a controller running its drive in-process (``drive.plugin``)
#: -> recorder, analysis: every period of the loop, in batches.
LOOP_SAMPLES = "loop_samples"
#: hls_interfaces/DriveState, the same controller -> recorder, users: the drive's CiA 402
#: state, latched fault and bus counters, with each loop_samples message.
DRIVE_STATE = "drive_state"

#: hls_interfaces/action/MoveTo, any -> reference node (its server, in front of the controller):
#: a goal position, feedback while it moves, a result when it is in position (or why not).
MOVE_TO = "move_to"

#: Topics of bags recorded before the typed records (JSON in std_msgs/String, one axis in
#: /ballscrew): read as the design and controller records of that axis.
LEGACY_DESIGN = "/hls/design"
LEGACY_CONTROLLER_RECORD = "/hls/controller"

#: The relative topics of one axis, in the order a reader lists them.
AXIS_TOPICS = (
    JOINT_STATES,
    PLANT_STATE,
    CURRENT_COMMAND,
    REFERENCE,
    REFERENCE_TRAJECTORY,
    CONTROLLER_STATE,
    DESIGN_RECORD,
    CONTROLLER_RECORD,
)

#: diagnostic_msgs/DiagnosticArray, every node (global).
DIAGNOSTICS = "/diagnostics"
#: rosgraph_msgs/Clock, the lockstep clock owner (global).
CLOCK = "/clock"
#: rcl_interfaces/ParameterEvent, every node (global).
PARAMETER_EVENTS = "/parameter_events"

_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def normalise_namespace(namespace: str) -> str:
    """``'x'``, ``'/x'``, ``'/x/'`` -> ``'/x'``; ``''`` and ``'/'`` -> ``'/'``.

    Raises
    ------
    ValueError
        A token is not a valid ROS name token (letters, digits, ``_``; not starting with a
        digit).
    """
    tokens = [t for t in str(namespace).strip().split("/") if t]
    for token in tokens:
        if not _TOKEN.match(token):
            raise ValueError(f"namespace {namespace!r}: {token!r} is not a valid ROS name token")
    return "/" + "/".join(tokens)


def qualify(name: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """The absolute name of topic or node ``name`` seen from ``namespace``.

    An absolute ``name`` (leading ``/``) is returned as it is; a relative one is joined to
    the namespace, as ``rcl`` resolves it (``qualify('joint_states', '/x')`` is
    ``'/x/joint_states'``).
    """
    if name.startswith("/"):
        return name
    namespace = normalise_namespace(namespace)
    return f"{namespace.rstrip('/')}/{name}"


def axis_namespace(axis: str) -> str:
    """The namespace of axis ``axis`` (``'x'`` -> ``'/x'``), refusing an empty or invalid name."""
    namespace = normalise_namespace(axis)
    if namespace == "/":
        raise ValueError(f"axis name {axis!r} is empty")
    return namespace
