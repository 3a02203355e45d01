# One loop-shaping design of the design node: its inputs, the systems and the analysis.
uint32 SCHEMA_VERSION=1
uint32 schema_version                      # SCHEMA_VERSION of the writer
std_msgs/Header header
int64 revision                             # design_node revision (counts up from 1)
string weight_preset                       # weight.preset: eq9 | case1 | case2 | custom
rcl_interfaces/Parameter[] parameters      # the design node's input parameters
StateSpace controller                      # discrete controller, negative feedback (what is served)
StateSpace controller_continuous           # continuous controller C = W (-Cinf,r) Q^1/2, negative feedback
StateSpace plant                           # the design plant P (current [A] in)
StateSpace shaped_plant                    # Ps = Q^1/2 P W
float64 gamma_min                          # optimal gamma of the NCF synthesis [-]
float64 gamma                              # gamma used by the synthesis [-]
float64 ncf_margin                         # b(Ps, Cinf) of the full-order controller [-]
float64 ncf_margin_reduced                 # b(Ps, Cinf,r) of the reduced controller [-]
float64 crossover_rad_s                    # continuous loop, broken at the plant input [rad/s]
float64 phase_margin_deg                   # continuous phase margin [deg]
float64 gain_margin_db                     # +inf when unbounded [dB]
float64 discrete_crossover_rad_s           # crossover of the discrete loop [rad/s]
float64 discrete_phase_margin_deg          # [deg]
float64 discrete_gain_margin_db            # +inf when unbounded [dB]
bool discrete_closed_loop_stable
float64 discrete_closed_loop_max_abs_pole  # largest |z| of the discrete closed loop [-]
uint32 full_order                          # controller states before reduction
uint32 reduced_order                       # controller states after balanced reduction
float64 reduction_error_bound              # 2 sum(discarded Hankel singular values) [-]
float64[] hankel_singular_values           # of the full-order controller
bool two_dof                               # true for the two-degree-of-freedom design
float64 two_dof_rho                        # rho of the 2-DOF design [-]
float64 two_dof_gamma                      # gamma of the 2-DOF synthesis [-]
float64 model_matching_error               # 2-DOF model-matching error [-]
float64 design_time_s                      # wall time of the design [s]
