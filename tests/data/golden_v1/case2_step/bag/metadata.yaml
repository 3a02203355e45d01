rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    hls.design: '{"schema": "hls_design.DesignResult/1", "inputs": {"plant.torque_constant_n_m_per_a":
      0.34, "plant.viscous_friction_n_s_per_m": 5000.0, "plant.mass_kg": 0.49, "plant.screw_lead_m_per_rad":
      0.000637, "plant.outputs": "both", "weight.preset": "case2", "weight.numerator":
      [5.0, 10.0], "weight.denominator": [0.01, 1.0, 0.0], "q_sqrt": [4000.0, 0.0,
      0.0, 50.0], "gamma_factor": 1.1, "reduced_order": 2, "sample_time": 0.0001,
      "discretisation.method": "tustin", "discretisation.computation_delay": "none",
      "checks.max_crossover_fraction": 0.2}, "plant": {"a": [[0.0, 1.0], [0.0, -10204.081632653062]],
      "b": [[0.0], [1089.2897190273284]], "c": [[1.0, 0.0], [0.0, 1.0]], "d": [[0.0],
      [0.0]], "outputs": ["position_m", "velocity_m_s"], "force_per_ampere_n_per_a":
      533.7519623233909}, "weight": {"preset": "case2", "numerator": [5.0, 10.0],
      "denominator": [0.01, 1.0, 0.0]}, "q_sqrt": [[4000.0, 0.0], [0.0, 50.0]], "shaped_plant":
      {"a": [[0.0, 1.0, 0.0, 0.0], [0.0, -10204.081632653062, 1089289.7190273283,
      544644.8595136642], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -0.0, -100.0]], "b": [[0.0],
      [0.0], [0.0], [1.0]], "c": [[4000.0, 0.0, 0.0, 0.0], [0.0, 50.0, 0.0, 0.0]],
      "d": [[0.0], [0.0]]}, "gamma_min": 1.636067309630437, "gamma": 1.7996740405934808,
      "gamma_factor": 1.1, "ncf_margin": 0.5568424302811273, "ncf_margin_bound": 0.555656178532324,
      "ncf_margin_reduced": 0.5269127998235813, "riccati_residual_x": 2.3866497580911153e-14,
      "riccati_residual_z": 5.835811077358088e-15, "state_feedback_f": [[-3999.9999999999663,
      -5.590499325850642, -4939.410410414578, -2371.750849236043]], "observer_gain_h":
      [[-0.0720159257806331, -0.2415700344455653], [-19.325602755645214, -217.11318938475932],
      [-0.0013539249781815198, -0.004848995700300479], [-0.415922693039267, -4.750577446867433]],
      "controller_infinity": {"a": [[-288.0637031225324, -11.078501722278265, 0.0,
      0.0], [-77302.41102258085, -21059.741101891028, 1089289.7190273283, 544644.8595136642],
      [-5.415699912726079, -0.24244978501502396, 0.0, 1.0], [-5663.690772157034, -243.11937166922226,
      -4939.410410414578, -2471.750849236043]], "b": [[-0.0720159257806331, -0.2415700344455653],
      [-19.325602755645214, -217.11318938475932], [-0.0013539249781815198, -0.004848995700300479],
      [-0.415922693039267, -4.750577446867433]], "c": [[3999.9999999999663, 5.590499325850642,
      4939.410410414578, 2371.750849236043]], "d": [[-0.0, -0.0]]}, "controller_infinity_reduced":
      {"a": [[-302.01645228718417, -2069.3259949620274], [-1773.2502937444056, -16477.14394234548]],
      "b": [[-11.332510747450874, -23.126804083620964], [-10.033482386290741, -116.23730921855714]],
      "c": [[25.754123300226674, 116.66954539710214]], "d": [[-0.0, -0.0]]}, "hankel_singular_values":
      [1.098077376149987, 0.4130504312760427, 0.048993992042561316, 0.0006187908522196541],
      "full_order": 4, "reduced_order": 2, "reduction_error_bound": 0.09922556578956195,
      "controller_continuous": {"a": [[-302.01645228718417, -2069.3259949620274, 0.0,
      0.0], [-1773.2502937444056, -16477.14394234548, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
      [-25.754123300226674, -116.66954539710214, -0.0, -100.0]], "b": [[-45330.04298980349,
      -1156.3402041810482], [-40133.929545162966, -5811.865460927857], [0.0, 0.0],
      [0.0, 0.0]], "c": [[0.0, 0.0, 1000.0, 500.0]], "d": [[0.0, 0.0]], "inputs":
      ["position_error_m", "velocity_error_m_s"], "outputs": ["current_a"]}, "controller_discrete":
      {"a": [[0.9800587245216636, -0.11232751655886831, 0.0, 0.0], [-0.09625588342219996,
      0.10203761745357703, 0.0, 0.0], [-9.8916782020786e-08, -3.126401271824604e-07,
      1.0, 9.950248756218906e-05], [-0.00197833564041572, -0.006252802543649207, 0.0,
      0.9900497512437813]], "b": [[-4.2624001234672875, -0.08183945480017789], [-1.993290838072564,
      -0.31467949088158087], [8.515689409373452e-07, 9.657019043953409e-08], [0.017031378818746903,
      0.0019314038087906817]], "c": [[-0.4946333684949404, -1.563356955975893, 1000.0,
      497.56218905472645]], "d": [[4.258270489157195, 0.4828992372928902]], "dt":
      0.0001, "method": "tustin", "computation_delay": "none", "inputs": ["position_error_m",
      "velocity_error_m_s"], "outputs": ["current_a"]}, "controller_poles": [[0.0,
      0.0], [-78.25537763028842, 0.0], [-100.0, 0.0], [-16700.905017002377, 0.0]],
      "crossover_rad_s": 2193.871720690271, "phase_margin_deg": 69.36413817880879,
      "gain_margin_db": 21.452137188922762, "continuous_margins": {"crossover_rad_s":
      2193.871720690271, "phase_margin_deg": 69.36413817880879, "gain_margin_db":
      21.452137188922762, "lower_gain_margin_db": null, "phase_crossover_rad_s": 13014.145908505227,
      "gain_crossovers_rad_s": [2193.871720690271], "phase_crossovers_rad_s": [13014.145908505227]},
      "discrete_crossover_rad_s": 2189.52485302145, "discrete_phase_margin_deg": 62.05013453873556,
      "discrete_gain_margin_db": 13.938863827200393, "discrete_margins": {"crossover_rad_s":
      2189.52485302145, "phase_margin_deg": 62.05013453873556, "gain_margin_db": 13.938863827200393,
      "lower_gain_margin_db": null, "phase_crossover_rad_s": 7800.70135859364, "gain_crossovers_rad_s":
      [2189.52485302145], "phase_crossovers_rad_s": [7800.70135859364, 31415.92653589793]},
      "continuous_closed_loop_poles": [[-2.001059869987988, 0.0], [-108.30635692612645,
      -37.377046848134185], [-108.30635692612645, 37.377046848134185], [-3931.226612044497,
      -2115.7477868647698], [-3931.226612044497, 2115.7477868647698], [-19002.17502947448,
      0.0]], "discrete_closed_loop_poles": [[-0.00082951042913147, 0.0], [0.7111029804121145,
      -0.21462098023991413], [0.7111029804121145, 0.21462098023991413], [0.9892159185800474,
      -0.0036812055960130656], [0.9892159185800474, 0.0036812055960130656], [0.9997999140427545,
      0.0]], "discrete_closed_loop_max_abs_pole": 0.9997999140427545, "discrete_closed_loop_stable":
      true, "delay_samples_in_analysis": 0, "nyquist_rad_s": 31415.92653589793, "max_crossover_rad_s":
      6283.185307179586, "design_time_s": 0.021878092999941146, "design_revision":
      1}'
    hls.recorder: '{"bag_path": "/work/main/tests/data/golden/case2_step/bag", "config":
      {"bag_path": "/work/main/tests/data/golden/case2_step/bag", "chunk_size_bytes":
      262144, "diagnostics_period_s": 0.2, "discovery_period_s": 0.2, "drain_idle_s":
      0.3, "drain_timeout_s": 5.0, "exclude_regex": "", "executor": "events", "flush_period_s":
      0.5, "include_regex": ".*", "queue_depth": 10000, "storage": "mcap"}, "skipped":
      {}, "timestamps": "node clock at receipt (sim time under use_sim_time); header
      stamps are the precise sample times", "topics": {"/ballscrew/controller_state":
      {"definition": "typestore", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "std_msgs/msg/Float64MultiArray"}, "/ballscrew/current_command":
      {"definition": "typestore", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "std_msgs/msg/Float64"}, "/ballscrew/joint_states": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "sensor_msgs/msg/JointState"}, "/ballscrew/reference": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "std_msgs/msg/Float64"}, "/ballscrew/reference_trajectory": {"definition":
      "typestore", "depth": "10000", "durability": "transient_local", "reliability":
      "reliable", "type": "trajectory_msgs/msg/JointTrajectory"}, "/ballscrew/reference_velocity":
      {"definition": "typestore", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "std_msgs/msg/Float64"}, "/ballscrew/true_state": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "sensor_msgs/msg/JointState"}, "/clock": {"definition": "typestore",
      "depth": "10000", "durability": "volatile", "reliability": "reliable", "type":
      "rosgraph_msgs/msg/Clock"}, "/diagnostics": {"definition": "typestore", "depth":
      "10000", "durability": "volatile", "reliability": "reliable", "type": "diagnostic_msgs/msg/DiagnosticArray"},
      "/hls/controller": {"definition": "typestore", "depth": "10000", "durability":
      "transient_local", "reliability": "reliable", "type": "std_msgs/msg/String"},
      "/hls/design": {"definition": "typestore", "depth": "10000", "durability": "transient_local",
      "reliability": "reliable", "type": "std_msgs/msg/String"}, "/parameter_events":
      {"definition": "typestore", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "rcl_interfaces/msg/ParameterEvent"}, "/rosout": {"definition":
      "typestore", "depth": "10000", "durability": "transient_local", "reliability":
      "reliable", "type": "rcl_interfaces/msg/Log"}}, "use_sim_time": true}'
  duration:
    nanoseconds: 249900000
  files:
  - duration:
      nanoseconds: 249900000
    message_count: 12653
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 12653
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 126
    topic_metadata:
      name: /diagnostics
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: diagnostic_msgs/msg/DiagnosticArray
      type_description_hash: 
        RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
  - message_count: 0
    topic_metadata:
      name: /parameter_events
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rcl_interfaces/msg/ParameterEvent
      type_description_hash: 
        RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204
  - message_count: 24
    topic_metadata:
      name: /rosout
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 0
          sec: 10
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 0
          sec: 10
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 0
          sec: 10
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rcl_interfaces/msg/Log
      type_description_hash: 
        RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac
  - message_count: 2500
    topic_metadata:
      name: /ballscrew/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 2500
    topic_metadata:
      name: /ballscrew/true_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 2500
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 1
    topic_metadata:
      name: /hls/design
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 2500
    topic_metadata:
      name: /ballscrew/controller_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 2500
    topic_metadata:
      name: /ballscrew/current_command
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 0
    topic_metadata:
      name: /ballscrew/reference
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 1
    topic_metadata:
      name: /ballscrew/reference_trajectory
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: trajectory_msgs/msg/JointTrajectory
      type_description_hash: 
        RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e
  - message_count: 0
    topic_metadata:
      name: /ballscrew/reference_velocity
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  - message_count: 1
    topic_metadata:
      name: /hls/controller
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  version: 9
