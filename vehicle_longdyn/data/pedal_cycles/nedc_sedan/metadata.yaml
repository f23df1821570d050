rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - nedc_sedan.mcap
  duration:
    nanoseconds: 1179000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 47165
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
    message_count: 11791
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
    message_count: 11791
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
    message_count: 11791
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
    message_count: 11791
  compression_format: ''
  compression_mode: ''
  files:
  - path: nedc_sedan.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 1179000000000
    message_count: 47165
  custom_data:
    vehicle_longdyn.metadata:/cycle/metadata: '{"consumption": [{"battery_wh": null,
      "battery_wh_per_km": null, "co2_g_per_km": 182.68579540194807, "distance_km":
      11.012265997775652, "end_s": 1179.0, "fuel_g": 655.3065557156448, "fuel_l":
      0.8766642885828024, "l_per_100km": 7.960798338506156, "name": "cycle", "plug_wh_per_km":
      null, "spans": [[0.0, 1179.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km":
      null, "co2_g_per_km": 235.56726332680745, "distance_km": 4.0575348677601655,
      "end_s": 780.0, "fuel_g": 311.3438104525949, "fuel_l": 0.41651345879945806,
      "l_per_100km": 10.265184955252924, "name": "urban", "plug_wh_per_km": null,
      "spans": [[0.0, 780.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km":
      null, "co2_g_per_km": 151.83364656223006, "distance_km": 6.954731130015487,
      "end_s": 1179.0, "fuel_g": 343.9627452630499, "fuel_l": 0.4601508297833443,
      "l_per_100km": 6.616371232489611, "name": "extra_urban", "plug_wh_per_km": null,
      "spans": [[780.0, 1179.0]], "start_s": 780.0}], "control_rate_hz": 10.0, "cycle":
      "nedc", "duration_s": 1179.0, "max_error_km_per_h": 1.648588521191718, "max_error_m_per_s":
      0.4579412558865883, "max_error_time_s": 58.400000000000006, "params": "sedan.yaml",
      "physics_rate_hz": 1000.0, "rms_error_km_per_h": 0.09533121618503666, "rms_error_m_per_s":
      0.026480893384732404, "tool": "cycle", "violation_count": 0, "violation_duration_s":
      0.0, "violations": []}'
  ros_distro: jazzy
