"""Ground truth of the matcher's correspondences on simulated bags (issue 38): where the scene point seen at a
camera pixel (image 0 of `seafuse_msgs/Correspondences`) lands in the LiDAR ambient image (image 1), from the
camera's z-depth (/gt/depth), its intrinsics, the true extrinsics (the bag's sensors.yaml) and the ambient
image's projection model: the pinhole ambient view (tidal_flat) or the spinning LiDAR's panorama (harbor),
whose pixel -> beam model is the simulator's own (`seafuse_bags.sim.sensors.lidar_directions`, inverted here),
columns fired along the sweep from the interpolated pose as the simulator fires them.

Plain NumPy (no rclpy), vectorised over points. A point without valid depth (no hit, or a depth edge inside
its bilinear cell) or one projecting outside the ambient image is unscorable: `GroundTruth.scorable` is False.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from seafuse_bags.sim.geometry import interpolate_poses, invert, rotation_exp, transform_points
from seafuse_bags.sim.sensors import LidarConfig, lidar_directions
from seafuse_common.config import ConfigError
from seafuse_common.sensors import sensor_intrinsics, sensors_extrinsic


@dataclass(frozen=True)
class AmbientModel:
    """Projection of the ambient image (its sensor frame -> pixels): a pinhole (k) or a panorama (beam angles)."""

    width: int
    """Image width, pixels (panorama: columns)."""
    height: int
    """Image height, pixels (panorama: rings)."""
    k: np.ndarray | None = None
    """[3 x 3] intrinsics of a pinhole view (optical axes), None for a panorama."""
    azimuths: np.ndarray | None = None
    """[width] azimuth of each panorama column in the lidar frame, radians (evenly spaced, decreasing)."""
    elevations: np.ndarray | None = None
    """[height] elevation of each panorama row, radians (evenly spaced, decreasing: row 0 is the highest)."""
    scan_period_s: float = 0.0
    """Duration of one panorama sweep, seconds (column c fires c / width of it after the stamp)."""

    @property
    def panoramic(self) -> bool:
        """True for a spinning LiDAR's panorama."""
        return self.k is None

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points [N x 3] in the sensor frame -> (pixels [N x 2], inside [N] bool: in front and on the image)."""
        points = np.asarray(points, np.float64).reshape(-1, 3)
        if self.panoramic:
            return self._project_panorama(points)
        z = points[:, 2]
        front = z > 1e-9
        hom = points @ self.k.T
        uv = hom[:, :2] / np.where(front, z, 1.0)[:, None]
        inside = front & self._on_image(uv)
        return np.where(front[:, None], uv, np.nan), inside

    def _project_panorama(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        az = np.arctan2(points[:, 1], points[:, 0])
        el = np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]))
        az_step = (self.azimuths[0] - self.azimuths[-1]) / max(self.width - 1, 1)
        el_step = (self.elevations[0] - self.elevations[-1]) / max(self.height - 1, 1)
        u = np.mod((self.azimuths[0] - az) / az_step + 0.5, self.width) - 0.5  # columns wrap: u in [-0.5, W - 0.5)
        v = (self.elevations[0] - el) / el_step
        uv = np.stack([u, v], axis=1)
        defined = np.linalg.norm(points, axis=1) > 1e-9
        return uv, defined & self._on_image(uv)

    def _on_image(self, uv: np.ndarray) -> np.ndarray:
        u, v = uv[:, 0], uv[:, 1]
        with np.errstate(invalid="ignore"):
            return (u >= -0.5) & (u <= self.width - 0.5) & (v >= -0.5) & (v <= self.height - 0.5)


def pinhole_model(*, k: np.ndarray, width: int, height: int) -> AmbientModel:
    """A pinhole ambient view (pixel centres at integer coordinates, as the simulator's `pinhole_rays`)."""
    return AmbientModel(width=int(width), height=int(height), k=np.asarray(k, np.float64).reshape(3, 3))


def panorama_model(*, lidar: LidarConfig) -> AmbientModel:
    """The panoramic ambient image of a simulated spinning LiDAR, from the simulator's beam directions.

    Raises:
        ConfigError: the beams are not evenly spaced in azimuth and elevation (the inversion assumes it).
    """
    dirs, azimuths = lidar_directions(lidar)
    elevations = np.arcsin(np.clip(dirs[:, 0, 2], -1.0, 1.0))
    for name, angles in (("azimuth", azimuths), ("elevation", elevations)):
        if len(angles) > 2 and not np.allclose(np.diff(angles), np.diff(angles)[0], atol=1e-9):
            raise ConfigError(f"lidar {name}s are not evenly spaced: the panorama cannot be inverted")
    return AmbientModel(width=lidar.columns, height=lidar.rings, azimuths=np.asarray(azimuths, np.float64),
                        elevations=elevations, scan_period_s=float(lidar.scan_period_s))  # fmt: skip


@dataclass(frozen=True)
class Rig:
    """What the ground truth needs of a simulated rig (sensors.yaml)."""

    camera_k: np.ndarray
    """[3 x 3] camera intrinsics."""
    base_to_camera: np.ndarray
    """[4 x 4] base_link -> camera_optical."""
    base_to_ambient: np.ndarray
    """[4 x 4] base_link -> the ambient image's sensor frame (pinhole: optical axes; panorama: the lidar frame)."""
    ambient: AmbientModel
    """Projection of the ambient image."""

    @property
    def ambient_from_camera(self) -> np.ndarray:
        """[4 x 4] camera_optical -> ambient sensor frame (X_ambient = T X_camera)."""
        return invert(self.base_to_ambient) @ self.base_to_camera


def load_rig(sensors_file: str | Path) -> Rig:
    """The rig of a simulated bag's sensors.yaml: frames.ambient (with intrinsics) is a pinhole ambient view,
    else the ambient image is the panorama of frames.lidar (config: rings, columns, vfov_deg, scan_period_s).

    Raises:
        ConfigError: the file lacks camera intrinsics, an extrinsic, or the ambient image's model.
    """
    camera = sensor_intrinsics(sensors_file, "camera")
    if camera is None:
        raise ConfigError(f"sensors_file {sensors_file}: no frames.camera.intrinsics")
    camera_k = camera[0]
    base_to_camera = sensors_extrinsic(sensors_file, "camera")
    ambient = sensor_intrinsics(sensors_file, "ambient")
    if ambient is not None:
        model = pinhole_model(k=ambient[0], width=ambient[1], height=ambient[2])
        return Rig(camera_k, base_to_camera, sensors_extrinsic(sensors_file, "ambient"), model)
    try:
        cfg = yaml.safe_load(Path(sensors_file).read_text())["frames"]["lidar"]["config"]
        lidar = LidarConfig(rings=int(cfg["rings"]), columns=int(cfg["columns"]),
                            vfov_deg=tuple(float(v) for v in cfg["vfov_deg"]),
                            scan_period_s=float(cfg.get("scan_period_s", 0.1)))  # fmt: skip
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"sensors_file {sensors_file}: no frames.lidar.config for the panorama ({exc})") from exc
    return Rig(camera_k, base_to_camera, sensors_extrinsic(sensors_file, "lidar"), panorama_model(lidar=lidar))


def sweep_motion(*, rig: Rig, velocity: np.ndarray, angular_velocity: np.ndarray) -> np.ndarray:
    """[4 x 4] pose of the ambient sensor at the end of a panorama sweep in its frame at the stamp, for a platform
    moving with a constant body twist over the sweep (/gt/odom: linear and angular velocity in base_link)."""
    dt = rig.ambient.scan_period_s
    base_motion = np.eye(4)
    base_motion[:3, :3] = rotation_exp(np.asarray(angular_velocity, np.float64).reshape(1, 3) * dt)[0]
    base_motion[:3, 3] = np.asarray(velocity, np.float64) * dt
    return invert(rig.base_to_ambient) @ base_motion @ rig.base_to_ambient


@dataclass(frozen=True)
class GroundTruth:
    """True ambient-image positions of camera points."""

    uv: np.ndarray
    """[N x 2] ambient-image pixels (NaN where undefined)."""
    has_depth: np.ndarray
    """[N] bool: the camera depth is valid around the point."""
    inside: np.ndarray
    """[N] bool: the point has depth and projects onto the ambient image."""

    @property
    def scorable(self) -> np.ndarray:
        """[N] bool: valid depth and on the ambient image."""
        return self.inside


def camera_points(*, points: np.ndarray, depth: np.ndarray, camera_k: np.ndarray,
                  depth_tolerance: float = 0.05) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Camera pixels [N x 2] -> (scene points [N x 3] in camera_optical, valid [N] bool) from the z-depth image
    (0 or non-finite = no hit). Inverse depth is interpolated bilinearly (exact on a plane); a point is invalid
    when one of its 4 neighbours has no depth or their depths differ by more than depth_tolerance (relative)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    h, w = depth.shape
    inside = (pts[:, 0] >= 0) & (pts[:, 0] <= w - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= h - 1)
    x0 = np.clip(np.floor(np.nan_to_num(pts[:, 0])), 0, max(w - 2, 0)).astype(np.int64)
    y0 = np.clip(np.floor(np.nan_to_num(pts[:, 1])), 0, max(h - 2, 0)).astype(np.int64)
    fx, fy = pts[:, 0] - x0, pts[:, 1] - y0
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    d = np.stack([depth[y0, x0], depth[y0, x1], depth[y1, x0], depth[y1, x1]], axis=1).astype(np.float64)
    good = np.isfinite(d) & (d > 0)
    valid = inside & good.all(axis=1)
    d = np.where(good, d, 1.0)
    valid &= d.max(axis=1) <= d.min(axis=1) * (1.0 + depth_tolerance)
    weights = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    z = 1.0 / np.sum(weights / d, axis=1)
    k = np.asarray(camera_k, np.float64)
    rays = np.stack([(pts[:, 0] - k[0, 2]) / k[0, 0], (pts[:, 1] - k[1, 2]) / k[1, 1], np.ones(len(pts))], axis=1)
    return rays * z[:, None], valid


def ground_truth_positions(
    *,
    points: np.ndarray,
    depth: np.ndarray,
    rig: Rig,
    sweep: np.ndarray | None = None,
    depth_tolerance: float = 0.05,
    iterations: int = 3,
) -> GroundTruth:
    """True ambient-image pixels of camera pixels `points` [N x 2] (OpenCV convention: the centre of the top-left
    pixel is (0, 0)), from the camera's z-depth image `depth` [H x W] (metres, 0 = no hit).

    For a panorama, `sweep` (`sweep_motion`) moves the sensor along the sweep: column c sees the scene from the
    pose interpolated at c / width of it (the simulator's `render_lidar`); the column a point lands in and its
    firing pose are solved by `iterations` fixed-point steps. None: the sensor stands still during the sweep.

    Args:
        points: [N x 2] camera pixels (u right, v down).
        depth: [H x W] camera z-depth, metres.
        rig: camera intrinsics, extrinsics and the ambient model (`load_rig`).
        sweep: [4 x 4] sensor pose at the sweep's end in its frame at the stamp, or None.
        depth_tolerance: relative depth spread within a point's bilinear cell beyond which it is unscorable.
        iterations: fixed-point steps of the sweep's column (panorama with `sweep` only).

    Raises:
        ValueError: points is not [N x 2] or depth is not a 2-D image.
    """
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or np.ndim(depth) != 2:
        raise ValueError(f"points must be [N x 2] and depth [H x W] (got {points.shape}, {np.shape(depth)})")
    xyz, has_depth = camera_points(points=points, depth=np.asarray(depth), camera_k=rig.camera_k,
                                   depth_tolerance=depth_tolerance)  # fmt: skip
    sensor_xyz = transform_points(rig.ambient_from_camera, xyz)
    uv, inside = rig.ambient.project(sensor_xyz)
    if sweep is not None and rig.ambient.panoramic and len(points):
        width = rig.ambient.width
        column_poses = interpolate_poses(np.eye(4), np.asarray(sweep, np.float64), np.arange(width) / width)
        for _ in range(iterations):
            column = np.clip(np.rint(np.nan_to_num(uv[:, 0])), 0, width - 1).astype(np.int64)
            pose = column_poses[column]  # the column's firing pose in the stamp's frame: X_column = R^T (X - t)
            moved = np.einsum("nji,nj->ni", pose[:, :3, :3], sensor_xyz - pose[:, :3, 3])
            uv, inside = rig.ambient.project(moved)
    uv = np.where((has_depth & np.isfinite(uv).all(axis=1))[:, None], uv, np.nan)
    return GroundTruth(uv=uv, has_depth=has_depth, inside=inside & has_depth)
