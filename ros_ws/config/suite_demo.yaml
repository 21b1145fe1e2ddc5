# The demo / replay-test suite: all four nodes, each a separate process, set up for a
# deterministic lockstep replay of the shipped bags (`seafuse demo`, tests/test_replay_suite.py).
# Schema: docs/launch.md.
suite: demo
description: all four SeaFuse nodes for lockstep replay of the shipped bags
shutdown_timeout_s: 15.0
env: {OMP_NUM_THREADS: "1"}
defaults:
  respawn: false                    # a crash must show in the demo, not be hidden by a respawn
  parameters:
    node.diagnostics_period_s: 1.0
nodes:
  tf:                               # the rig's extrinsics on /tf_static (base_link -> camera_optical, lidar, radar)
    executable: sensor_tf_node
    class: seafuse_ros.nodes.sensor_tf_node:SensorTfNode
    parameters: {sensors_file: sensors_usv.yaml}   # a path, or a file in ros_ws/config
  icp:
    executable: icp_node
    class: seafuse_fusion.nodes.icp_node:IcpNode
    params_files: [{path: icp.yaml, optional: true}]
    parameters:
      odometry.max_num_threads: 1   # KISS-ICP's parallel reductions are not bit-reproducible
      cloud_in_topic: /recon/cloud  # paper 002's chain: the trainer's surface cloud registered onto the LiDAR map
  matcher:
    executable: matcher_node
    class: seafuse_fusion.nodes.matcher_node:MatcherNode
    params_files: [{path: matcher.yaml, optional: true}]
    parameters:
      publish_overlay: true
      matching.threads: 1           # beside the detector / ICP on 2 cores: 2 threads stall each other (docs/launch.md)
  detector:
    executable: detector_node
    class: seafuse_fusion.nodes.detector_node:DetectorNode
    params_files: [{path: detector.yaml, optional: true}]
    parameters:
      radar_wait_s: 30.0            # lockstep: never let machine load turn a frame camera-only
  recon:
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    nice: 10                        # as onboard: the lockstep-driven nodes get the CPU first
    # glibc keeps freed tensor memory in per-thread arenas and raises its mmap threshold after big
    # frees, so a long-running trainer's RSS creeps up (soak: +21 % in 20 min). A fixed 16 MiB threshold
    # returns every large buffer to the OS on free (at 128 KiB the page faults halved the step rate:
    # docs/launch.md); two arenas bound the per-thread heaps.
    env: {MALLOC_MMAP_THRESHOLD_: "16777216", MALLOC_ARENA_MAX: "2"}
    # Trains continuously in its worker thread beside the lockstep-driven nodes (a lockstep step
    # per keyframe costs seconds of CPU here); the demo gives it a settle period after the bag.
    parameters:
      sensors_file: sensors_usv.yaml  # LiDAR depth (a replay uses the bag's own sensors.yaml)
      steps_per_keyframe: 0
      profile: budget               # 256 rays a step: smaller batches, more steps, better PSNR per CPU second here
      recon.threads: 1              # beside the other nodes a 2-thread step waits on its preempted thread (docs/launch.md)
      preview_period_s: 4.0
      export_period_s: 15.0
      resume: false                 # replays start from scratch (reproducible); onboard suites resume
