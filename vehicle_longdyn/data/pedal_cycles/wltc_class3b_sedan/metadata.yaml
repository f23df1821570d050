rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - wltc_class3b_sedan.mcap
  duration:
    nanoseconds: 1800000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 72005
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
    message_count: 18001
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
    message_count: 18001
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
    message_count: 18001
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
    message_count: 18001
  compression_format: ''
  compression_mode: ''
  files:
  - path: wltc_class3b_sedan.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 1800000000000
    message_count: 72005
  custom_data:
    vehicle_longdyn.metadata:/cycle/metadata: '{"consumption": [{"battery_wh": null,
      "battery_wh_per_km": null, "co2_g_per_km": 177.03938186384917, "distance_km":
      23.263627658053053, "end_s": 1800.0, "fuel_g": 1341.5608065474019, "fuel_l":
      1.7947301759831462, "l_per_100km": 7.714747684082166, "name": "cycle", "plug_wh_per_km":
      null, "spans": [[0.0, 1800.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km":
      null, "co2_g_per_km": 241.68982411009642, "distance_km": 3.0936817360816566,
      "end_s": 589.0, "fuel_g": 243.55499354922765, "fuel_l": 0.32582607832672594,
      "l_per_100km": 10.531984416063601, "name": "low", "plug_wh_per_km": null, "spans":
      [[0.0, 589.0]], "start_s": 0.0}, {"battery_wh": null, "battery_wh_per_km": null,
      "co2_g_per_km": 170.42728057426612, "distance_km": 4.754960873088448, "end_s":
      1022.0, "fuel_g": 263.9666744313507, "fuel_l": 0.35313267482454946, "l_per_100km":
      7.4266157861185995, "name": "medium", "plug_wh_per_km": null, "spans": [[589.0,
      1022.0]], "start_s": 589.0}, {"battery_wh": null, "battery_wh_per_km": null,
      "co2_g_per_km": 155.41466061433636, "distance_km": 7.161206208345349, "end_s":
      1477.0, "fuel_g": 362.52770610303975, "fuel_l": 0.48498689779670867, "l_per_100km":
      6.7724191105058065, "name": "high", "plug_wh_per_km": null, "spans": [[1022.0,
      1477.0]], "start_s": 1022.0}, {"battery_wh": null, "battery_wh_per_km": null,
      "co2_g_per_km": 175.37850365460096, "distance_km": 8.2537788405376, "end_s":
      1800.0, "fuel_g": 471.51143246378376, "fuel_l": 0.6307845250351622, "l_per_100km":
      7.642372508663885, "name": "extra_high", "plug_wh_per_km": null, "spans": [[1477.0,
      1800.0]], "start_s": 1477.0}], "control_rate_hz": 10.0, "cycle": "wltc_class3b",
      "duration_s": 1800.0, "max_error_km_per_h": 2.389370527819319, "max_error_m_per_s":
      0.6637140355053663, "max_error_time_s": 607.4, "params": "sedan.yaml", "physics_rate_hz":
      1000.0, "rms_error_km_per_h": 0.12940176072154808, "rms_error_m_per_s": 0.03594493353376335,
      "tool": "cycle", "violation_count": 0, "violation_duration_s": 0.0, "violations":
      []}'
  ros_distro: jazzy
