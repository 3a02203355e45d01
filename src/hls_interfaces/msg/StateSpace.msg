# A linear time-invariant system x+ = A x + B u, y = C x + D u (continuous: x' = ...). Matrices row-major.
uint32 n_states
uint32 n_inputs
uint32 n_outputs
float64[] a            # n_states x n_states
float64[] b            # n_states x n_inputs
float64[] c            # n_outputs x n_states
float64[] d            # n_outputs x n_inputs
float64 sample_time_s  # 0 for a continuous-time system [s]
string[] input_names   # one per input (units in the name, e.g. "current_a")
string[] output_names  # one per output (e.g. "position_m")
