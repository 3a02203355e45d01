# The state of the drive a controller runs in its own process (drive.plugin): its CiA 402
# state, the latched fault and the drive's and its bus's counters. The controller node
# publishes one with each loop_samples message, and at once after a fault reset.
std_msgs/Header header          # stamp: when the state was read (node clock)
string joint_name               # the drive's joint
string plugin                   # the drive plugin (drive.plugin)
string state                    # CiA 402: not_ready_to_switch_on | switch_on_disabled | ready_to_switch_on | switched_on | operation_enabled | quick_stop_active | fault_reaction_active | fault
bool enabled                    # operation_enabled: the currents written are applied
bool faulted                    # a fault is latched (the drive's or its master's) until ~/fault_reset
uint16 error_code               # the latched fault's code (CiA 402 0x603F, an EMCY's or the master's); 0: none
string fault                    # why it faulted; "" without a fault
string[] counter_names          # the drive's and its bus's statistics, the unit in the name
float64[] counter_values        # one per name
