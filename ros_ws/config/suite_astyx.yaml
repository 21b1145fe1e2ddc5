# Astyx HiRes2019 replay (car, 4D imaging radar + front camera): the detector alone.
#   seafuse bag import astyx ../shared/data/real/astyx_hires2019 -o out/astyx_val --frames 240-299
#   seafuse launch suite_astyx.yaml      # and in another shell: seafuse bag play out/astyx_val
# Schema: docs/launch.md.
suite: astyx
description: automotive radar-camera BEV detection on imported Astyx HiRes2019 frames (CC BY-NC-SA 4.0 network)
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
    parameters: {sensors_file: sensors_astyx.yaml}   # a path, or a file in ros_ws/config
  detector:                         # /radar/points (x, y, z, doppler, magnitude) + /camera/image_raw -> /detector/*
    executable: detector_node
    class: seafuse_fusion.nodes.detector_node:DetectorNode
    params_files: [{path: detector.yaml, optional: true}, detector_astyx.yaml]
