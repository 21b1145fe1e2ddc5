"""ROS-facing helpers of the reconstruction (message types allowed here, not in the core)."""
