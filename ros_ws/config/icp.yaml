# ROS parameters of the ICP aligner node (IcpNodeConfig.USER_PARAMETERS, docs/parameters.md); values
# here are the defaults. The algorithm (registration.*, odometry.* but the threads) comes from
# `profile`: a YAML file of flat dotted names over the defaults, e.g. `registration.refine.max_iterations: 40`.
icp_aligner:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    profile: ""                   # a YAML path or a file in this folder; empty = the defaults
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
    odometry.max_num_threads: 2   # KISS-ICP threads (0 = all cores)
