# The controller's motor current command, one per measurement.
std_msgs/Header header   # stamp: the stamp of the measurement (joint_states) this command answers
float64 current_a        # motor current command [A]
