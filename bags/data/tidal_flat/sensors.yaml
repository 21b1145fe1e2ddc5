scene: tidal_flat
seed: 1
seconds: 10.0
rate_hz: 3.0
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, -1.0, 6.123233995736766e-17, 0.0]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -6.123233995736766e-17, -1.0, -0.25]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      width: 160
      height: 120
      hfov_deg: 70.0
      mount.xyz: [0.0, 0.0, -0.25]
      mount.rpy: [0.0, 1.5707963267948966, 0.0]
      noise_std: 0.006
      exposure: 1.0
      exposure_variation: 0.15
      exposure_period_s: 7.0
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
    config:
      rings: 16
      columns: 256
      vfov_deg: [-22.5, 22.5]
      mount.xyz: [0.25, 0.12, -0.25]
      mount.rpy: [0.02, 1.5407963267948965, 0.05]
      min_range: 0.5
      max_range: 200.0
      range_noise_std: 0.02
      scan_period_s: 0.1
      ambient_noise_std: 20.0
  ambient:
    frame_id: lidar
    base_link_to_sensor:
    - [0.03000448768150978, -0.999100719716406, 0.029958013637919893, 0.25]
    - [-0.9995495840001837, -0.02997301576070818, 0.0014991501819792011, 0.12]
    - [-0.0005998700108495173, -0.029989501302422582, -0.9995500337489875, -0.25]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      width: 128
      height: 96
      hfov_deg: 60.0
      mount.xyz: [0.25, 0.12, -0.25]
      mount.rpy: [0.02, 1.5407963267948965, 0.05]
      noise_std: 150.0
    intrinsics:
      width: 128
      height: 96
      k:
      - [110.85125168440815, 0.0, 63.5]
      - [0.0, 110.85125168440815, 47.5]
      - [0.0, 0.0, 1.0]
    note: pinhole-like ambient view published on /lidar/ambient (frame_id lidar);
      base_link_to_sensor is its optical frame (x right, y down, z forward), which
      is the lidar frame's axes re-ordered when the mounts agree
nav_noise: {position_std: 0.5, position_drift: 0.05, rotation_std_deg: 0.3}
