# Parameters of the RCF-Free BEV detector node (seafuse_fusion.nodes.detector_node.DetectorNodeConfig).
bev_detector:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    image_topic: /camera/image_raw   # CompressedImage on <image_topic>/compressed with image_transport compressed
    radar_topic: /radar/points
    image_transport: raw
    checkpoint: ""            # empty = shipped seafuse_fusion/detector/checkpoints/rcf_free.pt
    score_threshold: 0.3
    radar_refine: true        # buoy centres onto their radar returns (detector/refine.py)
    pair_max_dt_s: 0.05       # camera/radar stamps further apart than this do not pair
    radar_wait_s: 0.3         # an image without radar after this is processed camera-only
    publish_bev_image: false
    frame_id: base_link
    threads: 1                # 1 beats 2 beside the matcher and ICP (OpenMP barrier stalls: bench-suite p95 174 -> 76 ms)
