"""Harbor scene (USV): waves moving the platform, boats, buoys, floating debris, shoreline and pier."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seafuse_bags.sim.geometry import Mesh, box_mesh, cylinder_mesh, grid_mesh, pose_rpy, rpy_matrix
from seafuse_bags.sim.materials import material_id
from seafuse_bags.sim.noise import value_noise
from seafuse_bags.sim.scene import ObjectState, SimScene
from seafuse_bags.sim.sensors import CameraConfig, LidarConfig, Lighting, Mount, PoseNoiseConfig, RadarConfig
from seafuse_common.config import require

GRAVITY = 9.81


@dataclass
class HarborConfig:
    """Harbor scene parameters (vary them to build datasets)."""

    camera: CameraConfig = field(default_factory=lambda: CameraConfig(mount=Mount((1.0, 0.0, 2.0), (0.0, 0.04, 0.0))))
    """Forward-looking RGB camera."""
    lidar: LidarConfig | None = field(default_factory=lambda: LidarConfig(mount=Mount((0.0, 0.0, 2.6), (0, 0, 0))))
    """Spinning LiDAR (32 x 1024 preset) on the mast; None to omit."""
    radar: RadarConfig | None = field(default_factory=RadarConfig)
    """Forward mmWave radar; None to omit."""
    nav: PoseNoiseConfig = field(default_factory=PoseNoiseConfig)
    """GNSS/IMU noise of /nav/odom."""
    lighting: Lighting = field(default_factory=Lighting)
    """Sun, sky and texture."""
    sea_state: float = 1.0
    """Wave amplitude scale (0 = flat calm, 1 = ~0.3 m waves, 3 = rough); also scales radar clutter."""
    boats: int = 4
    """Number of moving boats."""
    buoys: int = 6
    """Number of buoys."""
    debris: int = 5
    """Number of small floating debris items."""
    platform_speed: float = 2.0
    """USV speed over ground, m/s."""
    platform_turn_rate: float = -0.03
    """USV yaw rate, rad/s: a circle of radius speed / |rate| (negative turns away from the shore)."""
    area: float = 160.0
    """Half-size of the water area, metres."""
    water_cell: float = 4.0
    """Water mesh resolution, metres."""

    def validate(self) -> None:
        require(self.sea_state >= 0.0, "harbor.sea_state must be >= 0")
        require(min(self.boats, self.buoys, self.debris) >= 0, "object counts must be >= 0")
        require(self.area >= 50.0, "harbor.area must be >= 50 m")
        require(0.5 <= self.water_cell <= 20.0, "harbor.water_cell must be in [0.5, 20] m")
        for sub in (self.camera, self.lidar, self.radar, self.nav, self.lighting):
            if sub is not None and hasattr(sub, "validate"):
                sub.validate()


class Waves:
    """Sum of deep-water sinusoids: height, slope and vertical speed at (x, y, t)."""

    def __init__(self, rng: np.random.Generator, sea_state: float, n: int = 4) -> None:
        lam = rng.uniform(10.0, 40.0, n)
        self.k = 2 * np.pi / lam
        ang = rng.uniform(-0.6, 0.6, n) + rng.uniform(0, 2 * np.pi)
        self.dir = np.stack([np.cos(ang), np.sin(ang)], -1)
        self.amp = sea_state * 0.3 * rng.uniform(0.4, 1.0, n) / np.sqrt(n)
        self.omega = np.sqrt(GRAVITY * self.k)
        self.phase = rng.uniform(0, 2 * np.pi, n)

    def _arg(self, x, y, t):
        x, y = np.asarray(x, float)[..., None], np.asarray(y, float)[..., None]
        return self.k * (self.dir[:, 0] * x + self.dir[:, 1] * y) - self.omega * t + self.phase

    def height(self, x, y, t: float) -> np.ndarray:
        return np.sum(self.amp * np.sin(self._arg(x, y, t)), axis=-1)

    def slope(self, x, y, t: float) -> np.ndarray:
        """[..., 2] gradient (dh/dx, dh/dy)."""
        c = self.amp * self.k * np.cos(self._arg(x, y, t))
        return np.stack([np.sum(c * self.dir[:, 0], -1), np.sum(c * self.dir[:, 1], -1)], -1)


@dataclass
class _Mover:
    label: str
    mesh: Mesh
    size: np.ndarray
    start: np.ndarray
    velocity: np.ndarray
    bob: float


def _bounce(p0: np.ndarray, v: np.ndarray, t: float, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Straight-line motion reflected at the box [lo, hi] (per axis): position and velocity sign."""
    length = hi - lo
    s = np.mod(np.clip(p0, lo, hi) - lo + v * t, 2 * length)
    back = s > length
    return lo + np.where(back, 2 * length - s, s), np.where(back, -1.0, 1.0)


class HarborScene(SimScene):
    """USV in a harbour basin; the shore runs along +y at ~area/2, the pier sticks out from it."""

    name = "harbor"

    def __init__(self, config: HarborConfig | None = None, seed: int = 0) -> None:
        super().__init__(config or HarborConfig(), seed)
        rng = np.random.default_rng([self.seed, 1])
        self.waves = Waves(rng, self.config.sea_state)
        self.shore_y = 0.45 * self.config.area
        self.static = self._static_mesh(rng)
        self.movers = self._movers(rng)

    def _static_mesh(self, rng: np.random.Generator) -> Mesh:
        a = self.config.area
        cell = 2.0
        nx, ny = int(2 * a / cell) + 1, int(0.3 * a / cell) + 1
        xs = -a + cell * np.arange(nx)
        ys = self.shore_y - 4.0 + cell * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        rise = np.clip((gy - self.shore_y) / 6.0, -0.5, 1.0)
        h = 2.5 * rise + 0.4 * value_noise(gx, gy, scale=15.0, seed=self.seed + 5)
        cx, cy = 0.5 * (gx[:-1, :-1] + gx[1:, 1:]), 0.5 * (gy[:-1, :-1] + gy[1:, 1:])
        veg = value_noise(cx, cy, scale=20.0, seed=self.seed + 6) > 0.0
        mat = np.where(
            cy < self.shore_y + 3,
            material_id("sand"),
            np.where(veg, material_id("vegetation"), material_id("concrete")),
        )
        parts = [grid_mesh(h, xs[0], ys[0], cell, mat)]
        pier_x = rng.uniform(-0.3 * a, 0.3 * a)
        parts.append(box_mesh((6.0, 40.0, 1.5), material_id("concrete"), center=(pier_x, self.shore_y - 18.0, 0.9)))
        for _ in range(8):
            size = rng.uniform([8, 8, 5], [25, 15, 18])
            c = (rng.uniform(-a, a), self.shore_y + rng.uniform(15, 0.25 * a), 2.5 + size[2] / 2)
            parts.append(box_mesh(size, material_id("concrete"), center=c))
        return Mesh.concat(parts)

    def _movers(self, rng: np.random.Generator) -> list[_Mover]:
        cfg, a = self.config, self.config.area
        out = []
        for _ in range(cfg.boats):
            length = rng.uniform(5.0, 14.0)
            width, height = length * rng.uniform(0.3, 0.4), rng.uniform(1.5, 3.0)
            hull = box_mesh((length, width, height * 0.5), material_id("hull"), center=(0, 0, height * 0.25))
            cabin = box_mesh(
                (length * 0.4, width * 0.8, height * 0.5), material_id("hull"), center=(-0.1 * length, 0, height * 0.75)
            )
            heading, speed = rng.uniform(-np.pi, np.pi), rng.uniform(1.0, 5.0)
            start = np.array([rng.uniform(15, 0.8 * a), rng.uniform(-0.6 * a, 0.15 * a), 0.0])
            vel = speed * np.array([np.cos(heading), np.sin(heading), 0.0])
            out.append(_Mover("boat", Mesh.concat([hull, cabin]), np.array([length, width, height]), start, vel, 0.3))
        for _ in range(cfg.buoys):
            start = np.array([rng.uniform(10, 0.8 * a), rng.uniform(-0.6 * a, 0.15 * a), 0.0])
            m = cylinder_mesh(0.5, 1.6, material_id("buoy"), segments=12, center=(0, 0, 0.5))
            out.append(_Mover("buoy", m, np.array([1.0, 1.0, 1.6]), start, np.zeros(3), 1.0))
        for _ in range(cfg.debris):
            size = rng.uniform([0.3, 0.3, 0.15], [1.2, 0.8, 0.3])
            start = np.array([rng.uniform(5, 0.5 * a), rng.uniform(-0.3 * a, 0.3 * a), 0.0])
            vel = np.append(rng.normal(0.0, 0.2, 2), 0.0)
            m = box_mesh(size, material_id("debris"), center=(0, 0, size[2] * 0.2))
            out.append(_Mover("debris", m, size, start, vel, 1.0))
        return out

    def _water(self, t: float) -> Mesh:
        a, cell = self.config.area, self.config.water_cell
        n = int(2 * a / cell) + 1
        xs = -a + cell * np.arange(n)
        gx, gy = np.meshgrid(xs, xs)
        mat = np.full((n - 1, n - 1), material_id("water"))
        return grid_mesh(self.waves.height(gx, gy, t), -a, -a, cell, mat)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """x/y box the movers stay in: inside the water area, clear of the shore and the pier."""
        a = self.config.area
        return np.array([-0.9 * a, -0.9 * a]), np.array([0.9 * a, self.shore_y - 45.0])

    def object_states(self, t: float) -> list[ObjectState]:
        lo, hi = self._bounds()
        out = []
        for i, m in enumerate(self.movers):
            xy, sign = _bounce(m.start[:2], m.velocity[:2], t, lo, hi)
            vel = np.append(m.velocity[:2] * sign, 0.0)
            p = np.append(xy, 0.0)
            z = m.bob * float(self.waves.height(p[0], p[1], t))
            yaw = float(np.arctan2(vel[1], vel[0])) if np.linalg.norm(vel) > 1e-6 else 0.3 * i
            zc = z + m.size[2] / 2 if m.label != "debris" else z + m.size[2] * 0.2
            if m.label == "buoy":
                zc = z + 0.5
            out.append(ObjectState(i, m.label, np.array([p[0], p[1], zc]), m.size, yaw, vel))
        return out

    def mesh_at(self, t: float) -> tuple[Mesh, list[ObjectState]]:
        states = self.object_states(t)
        parts = [self.static, self._water(t)]
        for m, s in zip(self.movers, states):
            base_z = s.center[2] - (
                m.size[2] / 2 if m.label == "boat" else 0.5 if m.label == "buoy" else m.size[2] * 0.2
            )
            parts.append(
                m.mesh.transformed(pose_rpy(s.center[0], s.center[1], base_z, yaw=s.yaw), object_id=s.object_id)
            )
        return Mesh.concat(parts), states

    def platform(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        w, v = cfg.platform_turn_rate, cfg.platform_speed
        yaw = w * t
        if abs(w) > 1e-9:
            x, y = v / w * np.sin(yaw), v / w * (1 - np.cos(yaw))
        else:
            x, y = v * t, 0.0
        grad = self.waves.slope(x, y, t) * 0.6  # the hull averages the waves under it
        fwd, left = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
        pitch, roll = -np.arctan(grad @ fwd), np.arctan(grad @ left)
        z = 0.8 * float(self.waves.height(x, y, t))
        dt = 1e-3
        z2 = 0.8 * float(self.waves.height(x + v * np.cos(yaw) * dt, y + v * np.sin(yaw) * dt, t + dt))
        pose = np.eye(4)
        pose[:3, :3] = rpy_matrix(roll, pitch, yaw)
        pose[:3, 3] = (x, y, z)
        return pose, np.array([v * np.cos(yaw), v * np.sin(yaw), (z2 - z) / dt])
