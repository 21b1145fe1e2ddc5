# Parameters of the ICP aligner node (seafuse_fusion.icp.config.IcpNodeConfig); names are the
# dotted config fields, see docs/icp.md. Values here are the defaults.
icp_aligner:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    prior_type: odometry          # odometry (nav_msgs/Odometry) | pose (PoseStamped) | none
    scan_topic: /lidar/points
    cloud_in_topic: /icp/cloud_in   # clouds registered onto the LiDAR map (the trainer's /recon/cloud)
    prior_topic: /nav/odom
    # base_link -> lidar 4x4 row-major (sensors.yaml beside a simulated bag); identity here.
    base_to_lidar: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    # or the rig's sensors.yaml (frames.lidar.base_link_to_sensor), which then replaces base_to_lidar;
    # the demo passes bags/data/<scene>/sensors.yaml per bag. Wrong on a tilted mount = divergence.
    sensors_file: ""
    local_map_period_s: 1.0       # /icp/local_map at most this often (by message stamps)
    local_map_max_points: 50000
    map_frame: map
    odom_frame: odom
    publish_tf: true              # /tf: map -> odom -> base_link (REP-105)
    base_frame: base_link
    # Scan-to-map odometry (KISS-ICP config, mapped 1:1)
    odometry.max_range: 100.0
    odometry.min_range: 1.0
    odometry.deskew: true         # needs the per-point field t (s since scan start)
    odometry.voxel_size: 0.0      # 0 = max_range / 100
    odometry.max_points_per_voxel: 20
    odometry.initial_threshold: 2.0
    odometry.min_motion_th: 0.1
    odometry.max_num_iterations: 500
    odometry.convergence_criterion: 0.0001
    odometry.max_num_threads: 2
    odometry.fuse_prior: true     # prior replaces the unconstrained directions of degenerate scans
    odometry.degeneracy_max_points: 4000
    odometry.normal_radius_voxels: 10.0
    odometry.normal_max_nn: 30
    odometry.crop_below_z: -1000.0  # e.g. 0.5 - mount height on a USV: drops water-surface returns
    odometry.prior_max_age_s: 0.2
    odometry.coast_position_rate: 0.05    # m^2/s added to the covariance while coasting on the prior (no scans)
    odometry.coast_rotation_rate: 0.0001  # rad^2/s
    # Cloud-to-map registration (/icp/cloud_in) and the degeneracy test (both)
    registration.preprocess.voxel_size: 0.25
    registration.preprocess.remove_outliers: true
    registration.preprocess.outlier_neighbors: 8
    registration.preprocess.outlier_std_ratio: 2.5
    registration.preprocess.normal_radius: 0.75
    registration.preprocess.normal_max_nn: 20
    registration.preprocess.min_points: 20
    registration.refine.max_correspondence_distance: 1.0
    registration.refine.max_iterations: 30
    registration.refine.kernel: huber
    registration.refine.kernel_scale: 0.5
    registration.refine.convergence_mse: 0.000001
    registration.refine.convergence_pose: 0.00001
    registration.refine.coarse_points: 1500
    registration.refine.seed: 0
    registration.refine.lookup_resolution: 0.125   # approximate-NN grid on prepared targets; 0 = exact only
    registration.refine.lookup_max_cells: 8000000
    registration.refine.exact_iterations: 2
    registration.refine.lookup_convergence_pose: 0.001
    registration.global_init.mode: auto        # auto | always | never
    registration.global_init.method: fgr       # fgr | ransac
    registration.global_init.voxel_size: 0.75
    registration.global_init.feature_radius: 3.75
    registration.global_init.max_correspondence_distance: 1.1
    registration.global_init.ransac_iterations: 20000
    registration.global_init.min_fitness: 0.85
    registration.global_init.seed: 0
    registration.degeneracy.eigen_ratio_threshold: 0.1
    registration.degeneracy.length_scale: 0.0
