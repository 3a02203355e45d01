# Consecutive samples of one per-step observation topic (true_state, controller_state), sent
# together so that a lockstep step costs only the loop's own messages (the measurement and the
# command): one message per observation_batch_steps steps on <topic>_batch, every sample of
# them, in order. Each sample is one message of `sample_type` as it would have gone out alone
# on <topic>; its header stamp is in stamp_ns and its other fields are the columns of `values`.
# stamp_ns comes first, so that its length (the sample count) is at a fixed offset of the
# serialised message (bytes 4..8 of the CDR), where the recorder counts samples without
# deserialising.
int64[] stamp_ns                # header stamp of each sample [ns] (sim time in lockstep)
std_msgs/Header header          # frame_id: the samples' header.frame_id; stamp: the first sample's
string sample_type              # the per-step message type, e.g. hls_interfaces/msg/PlantState
string[] fields                 # its fields besides header, in .msg order: the columns of values
float64[] values                # row-major, len(stamp_ns) rows x len(fields) columns, in each field's unit; bool 0/1, integers exact below 2^53
