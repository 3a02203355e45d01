# `hls tune` of docs/tuning.md: a 2-DOF design for the worst case of friction
# and payload. Over Fs 80-160 N, Fc 60-120 N, omega_s 0.5-2 mm/s and mass +-20 % (the corners,
# and Fs >= Fc as the Tustin model needs), minimise the worst ramp tracking error with the
# worst step overshoot at most 0.5 %, within the paper's robustness constraints.
#   hls tune src/hls_bringup/config/tune_2dof_worst_case.yaml --out runs/tune_2dof
base: {case: case2_2dof}
scenarios: [step, ramp]
parameters:
  weight.gain: {loguniform: [2.0, 20.0]}          # k of W = k (s + z) / (s (tau s + 1))
  weight.zero_rad_s: {loguniform: [0.5, 20.0]}    # z [rad/s]
  weight.rolloff_s: {loguniform: [0.002, 0.05]}   # tau [s]
  q_sqrt[0]: {loguniform: [1000.0, 10000.0]}      # position weight of Q^1/2
  q_sqrt[1]: {loguniform: [10.0, 200.0]}          # velocity weight of Q^1/2
  gamma_factor: {uniform: [1.02, 1.5]}
  two_dof.rho: {uniform: [0.5, 4.0]}
  two_dof.reference_model.natural_frequency_rad_s: {loguniform: [100.0, 600.0]}
uncertainty:
  grid:
    ballscrew_sim.friction.static_n: [80.0, 120.0, 160.0]
    ballscrew_sim.friction.coulomb_n: [60.0, 90.0, 120.0]
    ballscrew_sim.friction.stribeck_velocity_m_s: [0.5e-3, 2.0e-3]
    ballscrew_sim.plant.mass_kg: [0.392, 0.588]     # 0.49 kg +-20 %
  drop_refused_plants: true                         # Fc > Fs is no Tustin friction
objective:
  - {scenario: ramp, metric: tracking_error_p2p_m, scale: 1.0e-6}   # [µm]
  - {scenario: step, metric: overshoot_pct, weight: 2.0}            # [%]
constraints:
  phase_margin_deg: {min: 45.0}
  gain_margin_db: {min: 6.0}
  ncf_margin: {min: 0.3}
  crossover_fraction_of_nyquist: {max: 0.2}
  discrete_closed_loop_stable: true
  peak_current_a: {max: 2.0}                        # the controller's current_limit_a
  step.overshoot_pct: {max: 0.5}
budget: {trials: 150, seed: 0, startup_trials: 24}
baselines: [case1, case2, pid, case2_2dof]
