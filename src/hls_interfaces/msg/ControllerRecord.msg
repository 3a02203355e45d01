# What the controller node is running: its gains and parameters.
uint32 SCHEMA_VERSION=1
uint32 schema_version                      # SCHEMA_VERSION of the writer
std_msgs/Header header
bool has_gains                             # false until the first gains arrive
StateSpace gains                           # discrete controller in force (negative feedback)
int64 revision                             # design revision of the gains; 0 parameters/file; -1 none
string source                              # design_node | parameters | file | pid
rcl_interfaces/Parameter[] parameters      # the controller node's parameters
