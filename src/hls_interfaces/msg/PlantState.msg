# The simulated table's true state (not what the encoder sees).
std_msgs/Header header
float64 position_m          # table position [m]
float64 velocity_m_s        # table velocity [m/s]
float64 applied_current_a   # motor current after the amplifier's limit [A]
float64 motor_force_n       # force of the motor on the table [N]
float64 friction_force_n    # friction force on the table [N]
bool stuck                  # true while static friction holds the table
