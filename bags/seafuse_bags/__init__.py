"""SeaFuse bag tooling (record, play, info, import, replay) and the sensor simulator.

Modules that import rclpy live in `seafuse_bags.ros`; everything else is plain Python/NumPy.
"""

__version__ = "0.1.0"
