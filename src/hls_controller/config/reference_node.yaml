# Parameters of the reference node (node name: reference_node). One source of truth: the
# node declares its parameters with these defaults. Profiles: src/hls_controller/README.md.
/**/reference_node:
  ros__parameters:
    profile: step                 # step | ramp | sine | trapezoid
    initial_position_m: 0.05      # r0, mid stroke; every profile is relative to it
    start_time_s: 0.0             # the profile starts here (r = r0 before)
    amplitude_m: 1.0e-3           # step size, sine amplitude, trapezoid move (signed)
    speed_m_s: 1.0e-4             # ramp speed (signed), trapezoid cruise speed
    frequency_rad_s: 10.0         # sine
    acceleration_m_s2: 0.1        # trapezoid
    duration_s: 0.0               # ramp/sine length before holding; 0 = no end
    # trajectory: publish the whole profile once, as a stamped trajectory_msgs/JointTrajectory
    #   on /ballscrew/reference_trajectory (transient local, absolute sim time: stamp 0),
    #   which the controller evaluates at each measurement stamp (deterministic in lockstep);
    # stream: publish r(t) as a Float64 position on /ballscrew/reference at each /clock tick
    #   or timer period, as below (no velocity reference: that comes with a trajectory).
    output: trajectory
    # Sample spacing on the curved parts (sine, trapezoid acceleration/deceleration); the
    # linear-interpolation error is <= max|r''|*h^2/8 (sine: |A| w^2 h^2/8 = 12.5 nm for
    # 1 mm at 10 rad/s and 1 ms). Linear parts are exact breakpoints.
    trajectory_sample_period_s: 1.0e-3
    # An endless sine (duration_s 0) is published for this long after its start, then held.
    trajectory_horizon_s: 10.0
    # output stream only -- 0: publish on every /clock tick (sim time); > 0: a timer with
    # this period on the node's clock (sim time with use_sim_time, else wall time).
    publish_period_s: 0.0
    # Where a profile may go: the controller's soft limits (controller_node.yaml), inside the
    # stroke, since the controller refuses trajectory points beyond them. A bounded profile
    # leaving this range is refused; an endless ramp holds its end from there on.
    travel_min_m: 0.002           # lowest position of a profile [m]
    travel_max_m: 0.098           # (with travel_min_m) highest position of a profile [m]
    # MoveTo goals from other nodes (hls_interfaces/action/MoveTo, served as <namespace>/move_to
    # in front of the controller: the node publishes each goal's profile as a trajectory;
    # src/hls_controller/README.md, "MoveTo"). Needs output: trajectory.
    move_to:
      enabled: true                 # serve the action
      max_velocity_m_s: 0.01        # profile speed limit of a goal that gives none (0) [m/s]
      max_acceleration_m_s2: 0.5    # profile acceleration limit of a goal that gives none (0) [m/s^2]
      timeout_margin_s: 2.0         # a goal without timeout_s times out after its profile, settle time and this [s]
      fault_timeout_s: 1.0          # no measurement for this long (steady clock) aborts a goal [s]
      feedback_period_s: 0.02       # feedback at most this often, in measurement time (0: every sample) [s]
      limits_node: hls_controller   # the node (in this namespace) whose parameters bound a target
      limit_parameters: [soft_limits.min_m, soft_limits.max_m]   # its lowest and highest position allowed, read at every goal [m] (the controller's soft limits; [travel_min_m, travel_max_m] without them)
      limits_timeout_s: 2.0         # a goal waits this long (steady clock) for them before it is refused [s]
      # Nodes of this axis whose ERROR diagnostic aborts a goal (a fault), and whose leaving
      # the active lifecycle state aborts it too (the drive is disabled).
      watched_nodes: [hls_controller, ballscrew_sim]
