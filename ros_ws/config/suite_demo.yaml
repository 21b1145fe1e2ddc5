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
  icp:
    executable: icp_node
    class: seafuse_fusion.nodes.icp_node:IcpNode
    params_files: [{path: icp.yaml, optional: true}]
  matcher:
    executable: matcher_node
    class: seafuse_fusion.nodes.matcher_node:MatcherNode
    params_files: [{path: matcher.yaml, optional: true}]
    parameters:
      publish_overlay: true
  detector:
    executable: detector_node
    class: seafuse_fusion.nodes.detector_node:DetectorNode
    params_files: [{path: detector.yaml, optional: true}]
  recon:
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    parameters:
      steps_per_keyframe: 20        # train in the callback: lockstep-deterministic
