# Budget profile of the cross-modal matcher: the node default with every cost knob of the dense search turned
# down. Flat dotted MatchingConfig names over the defaults (matching_config.load_profile("budget")); the node
# takes it as `profile: budget`, the CLI as `seafuse match eval DIR --profile budget`.
max_side: 192                # px, longer side of the processed images
rotations: [0.0, 12.0, 24.0, 36.0, 48.0, 60.0, 72.0, 84.0, 96.0, 108.0, 120.0, 132.0, 144.0, 156.0, 168.0, 180.0, 192.0, 204.0, 216.0, 228.0, 240.0, 252.0, 264.0, 276.0, 288.0, 300.0, 312.0, 324.0, 336.0, 348.0]  # deg, every 12 deg
dense.hypotheses: 6          # dense peaks verified
dense.components: 16         # principal axes correlated
dense.network: ""            # the primary network searches (search16.pt was distilled at 256 px)
verify.side: 192             # px, the verifier's image-0 side
verify.sigma_px: 2.25        # px, CFOG smoothing at 192 px
polish.method: coordinate    # trials kept as they improve
polish.side: 96              # px, the polish's score
polish.max_evals: 24         # score evaluations per polish
polish.rounds: 4             # step-halving rounds
polish.seeds: 2              # best distinct fits polished
