# Consecutive control periods of a loop that runs in one process with its drive (the
# controller node with a drive plugin, as ros2_control's controller manager runs hardware and
# controllers): one message per publish_period_s, every period of it, so that a 10 kHz loop
# is recorded whole at 100 messages/s. Arrays have one element per period, in order.
# Period k was due at header.stamp + k * period_s; a gap in `period` is a period skipped
# because the loop woke too late for it (the drive held the previous current).
std_msgs/Header header          # stamp: when period 0 was due (the loop's start, node clock)
float64 period_s                # the loop's period Ts [s]
string joint_name               # the drive's joint
uint64 missed_periods           # periods missed since the start (skipped or answered after their next one was due)
uint64[] period                 # k of each sample
float64[] position_m            # measured (drive) position [m]
float64[] velocity_m_s          # measured velocity [m/s]
float64[] reference_m           # position reference used [m]
float64[] reference_velocity_m_s  # velocity reference used [m/s]
float64[] command_unsaturated_a   # controller output plus feed-forward, before the limit [A]
float64[] command_a             # the current written to the drive [A]
float64[] feedforward_a         # friction feed-forward part [A]
float64[] true_position_m       # a simulated drive's true table position at the measurement [m]; NaN for hardware
float64[] true_velocity_m_s     # a simulated drive's true velocity at the measurement [m/s]; NaN for hardware
uint32[] read_latency_ns        # from the period's due time to the drive read [ns]
uint32[] reaction_latency_ns    # from the period's due time to the command written [ns]
int64[] design_revision         # revision of the gains in force; 0 parameters/file; -1 no gains
