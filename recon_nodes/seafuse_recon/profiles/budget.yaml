# Budget profile of the trainer: the node default with smaller ray batches, so more, cheaper steps on a shared
# 2-core machine (suite_demo.yaml). Flat dotted ReconConfig names over the defaults; the node takes it as
# `profile: budget`.
batch_rays: 256              # rays per optimisation step
sampler.occupancy_update_every: 32   # a grid update costs about 5 steps: refresh it less often
