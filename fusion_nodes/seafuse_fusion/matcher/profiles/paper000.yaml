# Paper 000's attention matcher (semantic candidate sets, candidate cross-attention) on every 15 deg of image 1,
# both shipped networks, every fit verified by the dense score and the best two refined on aligned canvases; no
# dense search, no polish. The bench's "paper method" row; 20-30 s a 512 px pair on 2 cores.
# Flat dotted MatchingConfig names over the node defaults (matching_config.load_profile("paper000")).
search: rotations
rotations: [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 135.0, 150.0, 165.0, 180.0, 195.0, 210.0, 225.0, 240.0, 255.0, 270.0, 285.0, 300.0, 315.0, 330.0, 345.0]  # deg
extra_checkpoints: [matcher_rotary.pt]
sources: [attention, attention_local, descriptor]
refine_top: 2
threads: 1
verify.harmonics: 0          # the score on the 9 orientation channels
dense.network: ""            # unused without the dense search: nothing extra loaded
polish.enabled: false
