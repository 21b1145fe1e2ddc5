# ROV (underwater): camera only - LiDAR and radar do not work underwater, so only the
# reconstruction trainer runs (camera + navigation poses).  `seafuse launch suite_rov.yaml`
# Schema: docs/launch.md.
suite: rov
description: underwater vehicle - camera-only reconstruction
shutdown_timeout_s: 10.0
nodes:
  tf:                               # the rig's extrinsics on /tf_static (base_link -> camera_optical, lidar, radar)
    executable: sensor_tf_node
    class: seafuse_ros.nodes.sensor_tf_node:SensorTfNode
    parameters: {sensors_file: sensors_rov.yaml}   # a path, or a file in ros_ws/config
  recon:
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    # glibc keeps freed tensor memory in per-thread arenas and raises its mmap threshold after big
    # frees, so a long-running trainer's RSS creeps up (soak: +21 % in 20 min). A fixed 16 MiB threshold
    # returns every large buffer to the OS on free (at 128 KiB the page faults halved the step rate:
    # docs/launch.md); two arenas bound the per-thread heaps.
    env: {MALLOC_MMAP_THRESHOLD_: "16777216", MALLOC_ARENA_MAX: "2"}
    parameters:
      node.diagnostics_period_s: 1.0
    respawn: true
    respawn_delay: 5.0
    max_respawns: -1                # a tethered ROV runs for days: keep restarting
    required: true
