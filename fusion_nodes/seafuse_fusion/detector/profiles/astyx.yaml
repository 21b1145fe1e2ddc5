# RCF-Free for the Astyx HiRes2019 rig (automotive 4D imaging radar + 2048 x 618 front camera):
# the DetectorConfig fields that differ from the simulator's defaults, flat dotted names.
# `seafuse detect train --format astyx` starts from this file; the checkpoint then stores the whole config.
classes: [car]
encoder.range_m: 80.0               # m, half side of the radar raster
encoder.size: 512                   # cells: 0.3125 m (the 4D radar resolves a car's outline)
encoder.mean_values: true           # height and magnitude as weighted means per cell, not sums
encoder.value_channel: rcs          # height, density, return magnitude (V_r is not ego-motion compensated)
encoder.intensity_field: magnitude  # the Astyx "Mag" column
grid.x_max: 80.0                    # m
grid.y_half: 40.0                   # m
grid.cells_x: 64                    # 1.25 m cells
grid.cells_y: 64
model.image_width: 512              # px (the 2048 x 618 image resized)
model.image_height: 152
model.nominal_hfov_deg: 58.8        # 2 atan(1024 / 1818): the intrinsics' field of view, no extrinsic
model.depth_bins: 64
model.attn_pool: 2                  # cross-attention on 32 x 32 queries, 16 x 16 keys
model.lift_heights_m: [0.0, 0.8, 1.6]  # m, cell heights the calibrated-lift baseline projects (cars)
post.radar_refine_classes: []       # the centre refinement is for 1 m buoys
post.radar_position_m: [0.0, 0.0]   # base_link is the radar frame
