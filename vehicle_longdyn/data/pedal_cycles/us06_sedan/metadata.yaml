rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - us06_sedan.mcap
  duration:
    nanoseconds: 600000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 24005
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
    message_count: 6001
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
    message_count: 6001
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
    message_count: 6001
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
    message_count: 6001
  compression_format: ''
  compression_mode: ''
  files:
  - path: us06_sedan.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 600000000000
    message_count: 24005
  custom_data:
    vehicle_longdyn.metadata:/cycle/metadata: '{"consumption": [{"battery_wh": null,
      "battery_wh_per_km": null, "co2_g_per_km": 195.8158434444209, "distance_km":
      12.883457364988388, "end_s": 600.0, "fuel_g": 821.7567713267592, "fuel_l": 1.0993401623100458,
      "l_per_100km": 8.532959214019463, "name": "cycle", "plug_wh_per_km": null, "spans":
      [[0.0, 600.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km": null,
      "co2_g_per_km": 265.33596578389677, "distance_km": 2.8497034215608466, "end_s":
      600.0, "fuel_g": 246.29683144164065, "fuel_l": 0.329494088885138, "l_per_100km":
      11.562399314686113, "name": "city", "plug_wh_per_km": null, "spans": [[0.0,
      130.0], [495.0, 600.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km":
      null, "co2_g_per_km": 176.07131596097554, "distance_km": 10.033753943427543,
      "end_s": 495.0, "fuel_g": 575.4599398851186, "fuel_l": 0.7698460734249079, "l_per_100km":
      7.672562809148651, "name": "highway", "plug_wh_per_km": null, "spans": [[130.0,
      495.0]], "start_s": 130.0}], "control_rate_hz": 10.0, "cycle": "us06", "duration_s":
      600.0, "max_error_km_per_h": 5.090935037380831, "max_error_m_per_s": 1.4141486214946752,
      "max_error_time_s": 574.0, "params": "sedan.yaml", "physics_rate_hz": 1000.0,
      "rms_error_km_per_h": 0.29857637266543235, "rms_error_m_per_s": 0.08293788129595343,
      "tool": "cycle", "violation_count": 0, "violation_duration_s": 0.0, "violations":
      []}'
  ros_distro: jazzy
