rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - hwfet_sedan.mcap
  duration:
    nanoseconds: 765000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 30605
  topics_with_message_count:
  - topic_metadata:
      name: /cycle/metadata
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    message_count: 1
  - topic_metadata:
      name: /throttle
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 7651
  - topic_metadata:
      name: /brake
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 7651
  - topic_metadata:
      name: /gear
      type: std_msgs/msg/Int8
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_26525065a403d972cb672f0777e333f0c799ad444ae5fcd79e43d1e73bd0f440
    message_count: 7651
  - topic_metadata:
      name: /road_grade
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 7651
  compression_format: ''
  compression_mode: ''
  files:
  - path: hwfet_sedan.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 765000000000
    message_count: 30605
  custom_data:
    vehicle_longdyn.metadata:/cycle/metadata: '{"consumption": [{"battery_wh": null,
      "battery_wh_per_km": null, "co2_g_per_km": 139.2258778019892, "distance_km":
      16.506541381023304, "end_s": 765.0, "fuel_g": 748.5814980660617, "fuel_l": 1.0014468201552664,
      "l_per_100km": 6.066969433745683, "name": "cycle", "plug_wh_per_km": null, "spans":
      [[0.0, 765.0]], "start_s": 0.0}], "control_rate_hz": 10.0, "cycle": "hwfet",
      "duration_s": 765.0, "max_error_km_per_h": 2.174991607693513, "max_error_m_per_s":
      0.6041643354704203, "max_error_time_s": 7.800000000000001, "params": "sedan.yaml",
      "physics_rate_hz": 1000.0, "rms_error_km_per_h": 0.06605540042860249, "rms_error_m_per_s":
      0.01834872234127847, "tool": "cycle", "violation_count": 0, "violation_duration_s":
      0.0, "violations": []}'
  ros_distro: jazzy
