"""Panoramic ambient images (a spinning LiDAR's rings x columns): the guessed camera's projection into them.

No homography maps a camera image onto a cylinder, and a panorama's rows span several columns in angle (the
harbor rig: 3 deg a ring, 0.7 deg a column). `PanoramaView` is the pinhole view that a camera with the guessed
intrinsics and pose (the camera's image size, `camera_hfov_deg`, the optical axis at `camera_azimuth_deg` /
`camera_elevation_deg` in the LiDAR frame, level, its centre at `camera_position_m`; `guess_from_sensors` reads
them from the rig's sensors.yaml) has of the panorama, with the exact view -> panorama geometry. The node
publishes a grid of camera pixels (`grid_step_px`) projected through it, and no homography (`PANORAMA` status):
- with the LiDAR scan of the panorama (`ranged_correspondences`), each grid pixel inside a triangle of returns
  (projected into the view) gets their range interpolated, so the camera's offset from the LiDAR (parallax) is
  taken into account; pixels without returns around them (sky) are not published;
- without one (`nominal_correspondences`), the pixels are projected at infinite range.
Neither matches the view: on the harbor's sea, sky and 16 rings the dense score does not pin a fit down
(docs/matcher.md), so both rest on the rig's calibration.

Columns: azimuth 0 (the LiDAR's +x) at column (W - 1) / 2, azimuth rising to the left (REP-103) as the
column index falls; rows: the first row's beam at `rows_elevation_deg[0]`, the last at `[1]`, evenly spaced.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import Delaunay, QhullError
from scipy.spatial.transform import Rotation

from seafuse_common.config import require
from seafuse_common.sensors import sensor_intrinsics, sensor_to_sensor

OPTICAL_TO_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Optical axes (x right, y down, z forward) -> a body looking along +x (x forward, y left, z up)."""


@dataclass
class PanoramaConfig:
    """How a panoramic ambient image is handled: the guessed camera it is seen with, and its rows' beams."""

    enabled: bool = True
    """Publish the guessed camera's projection into a panoramic ambient image (width >= min_aspect * height)."""
    min_aspect: float = 4.0
    """Width / height ratio from which an ambient image is treated as panoramic, > 1."""
    camera_azimuth_deg: float = 0.0
    """Extrinsic guess: azimuth of the camera's optical axis in the LiDAR frame (0 = +x, left positive), deg."""
    camera_elevation_deg: float = 0.0
    """Extrinsic guess: elevation of the camera's optical axis in the LiDAR frame (negative = down), deg."""
    camera_hfov_deg: float = 90.0
    """Intrinsic guess: horizontal field of view of the camera, deg, (0, 180)."""
    camera_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Extrinsic guess: the camera's optical centre in the LiDAR frame (x, y, z), m."""
    rows_elevation_deg: tuple[float, float] = (22.5, -22.5)
    """Elevation of the first and of the last row's beam (the LiDAR's vertical field of view), deg, first > last."""
    grid_step_px: float = 4.0
    """Spacing of the published correspondences (a grid over the camera image), camera px, >= 1."""
    range_max_gap_px: float = 24.0
    """Longest side of a triangle of LiDAR returns whose range is interpolated inside it, camera px, > 0."""
    range_max_ratio: float = 2.0
    """Largest ratio of the farthest to the nearest return of such a triangle, >= 1."""

    def validate(self) -> None:
        require(self.min_aspect > 1, "panorama.min_aspect must be > 1")
        require(0 < self.camera_hfov_deg < 180, "panorama.camera_hfov_deg must be in (0, 180)")
        require(len(self.rows_elevation_deg) == 2, "panorama.rows_elevation_deg must hold two elevations")
        top, bottom = self.rows_elevation_deg
        require(
            90 >= top > bottom >= -90, "panorama.rows_elevation_deg must be [top, bottom], 90 >= top > bottom >= -90"
        )
        require(self.grid_step_px >= 1, "panorama.grid_step_px must be >= 1")
        require(len(self.camera_position_m) == 3, "panorama.camera_position_m must hold x, y, z")
        require(self.range_max_gap_px > 0, "panorama.range_max_gap_px must be > 0")
        require(self.range_max_ratio >= 1, "panorama.range_max_ratio must be >= 1")

    def is_panoramic(self, shape: tuple[int, ...]) -> bool:
        """True when an ambient image of this shape is handled as a panorama."""
        return self.enabled and shape[1] >= self.min_aspect * shape[0]


class PanoramaView:
    """The guessed camera's pinhole view of a panorama [rows x columns]: `render(panorama)` -> view image of
    the camera's size, `to_panorama(points)` -> panorama pixels of view pixels."""

    def __init__(self, config: PanoramaConfig, *, camera_size: tuple[int, int], panorama_size: tuple[int, int]):
        """camera_size, panorama_size: (width, height) in px."""
        self.config = config
        self.camera_size, self.panorama_size = camera_size, panorama_size
        width, height = camera_size
        focal = width / 2 / np.tan(np.radians(config.camera_hfov_deg) / 2)
        self.k = np.array([[focal, 0, (width - 1) / 2], [0, focal, (height - 1) / 2], [0, 0, 1.0]])
        self.k_inv = np.linalg.inv(self.k)
        turn = Rotation.from_euler("ZY", [config.camera_azimuth_deg, -config.camera_elevation_deg], degrees=True)
        self.rotation = turn.as_matrix() @ OPTICAL_TO_FORWARD  # view rays (optical) -> LiDAR frame
        ys, xs = np.mgrid[:height, :width].astype(np.float64)
        maps = self.to_panorama(np.stack([xs.ravel(), ys.ravel()], 1)).astype(np.float32)
        # cv2.remap needs contiguous maps (a strided column view of one [h x w x 2] array is misread)
        self._map_u, self._map_v = (np.ascontiguousarray(maps[:, i].reshape(height, width)) for i in (0, 1))
        self._on_rows = self.on_panorama(maps).reshape(height, width)

    def to_panorama(self, points: np.ndarray) -> np.ndarray:
        """View (= camera) pixels [N x 2] -> panorama pixels [N x 2] at infinite range (columns in [-0.5, W - 0.5),
        rows unclipped)."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        return self.directions_to_panorama(np.c_[points, np.ones(len(points))] @ self.k_inv.T @ self.rotation.T)

    def directions_to_panorama(self, directions: np.ndarray) -> np.ndarray:
        """Directions (or points) [N x 3] in the LiDAR frame -> panorama pixels [N x 2] (as `to_panorama`)."""
        directions = np.asarray(directions, np.float64).reshape(-1, 3)
        azimuth = np.arctan2(directions[:, 1], directions[:, 0])
        elevation = np.arctan2(directions[:, 2], np.hypot(directions[:, 0], directions[:, 1]))
        columns, rows = self.panorama_size
        top, bottom = np.radians(self.config.rows_elevation_deg)
        u = np.mod((columns - 1) / 2 - azimuth * columns / (2 * np.pi) + 0.5, columns) - 0.5
        v = (top - elevation) / (top - bottom) * (rows - 1)
        return np.stack([u, v], 1)

    def from_panorama(self, panorama_points: np.ndarray) -> np.ndarray:
        """Panorama pixels [N x 2] -> the view pixels [N x 2] that see them (the inverse of `to_panorama`; NaN for
        directions behind the view)."""
        panorama_points = np.asarray(panorama_points, np.float64).reshape(-1, 2)
        columns, rows = self.panorama_size
        top, bottom = np.radians(self.config.rows_elevation_deg)
        azimuth = ((columns - 1) / 2 - panorama_points[:, 0]) * 2 * np.pi / columns
        elevation = top - panorama_points[:, 1] / (rows - 1) * (top - bottom)
        directions = np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                               np.sin(elevation)], 1)  # fmt: skip
        in_view = directions @ self.rotation  # R^T d
        in_front = in_view[:, 2:] > 1e-6
        pixels = (in_view @ self.k.T)[:, :2] / np.where(in_front, in_view[:, 2:], 1.0)
        return np.where(in_front, pixels, np.nan)

    def nominal_correspondences(self) -> tuple[np.ndarray, np.ndarray]:
        """(camera px [N x 2], panorama px [N x 2]): the grid projected at infinite range, where it lands on the
        panorama's rows."""
        grid = self.grid()
        on_panorama = self.to_panorama(grid)
        keep = self.on_panorama(on_panorama)
        return grid[keep], on_panorama[keep]

    def ranged_correspondences(self, lidar_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(camera px [N x 2], panorama px [N x 2]): the grid pixels inside a triangle of LiDAR returns
        `lidar_points` [M x 3] (LiDAR frame, m) projected into the view, no side longer than `range_max_gap_px`
        and a range ratio of at most `range_max_ratio`, at the range interpolated from the triangle's corners
        (linear in inverse depth: exact on a plane such as the sea), projected into the panorama from the
        camera's position. Empty when fewer than 3 returns lie in front of the camera."""
        cfg = self.config
        offset = np.asarray(cfg.camera_position_m, np.float64)
        in_view = (np.asarray(lidar_points, np.float64).reshape(-1, 3) - offset) @ self.rotation  # R^T (p - c)
        in_view = in_view[in_view[:, 2] > 1e-3]
        pixels = (in_view @ self.k.T)[:, :2] / in_view[:, 2:]
        width, height, gap = *self.camera_size, cfg.range_max_gap_px
        near = np.all((pixels > -gap) & (pixels < np.array([width, height]) - 1 + gap), axis=1)
        pixels, inverse_depth = pixels[near], 1.0 / in_view[near, 2]
        empty = np.zeros((0, 2))
        try:
            triangles = Delaunay(pixels)
        except (QhullError, ValueError):  # fewer than 3 returns, or all on one line
            return empty, empty
        grid = self.grid()
        simplex = triangles.find_simplex(grid)
        grid, simplex = grid[simplex >= 0], simplex[simplex >= 0]
        corners = triangles.simplices[simplex]  # [N x 3] return indices
        sides = np.linalg.norm(pixels[corners] - pixels[np.roll(corners, 1, axis=1)], axis=2)
        corner_inverse = inverse_depth[corners]
        keep = (sides.max(axis=1) <= gap) & (
            corner_inverse.max(axis=1) <= corner_inverse.min(axis=1) * cfg.range_max_ratio
        )
        affine = triangles.transform[simplex[keep]]
        weights = np.einsum("nij,nj->ni", affine[:, :2], grid[keep] - affine[:, 2])
        weights = np.c_[weights, 1.0 - weights.sum(axis=1)]
        depth = 1.0 / np.sum(weights * corner_inverse[keep], axis=1)
        grid = grid[keep]
        scene = (np.c_[grid, np.ones(len(grid))] @ self.k_inv.T) * depth[:, None]  # view frame, m
        on_panorama = self.directions_to_panorama(scene @ self.rotation.T + offset)
        on_rows = self.on_panorama(on_panorama)
        return grid[on_rows], on_panorama[on_rows]

    def on_panorama(self, panorama_points: np.ndarray) -> np.ndarray:
        """[N] bool: panorama pixels [N x 2] that lie between the first and the last row."""
        v = np.asarray(panorama_points, np.float64).reshape(-1, 2)[:, 1]
        return (v >= -0.5) & (v <= self.panorama_size[1] - 0.5)

    def render(self, panorama: np.ndarray) -> np.ndarray:
        """The view [h x w] of a panorama [rows x columns] (bilinear, columns wrapping; 0 above the first and below
        the last row), in the panorama's dtype."""
        pad = 2
        wrapped = np.pad(np.asarray(panorama, np.float32), ((0, 0), (pad, pad)), mode="wrap")
        view = cv2.remap(wrapped, self._map_u + pad, self._map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        view[~self._on_rows] = 0.0  # no beam there (replicated only to the rows' half-pixel edges)
        if np.issubdtype(panorama.dtype, np.integer):
            return np.clip(np.rint(view), 0, np.iinfo(panorama.dtype).max).astype(panorama.dtype)
        return view.astype(panorama.dtype)

    def grid(self) -> np.ndarray:
        """[N x 2] camera pixels every `grid_step_px`, centred on the image."""
        width, height = self.camera_size
        step = self.config.grid_step_px
        xs = np.arange((width - 1) / 2 % step, width, step)
        ys = np.arange((height - 1) / 2 % step, height, step)
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel()], 1)


def guess_from_sensors(config: PanoramaConfig, path: str | Path) -> PanoramaConfig:
    """`config` with the camera guess of a sensor description (sensors.yaml): the azimuth and elevation of the
    camera's optical axis and its centre in the LiDAR frame (frames.camera and frames.lidar), and its horizontal
    field of view from frames.camera.intrinsics where the file has them (`sensor_intrinsics`).

    Raises:
        ConfigError: the file lacks the camera or the LiDAR extrinsic, or its intrinsics are malformed.
    """
    camera_to_lidar = sensor_to_sensor(path, source="camera", target="lidar")
    axis = camera_to_lidar[:3, :3] @ [0.0, 0.0, 1.0]
    guess = dataclasses.replace(
        config,
        camera_azimuth_deg=float(np.degrees(np.arctan2(axis[1], axis[0]))),
        camera_elevation_deg=float(np.degrees(np.arcsin(np.clip(axis[2], -1.0, 1.0)))),
        camera_position_m=tuple(float(v) for v in camera_to_lidar[:3, 3]),
    )
    intrinsics = sensor_intrinsics(path, "camera")
    if intrinsics is None:
        return guess
    k, width, _ = intrinsics
    return dataclasses.replace(guess, camera_hfov_deg=float(np.degrees(2 * np.arctan(width / 2 / k[0, 0]))))
