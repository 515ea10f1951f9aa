rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 21999691647
  files:
  - duration:
      nanoseconds: 21999691647
    message_count: 21
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1797296100981697111
  message_count: 21
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797296100981697111
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 20
    topic_metadata:
      name: /touchsdf/tactile
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 4294967295
          sec: 2147483647
        depth: 50
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 4294967295
          sec: 2147483647
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 4294967295
          sec: 2147483647
        reliability: reliable
      serialization_format: cdr
      type: touchsdf_msgs/msg/TactileContact
      type_description_hash: 
        RIHS01_3d9e47c69f1585e2caa514e2e2d7f4005001c066feef8149803f9cd08a807840
  - message_count: 1
    topic_metadata:
      name: /touchsdf/object
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 4294967295
          sec: 2147483647
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 4294967295
          sec: 2147483647
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 4294967295
          sec: 2147483647
        reliability: reliable
      serialization_format: cdr
      type: touchsdf_msgs/msg/ObjectInfo
      type_description_hash: 
        RIHS01_b749637eae6d37b3c84e7348f6253fa4cf92636347a745e74f24da316aae2d0a
  version: 9
