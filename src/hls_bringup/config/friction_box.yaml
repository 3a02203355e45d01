# The friction box of the robust case's goal, for `hls design --friction-box`: a real axis's
# friction moves with temperature, lubrication, load and wear. Format:
# python -c 'import hls_tools.sweep.friction_box as b; help(b)'
#   hls design --preset robust --friction-box src/hls_bringup/config/friction_box.yaml
friction:
  static_n: [100.0, 180.0]                  # Fs [N]
  coulomb_n: [60.0, 110.0]                  # Fc [N] (Fc <= Fs is kept)
  stribeck_velocity_m_s: [0.5e-3, 2.0e-3]   # omega_s [m/s]
plant:
  viscous_friction_n_s_per_m: [3500.0, 6500.0]   # Fv +-30 %
  mass_kg: [0.392, 0.588]                        # mass +-20 %
models: [switch, lugre]     # the simulator's friction.model: both, for they disagree on hunting
samples: 100                # plants per model
seed: 0
step_m: [0.1e-3, 2.0e-3]    # each plant after a step of this size, either way
duration_s: 2.0
controller: {}              # controller-node parameters over the case's (robust: its hybrid integrator)
