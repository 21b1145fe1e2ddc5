# Sensor description of the UAV rig (the sensor tf node publishes it on /tf_static; the ICP node
# reads frames.lidar): frames.<sensor>.frame_id and base_link_to_sensor (4 x 4, p_base = T p_sensor).
# These are the mounts of the simulated tidal_flat rig: edit them for your vehicle. A replay of a bag with
# its own sensors.yaml uses that one instead (seafuse_bags.rig.configure_for_rig).
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, -1.0, 6.123233995736766e-17, 0.0]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -6.123233995736766e-17, -1.0, -0.25]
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
    - [0.029958013637919893, -0.03000448768150978, 0.999100719716406, 0.25]
    - [0.0014991501819792011, 0.9995495840001837, 0.02997301576070818, 0.12]
    - [-0.9995500337489875, 0.0005998700108495173, 0.029989501302422582, -0.25]
    - [0.0, 0.0, 0.0, 1.0]
