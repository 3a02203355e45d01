rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    hls.design: '{"schema": "hls_design.DesignResult/1", "inputs": {"plant.torque_constant_n_m_per_a":
      0.34, "plant.viscous_friction_n_s_per_m": 5000.0, "plant.mass_kg": 0.49, "plant.screw_lead_m_per_rad":
      0.000637, "plant.outputs": "both", "weight.preset": "case1", "weight.numerator":
      [10.0], "weight.denominator": [1.0, 0.0], "q_sqrt": [4000.0, 0.0, 0.0, 50.0],
      "gamma_factor": 1.1, "reduced_order": 2, "sample_time": 0.0001, "discretisation.method":
      "tustin", "discretisation.computation_delay": "none", "checks.max_crossover_fraction":
      0.2}, "plant": {"a": [[0.0, 1.0], [0.0, -10204.081632653062]], "b": [[0.0],
      [1089.2897190273284]], "c": [[1.0, 0.0], [0.0, 1.0]], "d": [[0.0], [0.0]], "outputs":
      ["position_m", "velocity_m_s"], "force_per_ampere_n_per_a": 533.7519623233909},
      "weight": {"preset": "case1", "numerator": [10.0], "denominator": [1.0, 0.0]},
      "q_sqrt": [[4000.0, 0.0], [0.0, 50.0]], "shaped_plant": {"a": [[0.0, 1.0, 0.0],
      [0.0, -10204.081632653062, 10892.897190273285], [0.0, 0.0, -0.0]], "b": [[0.0],
      [0.0], [1.0]], "c": [[4000.0, 0.0, 0.0], [0.0, 50.0, 0.0]], "d": [[0.0], [0.0]]},
      "gamma_min": 2.2808400206477257, "gamma": 2.5089240227124985, "gamma_factor":
      1.1, "ncf_margin": 0.4017960404074085, "ncf_margin_bound": 0.3985772350805824,
      "ncf_margin_reduced": 0.40179107418541504, "riccati_residual_x": 1.6373191022228144e-14,
      "riccati_residual_z": 4.1036207596109857e-13, "state_feedback_f": [[-3999.999999999933,
      -0.5214034187839849, -106.57948991690387]], "observer_gain_h": [[-0.07800770126577052,
      -0.05746286842867461], [-4.59702947429397, -4.167820340836367], [-4.32074863814712,
      -3.919434361403567]], "controller_infinity": {"a": [[-312.0308050630821, -1.8731434214337304,
      0.0], [-18388.11789717588, -10412.47264969488, 10892.897190273285], [-21282.994552588414,
      -196.49312148896234, -106.57948991690387]], "b": [[-0.07800770126577052, -0.05746286842867461],
      [-4.59702947429397, -4.167820340836367], [-4.32074863814712, -3.919434361403567]],
      "c": [[3999.999999999933, 0.5214034187839849, 106.57948991690387]], "d": [[-0.0,
      -0.0]]}, "controller_infinity_reduced": {"a": [[-617.1914040702811, 229.4105382293902],
      [-207.81281604873024, -14.29769932999691]], "b": [[24.323573496457012, 20.70075071434535],
      [0.5007987751231958, 3.3253863737085596]], "c": [[-31.93990149914394, 3.362884765734809]],
      "d": [[-0.0, -0.0]]}, "hankel_singular_values": [0.8264513253483756, 0.39548299648059215,
      1.802265219087086e-05], "full_order": 3, "reduced_order": 2, "reduction_error_bound":
      3.604530438174172e-05, "controller_continuous": {"a": [[-617.1914040702811,
      229.4105382293902, 0.0], [-207.81281604873024, -14.29769932999691, 0.0], [31.93990149914394,
      -3.362884765734809, -0.0]], "b": [[97294.29398582804, 1035.0375357172675], [2003.1951004927832,
      166.26931868542798], [0.0, 0.0]], "c": [[0.0, 0.0, 10.0]], "d": [[0.0, 0.0]],
      "inputs": ["position_error_m", "velocity_error_m_s"], "outputs": ["current_a"]},
      "controller_discrete": {"a": [[0.9399043412811652, 0.022235828892549193, 0.0],
      [-0.02014244966688447, 0.9983403719991414, 0.0], [0.0031014045157705737, -0.00030049891045844524,
      1.0]], "b": [[9.439308299424338, 0.1005785472523628], [0.10216601114105024,
      0.015570725034368038], [0.015057350239061155, 0.00015800531690789705]], "c":
      [[0.015507022578852867, -0.0015024945522922261, 10.0]], "d": [[0.07528675119530577,
      0.0007900265845394853]], "dt": 0.0001, "method": "tustin", "computation_delay":
      "none", "inputs": ["position_error_m", "velocity_error_m_s"], "outputs": ["current_a"]},
      "controller_poles": [[-0.0, 0.0], [-107.90866735106476, 0.0], [-523.5804360492133,
      0.0]], "crossover_rad_s": 79.33702786670116, "phase_margin_deg": 55.86812964292534,
      "gain_margin_db": 43.241029613126585, "continuous_margins": {"crossover_rad_s":
      79.33702786670116, "phase_margin_deg": 55.86812964292534, "gain_margin_db":
      43.241029613126585, "lower_gain_margin_db": null, "phase_crossover_rad_s": 2189.5967695074078,
      "gain_crossovers_rad_s": [79.33702786670116], "phase_crossovers_rad_s": [2189.5967695074078]},
      "discrete_crossover_rad_s": 79.35415973363911, "discrete_phase_margin_deg":
      55.624239500247825, "discrete_gain_margin_db": 39.067660466244185, "discrete_margins":
      {"crossover_rad_s": 79.35415973363911, "phase_margin_deg": 55.624239500247825,
      "gain_margin_db": 39.067660466244185, "lower_gain_margin_db": null, "phase_crossover_rad_s":
      1712.8976127071842, "gain_crossovers_rad_s": [79.35415973363911], "phase_crossovers_rad_s":
      [1712.8976127071842, 31415.92653589793]}, "continuous_closed_loop_poles": [[-53.337880705938794,
      -37.70527666325468], [-53.337880705938794, 37.70527666325468], [-67.81619862592349,
      0.0], [-453.43384962283085, 0.0], [-10207.64492639271, 0.0]], "discrete_closed_loop_poles":
      [[0.36018355180113437, 0.0], [0.9558749140834227, 0.0], [0.9932853453965005,
      0.0], [0.994647226789482, -0.003776940713778444], [0.994647226789482, 0.003776940713778444]],
      "discrete_closed_loop_max_abs_pole": 0.9946543977890826, "discrete_closed_loop_stable":
      true, "delay_samples_in_analysis": 0, "nyquist_rad_s": 31415.92653589793, "max_crossover_rad_s":
      6283.185307179586, "design_time_s": 0.007239935000143305, "design_revision":
      1}'
    hls.recorder: '{"bag_path": "/work/main/tests/data/golden/case1_ramp/bag", "config":
      {"bag_path": "/work/main/tests/data/golden/case1_ramp/bag", "chunk_size_bytes":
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
    nanoseconds: 599900000
  files:
  - duration:
      nanoseconds: 599900000
    message_count: 30124
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 30124
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 71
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
  - message_count: 25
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
      serialization_format: cdr
      type: rcl_interfaces/msg/ParameterEvent
      type_description_hash: 
        RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204
  - message_count: 25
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
      serialization_format: cdr
      type: rcl_interfaces/msg/Log
      type_description_hash: 
        RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac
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
  - message_count: 6000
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
  - message_count: 6000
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
  - message_count: 6000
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
  - message_count: 6000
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
  - message_count: 6000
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
