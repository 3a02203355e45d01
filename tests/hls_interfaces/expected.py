"""The messages' fields as the interface was agreed (names, types, order), in .msg syntax.

Other code is written against these names; a renamed or retyped field must fail a test.
"""

from __future__ import annotations

from typing import Dict, List, Tuple

STATE_SPACE = """
uint32 n_states
uint32 n_inputs
uint32 n_outputs
float64[] a
float64[] b
float64[] c
float64[] d
float64 sample_time_s
string[] input_names
string[] output_names
"""
CURRENT_COMMAND = """
std_msgs/Header header
float64 current_a
"""
CONTROLLER_STATE = """
std_msgs/Header header
float64 reference_m
float64 reference_velocity_m_s
float64 feedback_position_m
float64 feedback_velocity_m_s
float64 position_error_m
float64 velocity_error_m_s
float64 command_unsaturated_a
float64 command_a
bool saturated
float64 feedforward_a
float64 compute_time_s
int64 design_revision
bool soft_limited
bool command_claim_fault
uint32 reference_publishers
"""
PLANT_STATE = """
std_msgs/Header header
float64 position_m
float64 velocity_m_s
float64 applied_current_a
float64 motor_force_n
float64 friction_force_n
bool stuck
bool command_claim_fault
bool soft_limited
uint32 claim_refused_commands
uint32 stale_commands
uint32 future_commands
uint32 foreign_commands
uint32 rejected_commands
uint32 soft_limit_cuts
"""
DESIGN_RECORD = """
uint32 schema_version
std_msgs/Header header
int64 revision
string weight_preset
rcl_interfaces/Parameter[] parameters
StateSpace controller
StateSpace controller_continuous
StateSpace plant
StateSpace shaped_plant
float64 gamma_min
float64 gamma
float64 ncf_margin
float64 ncf_margin_reduced
float64 crossover_rad_s
float64 phase_margin_deg
float64 gain_margin_db
float64 discrete_crossover_rad_s
float64 discrete_phase_margin_deg
float64 discrete_gain_margin_db
bool discrete_closed_loop_stable
float64 discrete_closed_loop_max_abs_pole
uint32 full_order
uint32 reduced_order
float64 reduction_error_bound
float64[] hankel_singular_values
bool two_dof
float64 two_dof_rho
float64 two_dof_gamma
float64 model_matching_error
float64 design_time_s
"""
CONTROLLER_RECORD = """
uint32 schema_version
std_msgs/Header header
bool has_gains
StateSpace gains
int64 revision
string source
rcl_interfaces/Parameter[] parameters
"""
LOOP_SAMPLES = """
std_msgs/Header header
float64 period_s
string joint_name
uint64 missed_periods
uint64[] period
float64[] position_m
float64[] velocity_m_s
float64[] reference_m
float64[] reference_velocity_m_s
float64[] command_unsaturated_a
float64[] command_a
float64[] feedforward_a
float64[] true_position_m
float64[] true_velocity_m_s
uint32[] read_latency_ns
uint32[] reaction_latency_ns
int64[] design_revision
"""

DRIVE_STATE = """
std_msgs/Header header
string joint_name
string plugin
string state
bool enabled
bool faulted
uint16 error_code
string fault
string[] counter_names
float64[] counter_values
"""
OBSERVATION_BATCH = """
int64[] stamp_ns
std_msgs/Header header
string sample_type
string[] fields
float64[] values
"""
MESSAGES: Dict[str, str] = {
    "StateSpace": STATE_SPACE,
    "CurrentCommand": CURRENT_COMMAND,
    "ControllerState": CONTROLLER_STATE,
    "PlantState": PLANT_STATE,
    "DesignRecord": DESIGN_RECORD,
    "ControllerRecord": CONTROLLER_RECORD,
    "LoopSamples": LOOP_SAMPLES,
    "DriveState": DRIVE_STATE,
    "ObservationBatch": OBSERVATION_BATCH,
}

MOVE_TO_GOAL = """
float64 target_position_m
float64 max_velocity_m_s
float64 max_acceleration_m_s2
float64 tolerance_m
float64 settle_time_s
float64 timeout_s
"""
MOVE_TO_RESULT = """
int8 outcome
uint8 abort_reason
string message
float64 final_position_m
float64 final_error_m
float64 elapsed_s
"""
MOVE_TO_FEEDBACK = """
uint8 state
float64 position_m
float64 reference_m
float64 error_m
float64 elapsed_s
"""
#: ``{action: {part: fields}}``, part one of Goal, Result, Feedback.
ACTIONS: Dict[str, Dict[str, str]] = {
    "MoveTo": {"Goal": MOVE_TO_GOAL, "Result": MOVE_TO_RESULT, "Feedback": MOVE_TO_FEEDBACK},
}
#: ``{action: {part: {name: value}}}``: constants, and the goal's default values.
ACTION_CONSTANTS = {
    "MoveTo": {
        "Result": {
            "REACHED": 0,
            "TIMED_OUT": 1,
            "REFUSED": 2,
            "ABORTED": 3,
            "CANCELED": 4,
            "ABORT_NONE": 0,
            "ABORT_FAULT": 1,
            "ABORT_DRIVE_DISABLED": 2,
            "ABORT_PREEMPTED": 3,
        },
        "Feedback": {"MOVING": 0, "SETTLING": 1, "IN_POSITION": 2},
    }
}
GOAL_DEFAULTS = {
    "MoveTo": {
        "target_position_m": 0.0,
        "max_velocity_m_s": 0.0,
        "max_acceleration_m_s2": 0.0,
        "tolerance_m": 1.0e-6,
        "settle_time_s": 0.05,
        "timeout_s": 0.0,
    }
}

#: Constants: ``{message: {name: value}}``.
CONSTANTS = {"DesignRecord": {"SCHEMA_VERSION": 1}, "ControllerRecord": {"SCHEMA_VERSION": 1}}

#: .msg primitive names -> the names rosidl's Python code reports.
_PRIMITIVES = {
    "float64": "double",
    "bool": "boolean",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
    "uint16": "uint16",
    "string": "string",
    "int8": "int8",
    "uint8": "uint8",
}


def _rosidl_type(msg_type: str) -> str:
    sequence = msg_type.endswith("[]")
    base = msg_type[:-2] if sequence else msg_type
    if base in _PRIMITIVES:
        base = _PRIMITIVES[base]
    elif "/" not in base:
        base = f"hls_interfaces/{base}"
    return f"sequence<{base}>" if sequence else base


def _fields(text: str) -> List[Tuple[str, str]]:
    rows = [line.split() for line in text.strip().splitlines()]
    return [(field, _rosidl_type(msg_type)) for msg_type, field in rows]


def fields(name: str) -> List[Tuple[str, str]]:
    """``[(field, rosidl type)]`` of message ``name``, as ``get_fields_and_field_types`` names them."""
    return _fields(MESSAGES[name])


def action_fields(action: str, part: str) -> List[Tuple[str, str]]:
    """``[(field, rosidl type)]`` of an action's Goal, Result or Feedback."""
    return _fields(ACTIONS[action][part])
