# Captures whose content lies inside the scene box (an object, a survey of the ground): the occupancy grid keeps
# only cells at least 30 % opaque, so the samples concentrate on the surfaces. Open scenes whose far content is
# painted as faint density in the box (a harbour's horizon) need the default (docs/recon.md, the occupancy study).
# Flat dotted ReconConfig names over the defaults; the node takes it as `profile: bounded`, the CLI as
# `--preset bounded`.
sampler.occupancy_threshold: 0.3
