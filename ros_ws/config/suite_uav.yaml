# UAV (aerial): camera + LiDAR, no radar (so no BEV detector).  `seafuse launch suite_uav.yaml`
# Schema: docs/launch.md.
suite: uav
description: aerial platform - LiDAR odometry, camera/LiDAR matching, reconstruction
shutdown_timeout_s: 10.0
defaults:
  respawn: true
  respawn_delay: 1.0
  max_respawns: 5
  parameters:
    node.diagnostics_period_s: 1.0
nodes:
  tf:                               # the rig's extrinsics on /tf_static (base_link -> camera_optical, lidar, radar)
    executable: sensor_tf_node
    class: seafuse_ros.nodes.sensor_tf_node:SensorTfNode
    parameters: {sensors_file: sensors_uav.yaml}   # a path, or a file in ros_ws/config
  icp:
    executable: icp_node
    class: seafuse_fusion.nodes.icp_node:IcpNode
    params_files: [{path: icp.yaml, optional: true}]
    required: true                  # odometry is what the flight stack consumes: no point without it
    parameters:
      cloud_in_topic: /recon/cloud  # paper 002's chain: the trainer's surface cloud registered onto the LiDAR map
  matcher:
    executable: matcher_node
    class: seafuse_fusion.nodes.matcher_node:MatcherNode
    params_files: [{path: matcher.yaml, optional: true}]
    parameters:
      matching.threads: 1           # beside the detector / ICP on 2 cores: 2 threads stall each other (docs/launch.md)
  recon:
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    # glibc keeps freed tensor memory in per-thread arenas and raises its mmap threshold after big
    # frees, so a long-running trainer's RSS creeps up (soak: +21 % in 20 min). A fixed 16 MiB threshold
    # returns every large buffer to the OS on free (at 128 KiB the page faults halved the step rate:
    # docs/launch.md); two arenas bound the per-thread heaps.
    env: {OMP_NUM_THREADS: "1", MALLOC_MMAP_THRESHOLD_: "16777216", MALLOC_ARENA_MAX: "2"}
    nice: 10                        # trains on the CPU the real-time nodes leave idle (docs/launch.md)
    respawn_delay: 5.0
    max_respawns: 3
    parameters:
      sensors_file: sensors_uav.yaml  # LiDAR depth: lidar -> camera_optical from the rig's sensors
      profile: bounded              # the survey's ground lies inside the box (docs/recon.md, occupancy threshold)
      recon.threads: 1              # beside the other nodes a 2-thread step waits on its preempted thread (docs/launch.md)
