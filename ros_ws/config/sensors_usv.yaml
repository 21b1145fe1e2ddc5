# Sensor description of the USV rig (the sensor tf node publishes it on /tf_static; the ICP node
# reads frames.lidar): frames.<sensor>.frame_id and base_link_to_sensor (4 x 4, p_base = T p_sensor).
# These are the mounts of the simulated harbor rig: edit them for your vehicle. A replay of a bag with
# its own sensors.yaml uses that one instead (seafuse_bags.rig.configure_for_rig).
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, -0.03998933418663416, 0.9992001066609779, 1.0]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -0.9992001066609779, -0.03998933418663416, 2.0]
    - [0.0, 0.0, 0.0, 1.0]
    intrinsics:
      width: 160
      height: 120
      k:
      - [114.25184053936917, 0.0, 79.5]
      - [0.0, 114.25184053936917, 59.5]
      - [0.0, 0.0, 1.0]
  lidar:
    frame_id: lidar
    base_link_to_sensor:
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 2.6]
    - [0.0, 0.0, 0.0, 1.0]
  radar:
    frame_id: radar
    base_link_to_sensor:
    - [1.0, 0.0, 0.0, 1.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 1.2]
    - [0.0, 0.0, 0.0, 1.0]
