scene: harbor
seed: 3
seconds: 10.0
rate_hz: 4.0
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.0, -0.03998933418663416, 0.9992001066609779, 1.0]
    - [-1.0, 0.0, 0.0, 0.0]
    - [0.0, -0.9992001066609779, -0.03998933418663416, 2.0]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      width: 160
      height: 120
      hfov_deg: 70.0
      mount.xyz: [1.0, 0.0, 2.0]
      mount.rpy: [0.0, 0.04, 0.0]
      noise_std: 0.006
      exposure: 1.0
      exposure_variation: 0.25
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
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 2.6]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      rings: 16
      columns: 512
      vfov_deg: [-22.5, 22.5]
      mount.xyz: [0.0, 0.0, 2.6]
      mount.rpy: [0, 0, 0]
      min_range: 0.5
      max_range: 120.0
      range_noise_std: 0.02
      scan_period_s: 0.1
      ambient_noise_std: 20.0
  radar:
    frame_id: radar
    base_link_to_sensor:
    - [1.0, 0.0, 0.0, 1.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 1.2]
    - [0.0, 0.0, 0.0, 1.0]
    config:
      mount.xyz: [1.0, 0.0, 1.2]
      mount.rpy: [0.0, 0.0, 0.0]
      azimuth_fov_deg: 120.0
      elevation_fov_deg: 20.0
      azimuth_rays: 241
      elevation_rays: 9
      max_range: 150.0
      range_resolution: 0.5
      azimuth_resolution_deg: 1.5
      range_noise_std: 0.15
      azimuth_noise_deg: 0.5
      doppler_noise_std: 0.1
      rcs_noise_db: 2.0
      clutter_per_frame: 6.0
      clutter_range: 60.0
      ghost_prob: 0.15
      max_points: 128
nav_noise: {position_std: 0.3, position_drift: 0.05, rotation_std_deg: 0.3}
