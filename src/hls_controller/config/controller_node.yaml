# Parameters of the controller node (node name: hls_controller).
# One source of truth: the node declares its parameters with these defaults and offline
# code reads this file (hls_controller.controller_config.default_params). Units are in the
# names. The rules behind the options: src/hls_controller/README.md, "Controller runtime".
/**/hls_controller:
  ros__parameters:
    axis_file: ""                   # the axis file of the feed-forward's friction (hls_common.axis); "" = the suite's default axis. Fixed once the node runs.
    # Where the gains come from:
    #   design_node  GetParameters on <design_node_name> at start and on every new
    #                design_revision announced on /parameter_events (default)
    #   parameters   controller.a/b/c/d/n_states/n_inputs/n_outputs/sample_time, row-major,
    #                given in an extra params file or with -p (no defaults here); the same
    #                names and layout the design node serves
    #   design_json  controller_discrete of a design file written by `hls design --json`
    #   pid          the PID baseline tuned by the pid.* rule below
    gains_source: design_node
    # Configure at start and activate with the first gains (ros2 run); false: a lifecycle
    # manager (hls run, the launch file) drives the transitions. Fixed once the node runs.
    autostart: true
    # The controller's period Ts [s]: the simulator's (or drive's) control_period_s. Gains
    # discretised for another sample time are refused from any source (0 A without gains),
    # and measurement stamps that do not come every Ts raise an ERROR diagnostic.
    # Fixed once the node runs.
    control_period_s: 1.0e-4
    design_node_name: design_node   # gains_source design_node or pid: the design node, resolved in this node's namespace
    design_json_path: ""            # gains_source design_json: the file `hls design --json` wrote
    gains_retry_period_s: 0.5       # wall period of retries while the gains are missing
    bumpless: true                  # bumpless transfer when the gains change while running
    current_limit_a: 2.0            # symmetric command limit [A] (the sim's default limit)
    # observer: x+ = A x + B e + L (u_sat - u); none: no anti-windup (for comparison)
    anti_windup: observer
    # Controller modes slower than this are moved to -bandwidth while saturated.
    anti_windup_bandwidth_rad_s: 300.0
    # References (topic names relative to the node's namespace, default /ballscrew): a Float64
    # position on reference, or a stamped trajectory_msgs/JointTrajectory (joint ballscrew,
    # positions and velocities, transient local) on reference_trajectory, evaluated at each
    # measurement stamp; the later kind replaces the other. No parameters of its own: it is
    # validated against the travel below.
    # Use the trajectory's velocity in the velocity error (else it is -y_vel; a Float64
    # reference has no velocity).
    use_reference_velocity: true
    travel_min_m: 0.0               # the stroke [min, max]: the soft limits must lie inside it
    travel_max_m: 0.1               # (with travel_min_m) the stroke's upper end
    # Software position limits inside the stroke (and inside the drive's own, docs/safety.md):
    # references and trajectory points beyond them are refused (with soft_limits.enabled false,
    # those beyond the stroke), and near them a command that pushes outward is cut to what stops
    # the table before the limit at the current limit's deceleration.
    soft_limits:
      enabled: true
      min_m: 0.002                  # lower soft limit
      max_m: 0.098                  # upper soft limit
      # Kt/(R M) of the axis: the table's acceleration per ampere; times current_limit_a it is
      # the braking deceleration (the paper's table: 0.34/(6.37e-4 x 0.49)).
      acceleration_per_ampere_m_s2_per_a: 1089.3
    # Another publisher on current_command (docs/safety.md): seen within refuse_within_s of this
    # controller's start (its configure, or its first matched drive), this controller came second
    # and withdraws (no publisher, back to unconfigured, an ERROR naming the other); seen later,
    # the other is an intruder: the drive applies 0 A, so this controller holds 0 A, reports it
    # and resumes bumplessly when it is gone.
    command_claim:
      refuse_within_s: 3.0
      check_period_s: 0.1           # wall period of the look at current_command's and the references' publishers
    # Real time only (disabled with use_sim_time): 0 A and an error after this long
    # without a measurement (wall clock); 0 disables.
    watchdog_timeout_s: 0.05
    diagnostics_period_s: 1.0       # wall period of /diagnostics
    executor: events                # events (rclpy.experimental.EventsExecutor) | single_threaded
    realtime_priority: 0            # real time only (no use_sim_time): 1..99 runs the process under
                                    # SCHED_FIFO (needs CAP_SYS_NICE or an rtprio limit); 0 = normal
    loop_qos: auto                  # measurement subscription: reliable (every sample; lockstep) |
                                    # latest (best effort, depth 1: lost samples skipped, only the
                                    # newest answered; real time) | auto (reliable under use_sim_time)
    observation_batch_steps: 1      # 1: controller_state every update; N = 2..10000: the same samples
                                    # every N updates as one controller_state_batch (ObservationBatch),
                                    # off the loop's path; the bag reader reads either (read-only after start)
    # The loop in this process with a drive (docs/ros2.md, drive_10khz.yaml), as
    # ros2_control's controller manager runs its hardware: read -> update -> write every
    # control_period_s in a thread of this node, under realtime_priority, with no message on
    # the loop's path. Fixed once the node runs.
    drive:
      # "": no loop of its own, measurements come from joint_states (a simulator or drive
      # node). Else a drive plugin of the entry-point group hls_controller.drives:
      # simulated (ballscrew_sim's plant in this process; the controller does not import it),
      # canopen_cia402 (hls_canopen: a CiA 402 servo drive over CANopen). A drive fault stops
      # the loop at 0 A until ~/fault_reset.
      # The loop runs on the wall clock: refused with use_sim_time.
      plugin: ""
      params_file: ""               # the drive's own parameters ("": its package's; simulated: a ballscrew_sim params file)
      # Run each period compiled, off the interpreter, when the drive offers C functions for
      # its read and write (simulated does): no Python thread of the node can delay it. The
      # first period after a change of gains or references runs in Python. false: every
      # period in Python (which misses more periods at 10 kHz: docs/benchmarks.md).
      compiled: true
      # Wall period of loop_samples (hls_interfaces/LoopSamples), each with every period since the
      # last [s]. Every wake-up of the executor thread costs the loop periods (it takes the
      # interpreter): at 10 kHz, 0.01 s missed 4 % of the periods, 0.1 s 0.1-0.2 %.
      publish_period_s: 0.1
      buffer_s: 1.0                 # periods kept for loop_samples [s]; a publisher further behind loses the oldest (counted)
      wake_ahead_s: 0.0             # spin, not sleep, this long before each period [s]: lower latency for that much CPU
      # Python's thread switch interval while the loop runs [s]. Python's 5 ms is the default:
      # 20 us let the executor thread switch the loop's thread out in mid-period, and missed
      # more periods in A/B runs of `python -m bench drive`.
      gil_switch_interval_s: 5.0e-3
    # Model-based friction feed-forward, off by default. Its friction and force per ampere
    # (feedforward.static_n, coulomb_n, stribeck_velocity_m_s, torque_constant_n_m_per_a,
    # screw_constant_m_per_rad) come from the axis file named by axis_file (hls_common.axis,
    # e.g. the identified.yaml of hls commission); a value given here wins.
    feedforward:
      enabled: false
      velocity_threshold_m_s: 1.0e-6    # |r_vel| above this: Tustin force at r_vel
      error_band_m: 2.0e-6              # at rest: Fc*sgn(e) only while |e| > band
      gain: 1.0                         # scale of the whole term, 0..2
    # Integral action that does not hunt against stiction (hls_controller.hybrid_integrator;
    # off: the paper's linear controller). W's integrator, found as the eigenvalue 1 of the
    # controller, is held in position, reset when the error changes sign, ramped toward
    # breakaway at standstill outside the window, and braked for one period when the table
    # breaks away. Switching it on or off while running is bumpless. The robust case turns it on.
    hybrid_integrator:
      enabled: false
      in_position_window_m: 0.8e-6   # at standstill within |e| <= this, the integrator is held
      release_window_m: 0.9e-6       # a held integrator runs again once |e| > this (> the window: hysteresis)
      standstill_time_s: 5.0e-4      # the encoder still this long counts as standstill
      standstill_band_m: 5.0e-8      # encoder changes within this band count as still (half a count; more with noise)
      reset_on_zero_crossing: true   # the integrator to its zero-force value when e changes sign at rest
      breakaway_ramp_a_per_s: 375.0  # at standstill outside the window the command ramps at this rate [A/s] (0: no ramp)
      breakaway_brake_a: 0.15        # counter-command for the period after breakaway [A] (0: none); keep its force below the lowest Fs
      breakaway_step_m: 2.5e-7       # the encoder moving more than this in one period after the ramp is a breakaway (not pre-sliding creep)
      holdoff_s: 0.025               # after a jump of the reference the ramp waits this long (a 2-DOF reference model still moves)
      tracking: true                 # ramp and brake while the reference moves too
    pid:                            # baseline, used with gains_source: pid
      # 0: the crossover of the design served by design_node (analysis.crossover_rad_s);
      # > 0: this crossover with the nominal plant of hls_design's default file, tuned at
      # control_period_s (no design node needed).
      crossover_rad_s: 0.0
      phase_margin_deg: 65.0        # at the crossover, half-sample delay included
      integral_ratio: 0.2           # integral corner = ratio * crossover
      filter_ratio: 5.0             # derivative filter corner = ratio * crossover
      include_sample_delay: true    # the phase margin counts the half-sample delay of the sampled loop
