# hls commission against the simulated CiA 402 drive over CANopen (docs/commissioning.md,
# "On a CANopen drive"): the suite's default axis behind ballscrew_sim's cia402_drive, which
# serves its bus on ws://127.0.0.1:54701/ (hls_bringup's canopen_1khz.yaml). The axis is the
# template's (src/hls_commission/config/axis_template.yaml) with the drive below.
axis:
  drive:
    plugin: canopen_cia402
    params_file: "package://hls_bringup/config/canopen_1khz.yaml"   # its /**/canopen_cia402 section
    control_period_s: 4.0e-3   # a SYNC every 4 ms: what the bridge between processes carries
commission:
  clock: wall
  realtime:
    priority: 50               # as the controller's drive loop in canopen_1khz.yaml
  frf:
    period_samples: 512        # 2 s per multisine period at 4 ms
    periods: 4
  design:
    min_crossover_rad_s: 30.0  # at 4 ms the crossover stays below a fifth of Nyquist (157 rad/s)
