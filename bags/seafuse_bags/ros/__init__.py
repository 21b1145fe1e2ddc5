"""ROS 2 plumbing shared by SeaFuse nodes: converters, diagnostics, parameters, node main."""
