# USV (surface vessel): camera + radar + LiDAR.  `seafuse launch suite_usv.yaml`
# Schema: docs/launch.md. Node parameter files (icp.yaml, ...) are the per-node ROS 2 params files
# in this folder; they are optional here so the suite also starts before a node ships its file.
suite: usv
description: surface vessel - radar-camera BEV detection, LiDAR odometry, camera/LiDAR matching, reconstruction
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
    parameters: {sensors_file: sensors_usv.yaml}   # a path, or a file in ros_ws/config
  detector:                         # /radar/points + /camera/* -> /detector/boxes, markers, bev_image
    executable: detector_node
    class: seafuse_fusion.nodes.detector_node:DetectorNode
    params_files: [{path: detector.yaml, optional: true}]
  icp:                              # /lidar/points (+ /nav/odom prior) -> /icp/odom, registered_scan, local_map
    executable: icp_node
    class: seafuse_fusion.nodes.icp_node:IcpNode
    params_files: [{path: icp.yaml, optional: true}]
    parameters:
      cloud_in_topic: /recon/cloud  # paper 002's chain: the trainer's surface cloud registered onto the LiDAR map
  matcher:                          # /camera/image_raw vs /lidar/ambient -> /matcher/correspondences, homography
    executable: matcher_node
    class: seafuse_fusion.nodes.matcher_node:MatcherNode
    params_files: [{path: matcher.yaml, optional: true}]
    parameters:
      matching.threads: 1           # beside the detector / ICP on 2 cores: 2 threads stall each other (docs/launch.md)
      sensors_file: sensors_usv.yaml  # the panorama's camera guess: the rig's nominal camera (axis, centre, field of view)
  recon:                            # camera + LiDAR depth + poses -> /recon/status, preview, cloud, mesh
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    # Training is the heaviest job: give the real-time nodes the CPU first, restart less eagerly.
    # glibc keeps freed tensor memory in per-thread arenas and raises its mmap threshold after big
    # frees, so a long-running trainer's RSS creeps up (soak: +21 % in 20 min). A fixed 16 MiB threshold
    # returns every large buffer to the OS on free (at 128 KiB the page faults halved the step rate:
    # docs/launch.md); two arenas bound the per-thread heaps.
    env: {OMP_NUM_THREADS: "1", MALLOC_MMAP_THRESHOLD_: "16777216", MALLOC_ARENA_MAX: "2"}
    nice: 10                        # trains on the CPU the real-time nodes leave idle (docs/launch.md)
    respawn_delay: 5.0
    max_respawns: 3
    parameters:
      sensors_file: sensors_usv.yaml  # LiDAR depth: lidar -> camera_optical from the rig's sensors
      recon.threads: 1              # beside the other nodes a 2-thread step waits on its preempted thread (docs/launch.md)
