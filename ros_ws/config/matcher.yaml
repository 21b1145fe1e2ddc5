# Parameters of the cross-modal matcher node (seafuse_fusion.nodes.matcher_node.MatcherNodeConfig).
cross_modal_matcher:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    camera_topic: /camera/image_raw
    ambient_topic: /lidar/ambient
    publish_overlay: false          # /matcher/overlay: side-by-side matches, inliers green
    saturated_fraction: 0.5         # reject images with more pixels than this at the dtype maximum
    profile: ""                     # matching profile over these values: budget, paper000 or a YAML path (matcher/profiles)
    matching.checkpoint: ""         # empty = shipped seafuse_fusion/matcher/checkpoints/matcher.pt
    matching.extra_checkpoints: []  # further networks whose fits join the pool, e.g. [matcher_rotary.pt]
    matching.max_side: 256          # images resized so the longer side is this (px, multiple of 16)
    matching.max_keypoints: 768
    matching.search: dense          # dense descriptor correlation over rotations x dense.scales x shifts, then matching.polish
    matching.rotations: [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0, 170.0, 180.0, 190.0, 200.0, 210.0, 220.0, 230.0, 240.0, 250.0, 260.0, 270.0, 280.0, 290.0, 300.0, 310.0, 320.0, 330.0, 340.0, 350.0]  # deg, every 10 deg (any mount roll)
    matching.dense.scales: [0.8, 0.9, 1.0, 1.12, 1.25]  # scale factors of image 1's descriptor map searched
    matching.dense.components: 12   # principal axes of image 0's descriptors correlated (0 = all 64)
    matching.dense.hypotheses: 10   # best (rotation, scale, shift) peaks verified densely
    matching.dense.min_overlap: 0.5  # least fraction of image 0's cells overlapping image 1 at a shift
    matching.dense.network: search16.pt  # the search's distilled width-16 local head (distill.py); empty = the primary network's
    matching.dense.precision: auto  # bfloat16 where the CPU has it in hardware (AVX512-BF16 / AMX), else float32
    matching.refine_top: 0          # best distinct fits matched again by the attention matcher on refine_canvases (0 = off)
    matching.refine_canvases: [rotation, aligned]  # with refine_top > 0: image 1 turned by the fit's angle, and warped onto image 0 by the fit
    matching.polish.enabled: true   # pattern search of the chosen fit on the CFOG score, then guided matches (Correspondences)
    matching.polish.method: quadratic  # each round 8 +-step trials and the parabola vertices (or coordinate)
    matching.polish.first_round_repeats: 2  # the first round again while its best moved a full step
    matching.polish.seeds: 1        # best distinct fits polished
    matching.polish.side: 128       # px, longer side of image 0 for the search's score
    matching.polish.max_evals: 40   # score evaluations per polish
    matching.polish.rounds: 2       # step-halving rounds
    matching.polish.rotation_step_deg: 4.0
    matching.polish.scale_step: 0.04   # first step of the log scale
    matching.polish.shift_step: 0.02   # first shift step, fraction of image 1's longer side
    matching.rotation_candidates: 0   # search: rotations only; 0 = every rotation
    matching.sources: [attention, descriptor]   # match sources fitted per rotation (attention, attention_local, descriptor)
    matching.models: [similarity]   # motion models fitted per source: homography and/or similarity
    matching.match_threshold: 0.0   # minimum dual-softmax probability of a mutual-nearest match
    matching.semantic: trained      # trained | none | plain_cnn (ablation)
    matching.threads: 2             # torch threads and worker threads of the dense scores / polishes (2 cores)
    matching.homography.threshold_px: 4.0             # px of image 1 at the processing size (max_side)
    matching.homography.similarity_threshold_px: 8.0  # one keypoint cell
    matching.homography.min_matches: 4
    matching.homography.min_inliers: 4
    matching.verify.enabled: true   # the dense CFOG score picks the fit (false: most inliers wins)
    matching.verify.side: 256       # px, longer side of image 0 for the score
    matching.verify.sigma_px: 3.0   # smoothing of the oriented-gradient channels, px at verify.side
    matching.verify.harmonics: 2    # the score on 5 orientation Fourier components of the 9 channels (0 = the channels)
    tracking.enabled: true          # each pair starts from the previous pair's fits (polished); false = every pair searched in full
    tracking.min_score_ratio: 0.7   # the tracked fit is kept while its dense score is >= this x the last search's
    tracking.min_score: 0.05        # ... and >= this (right fits score 0.15-0.45, wrong ones ~0-0.05)
    tracking.full_every: 5          # a full search at least every this many pairs, competing with the tracks (0 = only on failure)
    tracking.polish_rounds: 2       # the tracks' polish: the last two rounds of the search's (matching.polish)
    tracking.polish_max_evals: 20
    tracking.polish_method: coordinate  # the search the tracks' steps were chosen with
    tracking.rotation_step_deg: 1.0
    tracking.scale_step: 0.01
    tracking.shift_step: 0.005
    pairing.tolerance_s: 0.05       # camera/ambient stamps further apart do not pair
    pairing.stale_s: 1.0            # unpaired images older than this are dropped and counted
    pairing.queue: 8
    panorama.enabled: true          # crop a panoramic (rings x columns) ambient image to the camera sector
    panorama.camera_azimuth_deg: 0.0  # extrinsic guess: camera axis azimuth in the LiDAR frame
    panorama.camera_hfov_deg: 90.0
