"""Tidal flat scene (UAV): creeks, mud/sand/vegetation/standing water, lawnmower flight.

The LiDAR's ambient channel is modelled as a downward pinhole-like near-IR view offset from the
camera, so a plane-induced camera -> ambient homography exists (`Frame.homography`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seafuse_bags.sim.geometry import Mesh, fit_plane, grid_mesh, plane_homography, rpy_matrix
from seafuse_bags.sim.materials import material_id
from seafuse_bags.sim.noise import value_noise
from seafuse_bags.sim.scene import ObjectState, SimScene
from seafuse_bags.sim.sensors import (
    CameraConfig,
    LidarConfig,
    Lighting,
    Mount,
    PoseNoiseConfig,
    nir_radiance,
    pinhole_rays,
    to_mono16,
)
from seafuse_common.config import require

_LIDAR_MOUNT = ((0.25, 0.12, -0.25), (0.02, np.pi / 2 - 0.03, 0.05))


@dataclass
class AmbientViewConfig:
    """Pinhole-like near-IR (LiDAR ambient) view of a downward-looking LiDAR."""

    width: int = 256
    """Image width, pixels."""
    height: int = 192
    """Image height, pixels."""
    hfov_deg: float = 60.0
    """Horizontal field of view, degrees."""
    mount: Mount = field(default_factory=lambda: Mount(*_LIDAR_MOUNT))
    """Pose of the ambient view on base_link, optical axes appended (default: the LiDAR mount)."""
    noise_std: float = 150.0
    """Gaussian noise, counts."""

    def validate(self) -> None:
        require(self.width > 0 and self.height > 0, "ambient view size must be > 0")
        require(0.0 < self.hfov_deg < 170.0, "ambient.hfov_deg must be in (0, 170)")

    @property
    def k(self) -> np.ndarray:
        f = 0.5 * self.width / np.tan(np.radians(self.hfov_deg) / 2)
        return np.array([[f, 0.0, (self.width - 1) / 2], [0.0, f, (self.height - 1) / 2], [0.0, 0.0, 1.0]])


def _nadir_camera() -> CameraConfig:
    return CameraConfig(hfov_deg=70.0, mount=Mount((0.0, 0.0, -0.25), (0.0, np.pi / 2, 0.0)), exposure_variation=0.15)


def _down_lidar() -> LidarConfig:
    return LidarConfig(mount=Mount(*_LIDAR_MOUNT), max_range=200.0)


@dataclass
class TidalFlatConfig:
    """Tidal flat scene parameters."""

    camera: CameraConfig = field(default_factory=_nadir_camera)
    """Nadir RGB camera (set mount.rpy pitch below pi/2 for an oblique view)."""
    lidar: LidarConfig | None = field(default_factory=_down_lidar)
    """Downward-looking spinning LiDAR (points); None to omit."""
    ambient: AmbientViewConfig = field(default_factory=AmbientViewConfig)
    """Pinhole-like ambient (near-IR) view published as /lidar/ambient."""
    radar = None  # no radar on the UAV (class attribute, not a config field)
    nav: PoseNoiseConfig = field(default_factory=lambda: PoseNoiseConfig(position_std=0.5))
    """GNSS/IMU noise."""
    lighting: Lighting = field(default_factory=lambda: Lighting(sun_dir=(0.5, 0.3, 0.81), ambient=0.3))
    """Sun, sky and texture."""
    altitude: float = 50.0
    """Flight altitude above the flat, metres (30-100 typical)."""
    speed: float = 8.0
    """Ground speed, m/s."""
    lane_length: float = 200.0
    """Length of one lawnmower lane, metres."""
    lane_spacing: float = 40.0
    """Distance between lanes, metres."""
    creeks: int = 3
    """Number of meandering tidal creeks."""
    size: float = 300.0
    """Side of the square terrain, metres."""
    cell: float = 1.5
    """Terrain mesh resolution, metres (materials are per triangle, so this is also their edge detail)."""

    def validate(self) -> None:
        require(5.0 <= self.altitude <= 300.0, "tidal_flat.altitude must be in [5, 300] m")
        require(self.speed > 0 and self.lane_length > 0 and self.lane_spacing > 0, "flight parameters must be > 0")
        require(self.creeks >= 0 and self.size >= 100.0 and 0.5 <= self.cell <= 10.0, "terrain parameters invalid")
        for sub in (self.camera, self.lidar, self.ambient, self.nav, self.lighting):
            if sub is not None:
                sub.validate()


class TidalFlatScene(SimScene):
    """UAV over a tidal flat; the terrain is centred on the map origin."""

    name = "tidal_flat"
    panoramic_ambient = False

    def __init__(self, config: TidalFlatConfig | None = None, seed: int = 0) -> None:
        super().__init__(config or TidalFlatConfig(), seed)
        self.terrain = self._terrain(np.random.default_rng([self.seed, 2]))
        near = np.linalg.norm(self.terrain.vertices[:, :2], axis=1) < self.config.size / 2
        self.plane = fit_plane(self.terrain.vertices[near])

    def _terrain(self, rng: np.random.Generator) -> Mesh:
        cfg = self.config
        n = int(cfg.size / cfg.cell) + 1
        xs = -cfg.size / 2 + cfg.cell * np.arange(n)
        gx, gy = np.meshgrid(xs, xs)
        h = 0.35 * value_noise(gx, gy, scale=40.0, seed=self.seed + 11)
        creek_d = np.full(gx.shape, np.inf)
        for _ in range(cfg.creeks):
            amp, wl, ph = rng.uniform(10, 35), rng.uniform(60, 150), rng.uniform(0, 2 * np.pi)
            off, ang = rng.uniform(-0.35, 0.35) * cfg.size, rng.uniform(-0.5, 0.5)
            u = np.cos(ang) * gx + np.sin(ang) * gy
            v = -np.sin(ang) * gx + np.cos(ang) * gy
            creek_d = np.minimum(creek_d, np.abs(v - off - amp * np.sin(2 * np.pi * u / wl + ph)))
        width = 4.0 + 2.0 * value_noise(gx, gy, scale=50.0, seed=self.seed + 12)
        h -= 1.2 * np.clip(1.0 - creek_d / (2 * width), 0.0, 1.0) ** 2
        c = lambda a: 0.25 * (a[:-1, :-1] + a[1:, :-1] + a[:-1, 1:] + a[1:, 1:])  # noqa: E731
        ch, cd, cw = c(h), c(creek_d), c(width)
        cx, cy = c(gx), c(gy)
        sandy = value_noise(cx, cy, scale=35.0, seed=self.seed + 13) > 0.15
        mat = np.where(sandy, material_id("sand"), material_id("mud"))
        veg = (value_noise(cx, cy, scale=25.0, seed=self.seed + 14) > 0.25) & (cd > 3 * cw)
        mat = np.where(veg, material_id("vegetation"), mat)
        mat = np.where((ch < -0.25) & (cd > cw), material_id("standing_water"), mat)
        mat = np.where(cd < cw, material_id("water"), mat)
        return grid_mesh(h, xs[0], xs[0], cfg.cell, mat)

    def mesh_at(self, t: float) -> tuple[Mesh, list[ObjectState]]:
        return self.terrain, []

    def platform(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Lawnmower: straight lanes along x joined by half circles, at constant speed."""
        cfg = self.config
        length, r = cfg.lane_length, cfg.lane_spacing / 2
        period = 2 * length + 2 * np.pi * r
        s = (cfg.speed * t) % period
        lap = int((cfg.speed * t) // period)
        y0 = -cfg.lane_spacing + 2 * cfg.lane_spacing * (lap % 2) - 0.0
        x0 = -length / 2
        if s < length:
            x, y, yaw = x0 + s, y0, 0.0
        elif s < length + np.pi * r:
            a = (s - length) / r
            x, y, yaw = x0 + length + r * np.sin(a), y0 + r - r * np.cos(a), a
        elif s < 2 * length + np.pi * r:
            x, y, yaw = x0 + length - (s - length - np.pi * r), y0 + 2 * r, np.pi
        else:
            a = (s - 2 * length - np.pi * r) / r
            x, y, yaw = x0 - r * np.sin(a), y0 + 2 * r - r + r * np.cos(a), np.pi + a
        roll = 0.02 * np.sin(1.3 * t + self.seed)
        pitch = 0.015 * np.sin(0.9 * t + 2 * self.seed)
        pose = np.eye(4)
        pose[:3, :3] = rpy_matrix(roll, pitch, yaw)
        pose[:3, 3] = (x, y, cfg.altitude)
        return pose, cfg.speed * np.array([np.cos(yaw), np.sin(yaw), 0.0])

    def extrinsics(self) -> dict[str, np.ndarray]:
        out = super().extrinsics()
        out["ambient"] = self.config.ambient.mount.extrinsic(optical=True)
        return out

    def extra(self, frame, caster, rng: np.random.Generator) -> None:
        """Pinhole ambient view and the plane-induced camera -> ambient homography."""
        amb = self.config.ambient
        frame.ambient_pose = frame.base_pose @ frame.extrinsics["ambient"]
        origin, dirs = pinhole_rays(amb.k, amb.width, amb.height, frame.ambient_pose)
        hits = caster.cast(origin[None], dirs)
        frame.lidar_ambient = to_mono16(nir_radiance(hits, self.config.lighting), amb.noise_std, rng).reshape(
            amb.height, amb.width
        )
        frame.ambient_k = amb.k
        if frame.camera_pose is not None:
            n, d = self.plane
            frame.homography = plane_homography(frame.camera_k, amb.k, frame.camera_pose, frame.ambient_pose, n, d)
