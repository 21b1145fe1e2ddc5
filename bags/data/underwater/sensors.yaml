scene: underwater
seed: 2
seconds: 10.0
rate_hz: 4.0
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, 0.0, 1.0, 0.3]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -1.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      width: 160
      height: 120
      hfov_deg: 75.0
      mount.xyz: [0.3, 0.0, 0.0]
      mount.rpy: [0.0, 0.0, 0.0]
      noise_std: 0.006
      exposure: 1.0
      exposure_variation: 0.25
      exposure_period_s: 7.0
    intrinsics:
      width: 160
      height: 120
      k:
      - [104.25802982729645, 0.0, 79.5]
      - [0.0, 104.25802982729645, 59.5]
      - [0.0, 0.0, 1.0]
nav_noise: {position_std: 0.05, position_drift: 0.05, rotation_std_deg: 0.5}
