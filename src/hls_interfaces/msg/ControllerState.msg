# The controller's state at one measurement (modelled on control_msgs/JointControllerState:
# set point, feedback, error, output).
std_msgs/Header header          # stamp: the stamp of the measurement used
float64 reference_m             # set point: position reference used [m]
float64 reference_velocity_m_s  # velocity reference used [m/s]
float64 feedback_position_m     # measured (encoder) position [m]
float64 feedback_velocity_m_s   # measured velocity [m/s]
float64 position_error_m        # reference_m - feedback_position_m [m]
float64 velocity_error_m_s      # reference_velocity_m_s - feedback_velocity_m_s [m/s]
float64 command_unsaturated_a   # controller output plus feed-forward, before the limit [A]
float64 command_a               # output: the command sent [A]
bool saturated                  # true when command_a was limited
float64 feedforward_a           # friction feed-forward part [A]
float64 compute_time_s          # wall time from measurement receipt to command publication [s]
int64 design_revision           # design_node revision of the gains in force; 0 parameters/file; -1 no gains
bool soft_limited               # the controller's soft limits cut command_a (command_unsaturated_a is before the cut)
bool command_claim_fault        # another publisher is on current_command: the controller holds 0 A
uint32 reference_publishers     # publishers on reference and reference_trajectory (several may be by design)
