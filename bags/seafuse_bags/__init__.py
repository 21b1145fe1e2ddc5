"""SeaFuse bag tooling, simulator, and the shared ROS plumbing used by every SeaFuse package.

Modules that import rclpy live in `seafuse_bags.ros` (and `seafuse_bags.nodes`); everything else
is plain Python/NumPy so algorithm cores can use it without a ROS runtime.
"""

__version__ = "0.1.0"
