# Settings of `hls commission` (hls_commission.settings): the defaults of the `commission`
# mapping a commissioning file may hold beside its `axis` (hls_common.axis). Units are in
# the names. The walk-through: docs/commissioning.md.
commission:
  # wall: every drive.control_period_s on the wall clock (a real drive, the CANopen one);
  # drive: each period as soon as the last is done, for a drive that advances its plant on
  # each write (simulated): the same numbers, faster than real time.
  clock: wall
  realtime:                     # the stages' loop on the wall clock, as the controller's drive loop runs
    priority: 0                 # 1..99: SCHED_FIFO for the loop's thread, the process's other threads one below (refused without CAP_SYS_NICE: a warning); 0: normal scheduling
    gil_switch_interval_s: 1.0e-4  # Python's thread switch interval meanwhile: the analysis beside the loop and the bus's receive thread hand the GIL back this often
  holding:                      # the stabilising loop every stage runs under (P + low-pass)
    crossover_rad_s: 100.0      # its crossover on the axis file's plant; far below a first resonance
    lowpass_ratio: 3.0          # the low-pass corner over the crossover: rolls the loop off before a resonance
  friction:                     # stage 2: breakaway ramps and constant-velocity passes
    speeds: 10                  # constant-velocity speeds, log-spaced, each passed in both directions
    min_speed_ratio: 1.0        # the slowest speed over the axis file's Stribeck velocity
    max_speed_m_s: 0.0          # the fastest; 0 = what the envelope's speed and a third of its current allow
    settle_s: 0.06              # time after the start of a pass before it is measured
    measure_s: 0.15             # measured part of a pass
    breakaway_repeats: 2        # breakaway ramps per direction
    breakaway_speed_ratio: 1.0  # reference speed of a breakaway ramp over the Stribeck velocity
  frf:                          # stage 3: multisine at the current command during a constant-velocity pass
    period_samples: 2048        # samples of one multisine period (a power of two is fastest)
    periods: 8                  # periods averaged per direction (one more is run first and dropped)
    lines: 100                  # excited frequencies, log-spaced
    min_frequency_hz: 15.0
    max_frequency_fraction: 0.8 # the highest frequency over the Nyquist frequency
    amplitude_a: 0.0            # rms of the multisine; 0 = planned from the friction fit
    speed_m_s: 0.0              # speed of the pass; 0 = planned from the friction fit
    seed: 0                     # random phases of the multisine (the lowest crest factor of 32 draws)
  model:                        # stage 4
    resonance: auto             # auto (a two-mass model where the data show a resonance) | rigid | two_mass
    max_delay_periods: 2        # pure delay of the drive tried, in periods (0 .. this)
  design:                       # stage 5: the paper's weights with the crossover placed for this plant
    preset: case2               # eq9 | case2 | case1 (design_node's weight.preset)
    crossover_rad_s: 0.0        # 0: the preset's crossover on the suite's default axis, lowered until b(P,K) exceeds the nu-gap; > 0: this one, refused if it does not
    min_crossover_rad_s: 150.0  # the automatic crossover is not lowered below this
    min_phase_margin_deg: 30.0  # a design must keep at least this phase margin on the measured FRF
    min_gain_margin_db: 6.0     # and this gain margin
  hybrid_integrator:            # stage 6: the controller's hybrid integrator (no hunting against stiction), chosen on the twin
    enabled: true               # false: the design alone (its integrator always on)
    slowest_ramp_a_per_s: 25.0  # breakaway ramps tried on the twin: this one, then doubled
    ramps: 4                    # how many at most (25, 50, 100, 200 A/s): the first whose twin step settles into ±1 µm is kept
    breakaway_brake_a: 0.05     # counter-command at breakaway [A]; its force must stay below the static friction
  twin_step:                    # the step of the identified axis (the digital twin) under the design
    amplitude_m: 1.0e-3
    duration_s: 1.0
