# Parameters of the ball-screw simulator node (node name: ballscrew_sim).
# This file is the single source of truth of the simulator's settings: the node declares its
# parameters with these defaults, and `hls openloop/identify` read the same file. The axis
# itself (plant, friction, compliance, current limit and loop, encoder, travel) comes from
# the axis file named by axis_file (hls_common.axis; its fields are parameters of this node
# too: plant.mass_kg, friction.static_n, ..., and a value given here or with -p wins).
# Units are in the names. Justification of the friction defaults: src/ballscrew_sim/README.md.
/**/ballscrew_sim:
  ros__parameters:
    axis_file: ""               # the axis file (hls_common.axis); "" = the suite's default axis (read-only after start)
    mode: lockstep              # lockstep | realtime (read-only after start)
    control_period_s: 1.0e-4    # Ts; measurement k at t_k = k*Ts (read-only after start)
    substeps: 10                # integration sub-steps per control period (h = Ts/substeps <= M/Fv)
    autostart: true             # configure and activate at start (ros2 run); false: a lifecycle
                                # manager (hls run, the launch file) drives the transitions
    start_paused: false         # wait for ~/pause(false) before the first measurement
    stop_time_s: 0.0            # 0 = run forever; else stop after round(stop_time_s/Ts) steps
    lockstep_timeout_s: 1.0     # wall time without a command before a timeout is reported
    lockstep_republish: true    # re-publish the pending measurement at a timeout (late controller);
                                # safe: a command carries the stamp it answers, so a second answer
                                # to the same measurement is not applied (stale_commands)
    command_timeout_s: 0.05     # real time: no valid command for this long -> apply 0 A (0: hold);
                                # also the oldest measurement a command may answer
    command_window: 10          # a command applies only if it answers one of the last N measurements
                                # (stamp rule, both modes); stale, future and foreign stamps are refused
    command_claim:              # only the configured controller moves the axis (docs/safety.md)
      controller: hls_controller  # the node whose publisher holds the claim on current_command
                                  # (relative: resolved in this node's namespace)
      on_intruder: zero_current   # another publisher on current_command: zero_current (0 A until it
                                  # is gone) | report_only (apply the commands, report the fault)
      check_period_s: 0.1         # wall period of the look at the publishers (and at every change)
    soft_limits:                # software position limits inside the stroke, as a drive's 0x607D
      enabled: true
      min_m: 0.001              # near a limit an outward command is cut to what stops the table before
      max_m: 0.099              # it at the current limit's deceleration
    diagnostics_period_s: 1.0   # wall period of /diagnostics
    publish_clock: true         # lockstep: publish /clock (sim time); a graph of several axes has
                                # one clock owner, the first axis (hls run --axes sets it)
    observation_batch_steps: 1  # 1: true_state every step; N = 2..10000: the same samples every N
                                # steps as one true_state_batch (ObservationBatch), off the loop's
                                # path; the bag reader reads either (read-only after start)
    executor: events            # events (rclpy.experimental.EventsExecutor) | single_threaded
    realtime_priority: 0        # real time only: 1..99 runs the process under SCHED_FIFO (needs
                                # CAP_SYS_NICE or an rtprio limit); 0 = normal scheduling
    loop_qos: auto              # command subscription: reliable (every command; lockstep) | latest
                                # (best effort, depth 1: a lost command is skipped, the newest
                                # applied; real time) | auto (reliable in lockstep)
    plant:                      # the rest of the plant comes from the axis file
      initial_position_m: 0.05            # mid stroke
    friction:                   # the rest of the friction (Fs, Fc, omega_s) comes from the axis file
      # switch: stuck exactly while |F| <= Fs (events); lugre: LuGre's bristles, which bend
      # before the table slides (pre-sliding of about Fs/sigma0), with the same Stribeck curve
      # (lugre: the rigid table with an ideal current loop only)
      model: switch
      lugre_stiffness_n_per_m: 1.0e8      # sigma0 (lugre): 1 um of pre-sliding at 100 N
      lugre_damping_n_s_per_m: 1.0e4      # sigma1 (lugre): the pre-sliding mode about critically damped with Fv
    encoder:
      velocity_source: encoder  # encoder (differenced counts) | ideal (true velocity)
      noise_seed: 0             # numpy default_rng seed; one draw per measurement
