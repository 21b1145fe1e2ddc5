"""Configuration of the reconstruction trainer node: its ROS parameters (USER_PARAMETERS) and its profile."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import ClassVar

from seafuse_common.config import require
from seafuse_common.profiles import UserParameters
from seafuse_recon.config import ReconConfig, profile_values


@dataclass
class TrainerNodeConfig:
    """Topics, timing and outputs of the trainer node (the algorithm is under `recon.`); USER_PARAMETERS are its
    ROS parameters, a profile sets the rest."""

    USER_PARAMETERS: ClassVar[UserParameters] = UserParameters(
        names=(
            "image_topic", "camera_info_topic", "pose_topic", "pose_is_odometry", "lidar_topic", "sensors_file",
            "stamp_tolerance_s", "steps_per_keyframe", "aabb", "status_period_s", "preview_period_s",
            "export_period_s", "output_dir", "checkpoint_period_s", "resume", "frame_id", "recon.threads",
        ),
        load=profile_values,
        section="recon",
    )  # fmt: skip

    recon: ReconConfig = dc_field(default_factory=ReconConfig)
    profile: str = ""
    """Profile of the other fields: budget, bounded, density, sdf, sdf_lidar, full (seafuse_recon/profiles) or a YAML path."""
    image_topic: str = "/camera/image_raw"
    """Camera image (rgb8 / bgr8 / mono8)."""
    camera_info_topic: str = "/camera/camera_info"
    """CameraInfo of the image."""
    pose_topic: str = "/camera/pose"
    """Pose of camera_optical in map (PoseStamped), or an Odometry topic when pose_is_odometry."""
    pose_is_odometry: bool = False
    """Subscribe nav_msgs/Odometry on pose_topic instead of PoseStamped."""
    lidar_topic: str = "/lidar/points"
    """LiDAR PointCloud2 projected into the camera as depth (needs sensors_file)."""
    sensors_file: str = ""
    """The rig's sensors.yaml (a path, or a file in ros_ws/config): its camera and lidar give the LiDAR depth; empty: none."""
    stamp_tolerance_s: float = 0.05
    """Maximum stamp difference when associating image, CameraInfo, pose and LiDAR, seconds."""
    steps_per_keyframe: int = 0
    """Steps trained in the image callback per new keyframe (lockstep replay), >= 0; 0 = a worker thread trains."""
    worker_pause_s: float = 0.02
    """Pause of the worker thread between steps so the executor and other nodes are not starved."""
    pending_timeout_s: float = 1.0
    """An image still lacking CameraInfo or pose this long after a newer image is rejected."""
    init_keyframes: int = 3
    """Keyframes collected before the scene box is fixed and training starts."""
    aabb: list[float] = dc_field(default_factory=list)
    """Scene box [xmin, ymin, zmin, xmax, ymax, zmax] in map; empty: measured (cameras, LiDAR depth), grown as needed."""
    status_period_s: float = 1.0
    """Period of /recon/status, seconds."""
    preview_period_s: float = 5.0
    """Period of the held-out preview render and PSNR evaluation, seconds."""
    preview_scale: float = 0.5
    """Preview / held-out evaluation resolution as a fraction of the camera image."""
    export_period_s: float = 20.0
    """Period of the surface cloud and mesh publications, seconds."""
    max_marker_triangles: int = 20000
    """Triangles sent in the mesh Marker at most (uniformly sub-sampled)."""
    output_dir: str = "/tmp/seafuse_recon"
    """Directory of checkpoint.pt (periodic and service) and of the PLY exports."""
    checkpoint_period_s: float = 30.0
    """Period of the automatic checkpoint output_dir/checkpoint.pt (also on shutdown), seconds, >= 0; 0 = off."""
    resume: bool = True
    """Continue from output_dir/checkpoint.pt when it fits this config (else renamed checkpoint.pt.refused)."""
    frame_id: str = "map"
    """Frame of the reconstruction outputs."""

    def validate(self) -> None:
        require(len(self.aabb) in (0, 6), "aabb must have 0 or 6 values")
        require(self.stamp_tolerance_s >= 0, "stamp_tolerance_s must be >= 0")
        require(self.steps_per_keyframe >= 0, "steps_per_keyframe must be >= 0")
        require(self.worker_pause_s >= 0, "worker_pause_s must be >= 0")
        require(self.pending_timeout_s >= 0, "pending_timeout_s must be >= 0")
        require(self.init_keyframes >= 1, "init_keyframes must be >= 1")
        for name in ("status_period_s", "preview_period_s", "export_period_s"):
            require(getattr(self, name) > 0, f"{name} must be > 0")
        require(0 < self.preview_scale <= 1, "preview_scale must be in (0, 1]")
        require(self.max_marker_triangles >= 1, "max_marker_triangles must be >= 1")
        require(self.checkpoint_period_s >= 0, "checkpoint_period_s must be >= 0 (0 disables it)")
        require(bool(self.output_dir), "output_dir must not be empty")
