# Ablation "full" (paper 000 Table 3): signed distance field, LiDAR depth and joint pose refinement.
# Flat dotted ReconConfig names over the defaults.
field.mode: sdf
pose.refine: true
