# Budget profile of the cross-modal matcher: every cost knob of the dense search turned down
# (seafuse_fusion.matcher.presets.budget_matching). Layer it over matcher.yaml:
#   params_files: [matcher.yaml, matcher_budget.yaml]
# Measured against the default: docs/matcher.md, "Results".
cross_modal_matcher:
  ros__parameters:
    matching.max_side: 192            # px, longer side of the processed images
    matching.rotations: [0.0, 12.0, 24.0, 36.0, 48.0, 60.0, 72.0, 84.0, 96.0, 108.0, 120.0, 132.0, 144.0, 156.0, 168.0, 180.0, 192.0, 204.0, 216.0, 228.0, 240.0, 252.0, 264.0, 276.0, 288.0, 300.0, 312.0, 324.0, 336.0, 348.0]  # every 12 deg
    matching.dense.hypotheses: 6      # dense peaks verified
    matching.dense.components: 16     # principal axes correlated
    matching.dense.network: ""        # the primary network searches (search16.pt was distilled at 256 px)
    matching.verify.side: 192         # px, the verifier's image-0 side
    matching.verify.sigma_px: 2.25    # CFOG smoothing at 192 px (3.0 at 256 px)
    matching.verify.harmonics: 2      # the score on 5 orientation Fourier components (0 = the 9 channels)
    matching.polish.side: 96          # px, the polish's score
    matching.polish.max_evals: 24     # score evaluations per polish
    matching.polish.method: coordinate  # trials kept as they improve
    matching.polish.rounds: 4         # step-halving rounds
    matching.polish.seeds: 2          # best distinct fits polished
