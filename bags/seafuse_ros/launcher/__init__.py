"""Suite launcher core (no rclpy): suite files, command lines, the process manager.

`seafuse launch` (seafuse_ros.launch) is the command-line front end; single-process mode lives in
seafuse_ros.multi_node because it needs rclpy.
"""

from seafuse_ros.launcher.suite import NodeSpec, RespawnPolicy, Suite, SuiteError, load_suite

__all__ = ["NodeSpec", "RespawnPolicy", "Suite", "SuiteError", "load_suite"]
