# A small trainer for the node tests (ReconConfig names over the defaults): fast steps on shared cores.
batch_rays: 256
sampler.num_samples: 32
field.num_levels: 6
mesh_resolution: 32
