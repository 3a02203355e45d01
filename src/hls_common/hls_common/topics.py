"""Topic and joint names of the graph, in one place (docs/architecture.md lists their types).

Every publisher and subscriber of the suite, the recorder's readiness checks and the bag
readers take their names from here.
"""
from __future__ import annotations

__all__ = ["JOINT_NAME", "JOINT_STATES", "TRUE_STATE", "CURRENT_COMMAND", "REFERENCE",
           "REFERENCE_VELOCITY", "REFERENCE_TRAJECTORY", "CONTROLLER_STATE", "DESIGN",
           "CONTROLLER_RECORD", "DIAGNOSTICS", "CLOCK"]

#: Name of the table's joint in JointState and JointTrajectory messages.
JOINT_NAME = "ballscrew"

#: sensor_msgs/JointState, simulator -> controller: encoder position [m], measured velocity [m/s].
JOINT_STATES = "/ballscrew/joint_states"
#: sensor_msgs/JointState, simulator -> analysis: true position, velocity, friction force.
TRUE_STATE = "/ballscrew/true_state"
#: std_msgs/Float64, controller -> simulator: motor current [A].
CURRENT_COMMAND = "/ballscrew/current_command"
#: std_msgs/Float64, any -> controller: position reference [m].
REFERENCE = "/ballscrew/reference"
#: std_msgs/Float64, any -> controller: reference velocity [m/s].
REFERENCE_VELOCITY = "/ballscrew/reference_velocity"
#: trajectory_msgs/JointTrajectory, reference node (or any) -> controller, latched.
REFERENCE_TRAJECTORY = "/ballscrew/reference_trajectory"
#: std_msgs/Float64MultiArray, controller -> analysis: one row per update.
CONTROLLER_STATE = "/ballscrew/controller_state"
#: std_msgs/String (JSON), design node -> recorder, users: the design in force, latched.
DESIGN = "/hls/design"
#: std_msgs/String (JSON), controller -> recorder: the controller in force, latched.
CONTROLLER_RECORD = "/hls/controller"
#: diagnostic_msgs/DiagnosticArray, every node.
DIAGNOSTICS = "/diagnostics"
#: rosgraph_msgs/Clock, lockstep simulator.
CLOCK = "/clock"
