rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    hls.recorder: '{"bag_path": "/work/main/tests/data/golden/case1_ramp/bag", "config":
      {"bag_path": "/work/main/tests/data/golden/case1_ramp/bag", "chunk_size_bytes":
      262144, "diagnostics_period_s": 0.2, "discovery_period_s": 0.2, "drain_idle_s":
      0.3, "drain_timeout_s": 5.0, "exclude_regex": "", "executor": "events", "flush_period_s":
      0.5, "include_regex": ".*", "queue_depth": 10000, "realtime_priority": 0, "storage":
      "mcap"}, "skipped": {}, "timestamps": "node clock at receipt (sim time under
      use_sim_time); header stamps are the precise sample times", "topics": {"/ballscrew/controller_record":
      {"definition": "share", "depth": "10000", "durability": "transient_local", "reliability":
      "reliable", "type": "hls_interfaces/msg/ControllerRecord"}, "/ballscrew/controller_state":
      {"definition": "share", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "hls_interfaces/msg/ControllerState"}, "/ballscrew/current_command":
      {"definition": "share", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "hls_interfaces/msg/CurrentCommand"}, "/ballscrew/design_record":
      {"definition": "share", "depth": "10000", "durability": "transient_local", "reliability":
      "reliable", "type": "hls_interfaces/msg/DesignRecord"}, "/ballscrew/joint_states":
      {"definition": "typestore", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "sensor_msgs/msg/JointState"}, "/ballscrew/reference": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "std_msgs/msg/Float64"}, "/ballscrew/reference_trajectory": {"definition":
      "typestore", "depth": "10000", "durability": "transient_local", "reliability":
      "reliable", "type": "trajectory_msgs/msg/JointTrajectory"}, "/ballscrew/true_state":
      {"definition": "share", "depth": "10000", "durability": "volatile", "reliability":
      "reliable", "type": "hls_interfaces/msg/PlantState"}, "/clock": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "rosgraph_msgs/msg/Clock"}, "/diagnostics": {"definition": "typestore",
      "depth": "10000", "durability": "volatile", "reliability": "reliable", "type":
      "diagnostic_msgs/msg/DiagnosticArray"}, "/parameter_events": {"definition":
      "typestore", "depth": "10000", "durability": "volatile", "reliability": "reliable",
      "type": "rcl_interfaces/msg/ParameterEvent"}, "/rosout": {"definition": "typestore",
      "depth": "10000", "durability": "transient_local", "reliability": "reliable",
      "type": "rcl_interfaces/msg/Log"}}, "use_sim_time": true}'
  duration:
    nanoseconds: 599900000
  files:
  - duration:
      nanoseconds: 599900000
    message_count: 30162
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 30162
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 97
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
  - message_count: 28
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
      serialization_format: cdr
      type: rcl_interfaces/msg/ParameterEvent
      type_description_hash: 
        RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204
  - message_count: 34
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
      type: hls_interfaces/msg/PlantState
      type_description_hash: 
        RIHS01_f8a2f8526847fa4243192ccec956ead8b08c5df9a4c0cb5a58f520216536bd6d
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
  - message_count: 1
    topic_metadata:
      name: /ballscrew/controller_record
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
      type: hls_interfaces/msg/ControllerRecord
      type_description_hash: 
        RIHS01_4e40a77e6529ad0e985bba2f6e392a336b0538101c6872200d3c422de5fac7d4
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
      type: hls_interfaces/msg/ControllerState
      type_description_hash: 
        RIHS01_cf9513f8ae3a07124fe927cda83dccf5553c4f2477abb3a534ff35668c39a13a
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
      type: hls_interfaces/msg/CurrentCommand
      type_description_hash: 
        RIHS01_a971171547c1744f5d76cd32e50a32ced473f00e52e5c865088a498f6dd5a708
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
  - message_count: 1
    topic_metadata:
      name: /ballscrew/design_record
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
      type: hls_interfaces/msg/DesignRecord
      type_description_hash: 
        RIHS01_0fab1b5d53ae7d61fc03ab06bf5996d5657344d281e0d51172dd606555b7fa1c
  version: 9
