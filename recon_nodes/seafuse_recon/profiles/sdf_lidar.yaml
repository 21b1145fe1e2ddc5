# Ablation "+LiDAR" (paper 000 Table 3): signed distance field with the LiDAR depth loss and prior, no ambient head.
# Flat dotted ReconConfig names over the defaults.
field.mode: sdf
field.ambient_head: false
