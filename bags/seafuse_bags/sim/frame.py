"""What a simulated scene yields per time step: `Frame` (arrays only) and ground-truth `Box`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CLASS_NAMES: tuple[str, ...] = ("boat", "buoy", "debris", "object")
"""Class index -> label of ground-truth boxes (BevBox.class_id / label)."""


@dataclass
class Box:
    """Ground-truth 3D box of one object, in base_link (x forward, y left, z up)."""

    label: str
    """Class label, one of CLASS_NAMES."""
    class_id: int
    """Index of label in CLASS_NAMES."""
    center: np.ndarray
    """[3] box centre in base_link, metres."""
    size: np.ndarray
    """[3] length (along yaw), width, height, metres."""
    yaw: float
    """Heading of the length axis about base_link +z, radians in (-pi, pi]."""
    velocity: np.ndarray
    """[3] object velocity over ground, expressed in base_link axes, m/s."""
    object_id: int
    """Scene object index (matches the object ids of the sensor returns)."""

    def contains(self, points: np.ndarray, *, margin: float = 0.0) -> np.ndarray:
        """[N] bool: which base_link points [N x 3] lie inside the box (grown by margin)."""
        d = points - self.center
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], -1)
        return np.all(np.abs(local) <= self.size / 2 + margin, axis=1)


@dataclass
class Frame:
    """All sensor data and ground truth of one time step (None where a sensor is absent)."""

    scene: str
    """Scene name."""
    index: int
    """Frame number from the start of `frames()`."""
    stamp_ns: int
    """Stamp of every sensor in this frame, nanoseconds."""
    base_pose: np.ndarray
    """[4 x 4] true map -> base_link pose."""
    base_velocity: np.ndarray
    """[3] true platform velocity in map, m/s."""
    base_angular_velocity: np.ndarray
    """[3] true body angular velocity in base_link, rad/s."""
    nav_pose: np.ndarray
    """[4 x 4] noisy GNSS/IMU map -> base_link pose (the pose prior)."""
    extrinsics: dict[str, np.ndarray] = field(default_factory=dict)
    """Sensor name -> [4 x 4] base_link -> sensor transform (camera: camera_optical axes)."""
    rgb: np.ndarray | None = None
    """[H x W x 3] uint8 camera image."""
    camera_k: np.ndarray | None = None
    """[3 x 3] camera intrinsics."""
    camera_pose: np.ndarray | None = None
    """[4 x 4] true map -> camera_optical pose."""
    camera_nav_pose: np.ndarray | None = None
    """[4 x 4] noisy map -> camera_optical pose (nav_pose times the camera extrinsic)."""
    depth: np.ndarray | None = None
    """[H x W] float32 z-depth of the camera, metres (0 = no hit)."""
    camera_object_id: np.ndarray | None = None
    """[H x W] int32 object id per camera pixel (-1 background/sky)."""
    lidar_points: np.ndarray | None = None
    """[N] structured (x, y, z, intensity float32, ring uint16, t float32) in the lidar frame."""
    lidar_object_id: np.ndarray | None = None
    """[N] object id per LiDAR point."""
    lidar_ambient: np.ndarray | None = None
    """uint16 ambient image: [rings x columns] panoramic, or [H x W] pinhole view (ambient_k set)."""
    ambient_k: np.ndarray | None = None
    """[3 x 3] intrinsics of a pinhole-like ambient view (tidal_flat), else None."""
    ambient_pose: np.ndarray | None = None
    """[4 x 4] true map -> ambient view pose (optical axes) for a pinhole ambient view."""
    lidar_pose: np.ndarray | None = None
    """[4 x 4] true map -> lidar pose at the scan start (the stamp); points are in the lidar frame at
    their own time t (motion-distorted like a real spinning LiDAR, see lidar_pose_end)."""
    lidar_pose_end: np.ndarray | None = None
    """[4 x 4] true map -> lidar pose one scan period after the stamp (pose at time t is interpolated)."""
    radar_points: np.ndarray | None = None
    """[N] structured (x, y, z, doppler, rcs) float32 in the radar frame."""
    radar_object_id: np.ndarray | None = None
    """[N] object id per radar point (-1 background, -2 multipath ghost, -3 sea clutter)."""
    radar_pose: np.ndarray | None = None
    """[4 x 4] true map -> radar pose."""
    boxes: list[Box] = field(default_factory=list)
    """Ground-truth boxes (base_link) of the objects near the platform."""
    homography: np.ndarray | None = None
    """[3 x 3] plane-induced camera -> ambient homography (p_ambient ~ H p_camera), tidal_flat."""

    @property
    def t(self) -> float:
        """Stamp in seconds."""
        return self.stamp_ns * 1e-9
