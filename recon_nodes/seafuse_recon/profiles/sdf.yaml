# Ablation "+SDF" (paper 000 Table 3): signed distance field without any depth (neither loss nor prior), no ambient head.
# Flat dotted ReconConfig names over the defaults.
field.mode: sdf
loss.depth_weight: 0.0
loss.sdf_depth_weight: 0.0
field.ambient_head: false
