# Parameters of the incremental reconstruction trainer (seafuse_recon.nodes.trainer_config.TrainerNodeConfig): the
# user-facing ones; the algorithm (recon.*, seafuse_recon.config.ReconConfig) comes from `profile`, a YAML file of
# flat dotted names over the defaults (docs/parameters.md lists both, docs/recon.md). Values here are the defaults.
recon_trainer:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    profile: ""                     # budget, bounded, density, sdf, sdf_lidar, full (seafuse_recon/profiles) or a YAML path
    image_topic: /camera/image_raw
    camera_info_topic: /camera/camera_info
    pose_topic: /camera/pose        # PoseStamped of camera_optical in map (pose_is_odometry: true for Odometry)
    pose_is_odometry: false
    lidar_topic: /lidar/points
    sensors_file: ""                # the rig's sensors.yaml (frames camera, lidar) for LiDAR depth; "" disables it
    stamp_tolerance_s: 0.05
    steps_per_keyframe: 0           # > 0: train in the callback (deterministic lockstep replay); 0: worker thread
    aabb: []                        # [xmin, ymin, zmin, xmax, ymax, zmax] in map; [] = measured, grown as needed
    status_period_s: 1.0
    preview_period_s: 5.0
    export_period_s: 20.0
    output_dir: /tmp/seafuse_recon
    checkpoint_period_s: 30.0       # atomic output_dir/checkpoint.pt every 30 s (and on shutdown); 0 disables
    resume: true                    # on (re)start continue from a compatible checkpoint.pt in output_dir
    frame_id: map
    recon.threads: 2                # torch CPU threads
