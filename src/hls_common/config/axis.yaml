# The description of one axis: its plant, friction, compliance, drive, encoder, travel and
# safety envelope, in one file (hls_common.axis). The design node, the simulator, the
# controller's friction feed-forward and `hls commission` take their values from it; a node's
# own parameter of the same quantity (plant.mass_kg on the simulator alone, as a sweep sets
# it) still overrides it for that node. This file is the suite's default axis: Table 1 of the
# paper with the project's friction decisions (src/ballscrew_sim/README.md, "Defaults").
# `hls commission` writes the same format as identified.yaml; a new axis starts from
# src/hls_commission/config/axis_template.yaml.
axis:
  plant:                        # Eq. 1: M y'' + Fv y' = (Kt/R) u, u the motor current [A]
    mass_kg: 0.49               # M, everything that moves with the table, rotor and screw reflected
    torque_constant_n_m_per_a: 0.34    # Kt of the motor
    screw_constant_m_per_rad: 6.37e-4  # R, table travel per motor radian (lead / 2 pi); force per ampere Kt/R
    viscous_friction_n_s_per_m: 5.0e3  # Fv, also the viscous term of the friction law (counted once)
  friction:                     # Tustin friction with the Stribeck effect, Eq. 3
    static_n: 100.0             # Fs, the breakaway force
    coulomb_n: 80.0             # Fc, the sliding level
    stribeck_velocity_m_s: 1.0e-3      # omega_s, where the level falls from Fs to Fc
  compliance:                   # the first resonance: a two-mass table (off: rigid, Eq. 1)
    enabled: false
    motor_mass_kg: 0.2          # rotor and screw inertia reflected to the table, J/R^2; the table is plant.mass_kg minus this
    stiffness_n_per_m: 7.0e5    # axial stiffness between the motor side and the table (screw, nut, bearings)
    damping_n_s_per_m: 10.0     # damping of that stiffness
  drive:                        # the amplifier and its loop
    plugin: simulated           # the Drive plugin hls commission uses (entry-point group hls_controller.drives)
    params_file: ""             # the drive plugin's own parameters ("": its package's defaults)
    control_period_s: 1.0e-4    # the period the drive is read and written at
    current_limit_a: 2.0        # the amplifier's current limit, about 3x the 0.65 A rated current
    current_loop_bandwidth_hz: 0.0     # the current loop as a first-order lag; 0 = ideal
  encoder:
    resolution_m: 1.0e-7        # 0.1 um; 0 = no quantisation
    noise_std_m: 0.0            # Gaussian position noise before quantisation
  travel:                       # the mechanical end stops
    min_m: 0.0
    max_m: 0.1                  # 100 mm stroke
  envelope:                     # what hls commission may do: any breach is 0 A, drive disabled, run stopped
    travel_min_m: 0.005         # the window the table must stay in, inside the travel
    travel_max_m: 0.095
    current_a: 1.8              # largest current commanded, <= drive.current_limit_a
    velocity_m_s: 0.1           # largest speed measured
