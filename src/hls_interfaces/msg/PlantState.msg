# The simulated table's true state (not what the encoder sees).
std_msgs/Header header
float64 position_m          # table position [m]
float64 velocity_m_s        # table velocity [m/s]
float64 applied_current_a   # motor current after the amplifier's limit [A]
float64 motor_force_n       # force of the motor on the table [N]
float64 friction_force_n    # friction force on the table [N]
bool stuck                  # true while static friction holds the table
# What the drive refused and cut (docs/safety.md); counts since the start or the last reset.
bool command_claim_fault        # another publisher than the claimed controller is on current_command
bool soft_limited               # the soft limits cut the command applied over the period that ended here
uint32 claim_refused_commands   # commands that arrived while the claim was faulted (0 A applied instead)
uint32 stale_commands           # commands answering a measurement answered already or too old
uint32 future_commands          # commands stamped after the newest measurement
uint32 foreign_commands         # commands stamped with none of the drive's measurements
uint32 rejected_commands        # non-finite commands
uint32 soft_limit_cuts          # periods whose command the soft limits cut
