# Parameters of the cross-modal matcher node (seafuse_fusion.nodes.matcher_node.MatcherNodeConfig).
cross_modal_matcher:
  ros__parameters:
    node.diagnostics_period_s: 1.0
    camera_topic: /camera/image_raw
    ambient_topic: /lidar/ambient
    publish_overlay: false          # /matcher/overlay: side-by-side matches, inliers green
    saturated_fraction: 0.5         # reject images with more pixels than this at the dtype maximum
    matching.checkpoint: ""         # empty = shipped seafuse_fusion/matcher/checkpoints/matcher.pt
    matching.extra_checkpoints: []  # [matcher_rotary.pt]: the second shipped network joins the pool (2x time)
    matching.max_side: 256          # images resized so the longer side is this (px, multiple of 16)
    matching.max_keypoints: 768
    matching.search: dense          # dense descriptor correlation over rotations x dense.scales x shifts (then matching.polish); rotations = the networks on every rotation (CLI default, 20 s)
    matching.rotations: [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0, 170.0, 180.0, 190.0, 200.0, 210.0, 220.0, 230.0, 240.0, 250.0, 260.0, 270.0, 280.0, 290.0, 300.0, 310.0, 320.0, 330.0, 340.0, 350.0]  # every 10 deg (any mount roll); a rigid mount with search: rotations may use [0.0] (prev. default)
    matching.dense.scales: [0.8, 0.9, 1.0, 1.12, 1.25]  # scale factors of image 1's descriptor map searched (10 deg x 5 scales: docs/history/matcher.md "Finer grid")
    matching.dense.components: 12   # principal axes of image 0's descriptors correlated (0 = all 64; 16 until 2026-12-21: the same PCK@5, docs/history/matcher.md "Twelve principal axes")
    matching.dense.hypotheses: 10   # best (rotation, scale, shift) peaks verified densely (6 -> 10: test sim PCK@5 87.4 -> 93.7, docs/history/matcher.md)
    matching.dense.min_overlap: 0.5  # least fraction of image 0's cells overlapping image 1 at a shift (0.25 until 2026-12-21: small-overlap shifts won wrong peaks; 0.7 loses real ones, docs/history/matcher.md "Half the cells must overlap")
    matching.dense.network: search16.pt  # the search's distilled width-16 local head (distill.py; half the backbone time, docs/history/matcher.md); empty = the primary network's
    matching.dense.precision: auto  # local-head passes of a dense match: bfloat16 where the CPU has it in hardware (AVX512-BF16/AMX: ~0.75x the backbone time, same validation fits), else float32
    matching.refine_top: 0          # best distinct fits matched again by the attention matcher on refine_canvases (1 with [aligned]: the 12-19 00:30 default)
    matching.refine_canvases: [rotation, aligned]  # with refine_top > 0: image 1 turned by the fit's angle, and warped onto image 0 by the fit
    matching.polish.enabled: true   # pattern search of the chosen fit on the CFOG score, then guided matches (Correspondences)
    matching.polish.method: quadratic  # each round 8 +-step trials and the parabola vertex (coordinate: the 2026-12-21 search, ~31 scores a seed)
    matching.polish.first_round_repeats: 2  # the first round again while its best moved a full step
    matching.polish.seeds: 1        # best distinct fits polished (2: ~25 ms more; validation PCK@5 depth 87.8 -> 80.5, sim 93.3 -> 94.4)
    matching.polish.side: 128       # px, longer side of image 0 for the search's score
    matching.polish.max_evals: 40   # score evaluations (~0.9 ms each at 128 px; the quadratic search takes ~27)
    matching.polish.rounds: 2       # step-halving rounds (the coordinate search: 4)
    matching.polish.rotation_step_deg: 4.0
    matching.polish.scale_step: 0.04   # first step of the log scale
    matching.polish.shift_step: 0.02   # first shift step, fraction of image 1's longer side
    matching.rotation_candidates: 0   # 0 = run matcher + fit on every rotation (a raw-descriptor pre-selection of N is cheaper but less reliable)
    matching.sources: [attention, descriptor]   # match sources fitted per rotation; + attention_local (candidates from the local descriptors) at 1.5x the time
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
