# A new axis for `hls commission --params my_axis.yaml --out DIR` (docs/commissioning.md).
# Copy it, fill in what the datasheets say, leave the guesses: commissioning measures them.
# The format is the axis file's (hls_common.axis; the comments of its config/axis.yaml
# describe every field); a field left out is the suite's default axis's.
axis:
  plant:
    torque_constant_n_m_per_a: 0.34   # DATASHEET: the motor's Kt
    screw_constant_m_per_rad: 6.37e-4 # DATASHEET: screw lead / (2 pi)
    mass_kg: 0.49               # GUESS: everything that moves, rotor and screw reflected (J/R^2)
    viscous_friction_n_s_per_m: 5.0e3  # GUESS: it sets the holding loop's gain; a factor of 2 is fine
  friction:                     # GUESSES: they size the breakaway ramps and the passes
    static_n: 100.0
    coulomb_n: 80.0
    stribeck_velocity_m_s: 1.0e-3
  drive:
    plugin: simulated           # YOUR DRIVE: its plugin name (hls_controller.drives), e.g. canopen_cia402
    params_file: ""             # YOUR DRIVE: its own parameters file
    control_period_s: 1.0e-4    # the period the drive is read and written at
    current_limit_a: 2.0        # the amplifier's limit
    current_loop_bandwidth_hz: 0.0     # the drive's current loop, if known (0 = ideal)
  travel:                       # the mechanical end stops
    min_m: 0.0
    max_m: 0.1
  envelope:                     # SAFETY: what commissioning may do; any breach is 0 A, disabled, stopped
    travel_min_m: 0.005         # the window, with room to brake before the stops
    travel_max_m: 0.095
    current_a: 1.8
    velocity_m_s: 0.1
commission:
  clock: wall                   # real time; `drive` only for a simulated drive
