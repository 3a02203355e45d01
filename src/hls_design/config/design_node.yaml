# Inputs of the H-infinity loop-shaping design (hls_design). One source of truth: the
# design node declares these as ROS parameters with these defaults, and `hls design`
# reads this file (or the one given with --params) with hls_design.params.load_ros_params.
# The plant (plant.mass_kg, plant.torque_constant_n_m_per_a, plant.screw_constant_m_per_rad,
# plant.viscous_friction_n_s_per_m: Eq. 1) comes from the axis file named by axis_file
# (hls_common.axis); those are parameters of this node too, and a value given here wins.
/**/design_node:
  ros__parameters:
    axis_file: ""               # the axis file of the plant (hls_common.axis); "" = the suite's default axis
    plant:
      # both: outputs [y, y'] (Eq. 2, C = I); position: output y only.
      outputs: both
    weight:
      # eq9:   W(s) = (10s+10)/(0.01s+1) * 1/s   (Eq. 9)
      # case2: W(s) = (5s+10)/(0.01s+1) * 1/s    (Section 4.1, Case 2)
      # case1: W(s) = 10/s                       (Section 4.1, Case 1)
      # custom: W(s) = numerator/denominator below (descending powers of s)
      preset: case2
      numerator: [5.0, 10.0]
      denominator: [0.01, 1.0, 0.0]
    # Q^(1/2): n entries = diagonal, n*n entries = full matrix row-major (n = plant outputs).
    q_sqrt: [4000.0, 50.0]
    # gamma = gamma_factor * gamma_min, gamma_min = sqrt(1 + lambda_max(XZ)); must be > 1.
    gamma_factor: 1.1
    # Balanced-truncation order of C_inf (Eq. 19 uses 2).
    reduced_order: 2
    # Control period [s].
    sample_time: 1.0e-4
    discretisation:
      method: tustin            # tustin | zoh
      # One-sample computation delay: none | loop (in the analysis only, the published
      # controller is unchanged) | controller (z^-1 appended to the published controller).
      computation_delay: none
    checks:
      # Fail when the continuous crossover exceeds this fraction of the Nyquist frequency
      # pi/sample_time (0.2: at least 10 samples per crossover period).
      max_crossover_fraction: 0.2
    # Two-degree-of-freedom loop shaping (hls_design.two_dof; Skogestad & Postlethwaite
    # 9.4.3): a prefilter designed with the feedback so that the step follows a reference
    # model. Off: the paper's 1-DOF design. On: the controller takes the inputs
    # [position_error_m, velocity_error_m_s, reference_m, reference_velocity_m_s].
    two_dof:
      enabled: false               # true: the 2-DOF design (the controller takes 4 inputs)
      rho: 2.0                     # weight of model matching against robustness, >= 0
      reference_model:             # T_ref = wn^2/(s^2 + 2 zeta wn s + wn^2), or 1/(tau s + 1)
        natural_frequency_rad_s: 300.0   # about 20 ms to 2 %, 1 A for 1 mm (within the 2 A limit)
        damping: 1.0                     # critically damped: no overshoot
        time_constant_s: 0.0             # > 0: the first-order model instead
      reduced_order: 6             # states kept of K = [K1 K2] (order 6: no truncation; 4 leaves
                                   # the step stuck 14 µm short by friction)
