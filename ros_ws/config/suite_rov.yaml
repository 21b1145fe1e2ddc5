# ROV (underwater): camera only - LiDAR and radar do not work underwater, so only the
# reconstruction trainer runs (camera + navigation poses).  `seafuse launch suite_rov.yaml`
# Schema: docs/launch.md.
suite: rov
description: underwater vehicle - camera-only reconstruction
shutdown_timeout_s: 10.0
nodes:
  recon:
    executable: recon_trainer
    class: seafuse_recon.nodes.trainer_node:ReconTrainerNode
    params_files: [{path: recon.yaml, optional: true}]
    parameters:
      node.diagnostics_period_s: 1.0
    respawn: true
    respawn_delay: 5.0
    max_respawns: -1                # a tethered ROV runs for days: keep restarting
    required: true
