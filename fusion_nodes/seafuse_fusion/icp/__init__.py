"""ICP aligner core (no rclpy): cloud-to-cloud registration, LiDAR odometry on KISS-ICP,
degeneracy detection from the registration Hessian, and cloud distance metrics (paper 002)."""

from seafuse_fusion.icp.config import IcpConfig, IcpNodeConfig, OdometryConfig, RegistrationConfig
from seafuse_fusion.icp.registration import CloudRegistrar, PreparedCloud, RegistrationResult

__all__ = [
    "CloudRegistrar",
    "IcpConfig",
    "IcpNodeConfig",
    "OdometryConfig",
    "PreparedCloud",
    "RegistrationConfig",
    "RegistrationResult",
]
