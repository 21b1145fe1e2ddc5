# Parameters of the cross-modal matcher node (seafuse_fusion.nodes.matcher_node.MatcherNodeConfig): the
# user-facing ones; the algorithm (matching.*, tracking.*, pairing.*) comes from `profile`, a YAML file of flat
# dotted names over the defaults (docs/parameters.md lists both). Values here are the defaults.
cross_modal_matcher:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    profile: ""                     # budget, paper000 (matcher/profiles) or a YAML path; "" = the defaults
    camera_topic: /camera/image_raw
    ambient_topic: /lidar/ambient
    lidar_topic: /lidar/points      # the scan of a panoramic ambient image: its range removes the parallax; "" = none
    publish_overlay: false          # /matcher/overlay: side-by-side matches, inliers green
    matching.checkpoint: ""         # empty = shipped seafuse_fusion/matcher/checkpoints/matcher.pt
    matching.threads: 2             # torch threads and worker threads of the dense scores / polishes (2 cores)
    tracking.enabled: true          # each pair starts from the previous pair's fits (polished); false = every pair searched in full
    pairing.tolerance_s: 0.05       # camera/ambient stamps further apart do not pair
    sensors_file: ""                # the rig's sensors.yaml: the panorama guess below from its camera and lidar
    panorama.enabled: true          # a panoramic (rings x columns) ambient image gets the guessed camera's projection
    panorama.camera_azimuth_deg: 0.0  # extrinsic guess: camera axis azimuth in the LiDAR frame (left positive)
    panorama.camera_elevation_deg: 0.0  # extrinsic guess: camera axis elevation in the LiDAR frame (down negative)
    panorama.camera_hfov_deg: 90.0  # intrinsic guess: the camera's horizontal field of view
    panorama.rows_elevation_deg: [22.5, -22.5]  # the LiDAR's first and last ring
