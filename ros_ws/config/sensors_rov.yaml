# Sensor description of the ROV rig (the sensor tf node publishes it on /tf_static; the ICP node
# reads frames.lidar): frames.<sensor>.frame_id and base_link_to_sensor (4 x 4, p_base = T p_sensor).
# These are the mounts of the simulated underwater rig: edit them for your vehicle. A replay of a bag with
# its own sensors.yaml uses that one instead (seafuse_bags.rig.configure_for_rig).
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, 0.0, 1.0, 0.3]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -1.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
    intrinsics:
      width: 160
      height: 120
      k:
      - [104.25802982729645, 0.0, 79.5]
      - [0.0, 104.25802982729645, 59.5]
      - [0.0, 0.0, 1.0]
