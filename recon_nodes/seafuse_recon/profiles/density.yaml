# Ablation "density" (paper 000 Table 3): NeRF volume density, no LiDAR depth, no ambient head.
# Flat dotted ReconConfig names over the defaults; the node takes it as `profile: density`, the CLI as `--preset density`.
field.mode: density
loss.depth_weight: 0.0
field.ambient_head: false
