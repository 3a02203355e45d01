# The axis the commissioning walk-through identifies (docs/commissioning.md): a table whose
# screw is compliant enough for a first resonance near 250 Hz, with its own friction. The
# `simulated` drive simulates it (drive.params_file of commission_resonant_table.yaml).
axis:
  plant: {mass_kg: 0.55, viscous_friction_n_s_per_m: 4200.0}
  friction: {static_n: 118.0, coulomb_n: 92.0, stribeck_velocity_m_s: 1.2e-3}
  compliance: {enabled: true, motor_mass_kg: 0.2, stiffness_n_per_m: 5.0e5, damping_n_s_per_m: 25.0}
  encoder: {resolution_m: 1.0e-7, noise_std_m: 2.0e-8}
