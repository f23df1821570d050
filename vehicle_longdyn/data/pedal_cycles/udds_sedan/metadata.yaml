rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - udds_sedan.mcap
  duration:
    nanoseconds: 1369000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 54765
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
    message_count: 13691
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
    message_count: 13691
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
    message_count: 13691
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
    message_count: 13691
  compression_format: ''
  compression_mode: ''
  files:
  - path: udds_sedan.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 1369000000000
    message_count: 54765
  custom_data:
    vehicle_longdyn.metadata:/cycle/metadata: '{"consumption": [{"battery_wh": null,
      "battery_wh_per_km": null, "co2_g_per_km": 190.4586130382681, "distance_km":
      11.987268759647145, "end_s": 1369.0, "fuel_g": 743.6762276357108, "fuel_l":
      0.9948845854658338, "l_per_100km": 8.299510133742249, "name": "cycle", "plug_wh_per_km":
      null, "spans": [[0.0, 1369.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km":
      null, "co2_g_per_km": 172.43691577206778, "distance_km": 5.777833185145497,
      "end_s": 505.0, "fuel_g": 324.5325666507032, "fuel_l": 0.4341572798002718, "l_per_100km":
      7.514188552837889, "name": "cold_transient", "plug_wh_per_km": null, "spans":
      [[0.0, 505.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km": null,
      "co2_g_per_km": 207.22766704776316, "distance_km": 6.209435574501648, "end_s":
      1369.0, "fuel_g": 419.1436609850076, "fuel_l": 0.5607273056655621, "l_per_100km":
      9.030245969023754, "name": "stabilized", "plug_wh_per_km": null, "spans": [[505.0,
      1369.0]], "start_s": 505.0}], "control_rate_hz": 10.0, "cycle": "udds", "duration_s":
      1369.0, "max_error_km_per_h": 2.5208469911198876, "max_error_m_per_s": 0.7002352753110799,
      "max_error_time_s": 407.40000000000003, "params": "sedan.yaml", "physics_rate_hz":
      1000.0, "rms_error_km_per_h": 0.16316766854940878, "rms_error_m_per_s": 0.04532435237483577,
      "tool": "cycle", "violation_count": 0, "violation_duration_s": 0.0, "violations":
      []}'
  ros_distro: jazzy
