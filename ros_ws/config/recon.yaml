# Parameters of the incremental reconstruction trainer (seafuse_recon.nodes.trainer_node.TrainerNodeConfig).
# Algorithm parameters are under recon.* (seafuse_recon.config.ReconConfig); see docs/recon.md.
recon_trainer:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    image_topic: /camera/image_raw
    camera_info_topic: /camera/camera_info
    pose_topic: /camera/pose        # PoseStamped of camera_optical in map (pose_is_odometry: true for Odometry)
    pose_is_odometry: false
    lidar_topic: /lidar/points
    camera_t_lidar: []              # 16 values, row-major lidar -> camera_optical; [] disables LiDAR depth
    stamp_tolerance_s: 0.05
    pending_timeout_s: 1.0
    steps_per_keyframe: 0           # > 0: train in the callback (deterministic lockstep replay); 0: worker thread
    worker_pause_s: 0.02
    init_keyframes: 3
    aabb: []                        # [xmin, ymin, zmin, xmax, ymax, zmax] in map; [] = from the first keyframes
    status_period_s: 1.0
    preview_period_s: 5.0
    preview_scale: 0.5
    export_period_s: 20.0
    max_marker_triangles: 20000
    output_dir: /tmp/seafuse_recon
    checkpoint_period_s: 30.0       # atomic output_dir/checkpoint.pt every 30 s (and on shutdown); 0 disables
    resume: true                    # on (re)start continue from a compatible checkpoint.pt in output_dir
    frame_id: map
    recon.field.mode: density       # density | sdf
    recon.field.num_levels: 8
    recon.field.log2_hashmap_size: 15
    recon.field.max_resolution: 256
    recon.field.water: false        # true for the underwater scene
    recon.sampler.num_samples: 48
    recon.sampler.occupancy_resolution: 64
    recon.loss.depth_weight: 0.1
    recon.loss.eikonal_weight: 0.05
    recon.loss.chamfer_weight: 5.0     # consecutive-frame Chamfer on the LiDAR clouds: only acts with pose.refine
    recon.pose.refine: false
    recon.frames.max_keyframes: 200
    recon.frames.holdout_every: 8
    recon.batch_rays: 1024
    recon.threads: 2
    recon.seed: 0
