"""Underwater scene (ROV): seabed with a man-made object, orbiting camera, attenuation + backscatter.

The camera model applies I_c = J_c exp(-beta_c d) + B_c (1 - exp(-beta_c d)) per channel, with d
the distance along the ray (see sensors.render_camera).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from seafuse_bags.sim.geometry import Mesh, box_mesh, cylinder_mesh, grid_mesh, make_transform, rpy_matrix
from seafuse_bags.sim.materials import material_id
from seafuse_bags.sim.noise import value_noise
from seafuse_bags.sim.scene import ObjectState, SimScene
from seafuse_bags.sim.sensors import CameraConfig, Lighting, Mount, PoseNoiseConfig
from seafuse_common.config import require


def _water_light() -> Lighting:
    return Lighting(
        sun_dir=(0.2, 0.1, 0.97),
        ambient=0.45,
        sky_rgb=(0.05, 0.25, 0.30),
        attenuation=(0.45, 0.12, 0.08),
        backscatter=(0.03, 0.22, 0.28),
    )


@dataclass
class UnderwaterConfig:
    """Underwater scene parameters."""

    camera: CameraConfig = field(
        default_factory=lambda: CameraConfig(hfov_deg=75.0, mount=Mount((0.3, 0.0, 0.0), (0.0, 0.0, 0.0)))
    )
    """Forward RGB camera (the ROV body is pointed at the object)."""
    lidar = None  # camera-only ROV (class attributes, not config fields)
    radar = None
    nav: PoseNoiseConfig = field(default_factory=lambda: PoseNoiseConfig(position_std=0.05, rotation_std_deg=0.5))
    """USBL/DVL-like navigation noise."""
    lighting: Lighting = field(default_factory=_water_light)
    """Down-welling light and the water's attenuation / backscatter."""
    object: Literal["anchor", "blade"] = "anchor"
    """Man-made object on the seabed."""
    orbit_radius: float = 4.0
    """Horizontal orbit radius around the object, metres."""
    orbit_height: float = 1.8
    """Camera height above the seabed, metres."""
    orbit_period_s: float = 40.0
    """Time for one orbit, seconds."""
    seabed_size: float = 40.0
    """Side of the seabed patch, metres."""
    seabed_cell: float = 0.25
    """Seabed mesh resolution, metres."""

    def validate(self) -> None:
        require(self.orbit_radius > 0.5 and self.orbit_height > 0.2, "orbit radius/height too small")
        require(self.orbit_period_s > 0, "orbit_period_s must be > 0")
        require(self.seabed_size > 4 * self.orbit_radius, "seabed_size must exceed 4 x orbit_radius")
        require(0.05 <= self.seabed_cell <= 2.0, "seabed_cell must be in [0.05, 2] m")
        self.camera.validate()
        self.nav.validate()
        self.lighting.validate()


def anchor_mesh(scale: float = 1.0) -> Mesh:
    """Stockless anchor from boxes and cylinders: shank, crown, two flukes, ring."""
    metal = material_id("metal")
    parts = [
        cylinder_mesh(0.08 * scale, 2.0 * scale, metal, segments=12, center=(0, 0, 1.0 * scale)),
        box_mesh((1.4 * scale, 0.25 * scale, 0.2 * scale), metal, center=(0, 0, 0.1 * scale)),
        cylinder_mesh(0.18 * scale, 0.06 * scale, metal, segments=12, center=(0, 0, 2.05 * scale)),
    ]
    for side in (-1, 1):
        fluke = box_mesh((0.5 * scale, 0.3 * scale, 0.08 * scale), metal, center=(0, 0, 0))
        t = make_transform(rpy_matrix(0.0, side * 0.9, 0.0), (side * 0.75 * scale, 0, 0.3 * scale))
        parts.append(fluke.transformed(t))
    return Mesh.concat(parts)


def blade_mesh(length: float = 2.5, chord: float = 0.6, segments: int = 24) -> Mesh:
    """Smooth, weakly textured twisted blade (turbine/propeller-like) lying on a low support."""
    u = np.linspace(0, 1, segments)
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    twist = 0.8 * u
    c = chord * (1.0 - 0.6 * u)
    thick = 0.08 * (1.0 - 0.5 * u)
    x = (u * length)[:, None] * np.ones_like(a)
    ly, lz = (c[:, None] / 2) * np.cos(a), thick[:, None] * np.sin(a)
    y = ly * np.cos(twist)[:, None] - lz * np.sin(twist)[:, None]
    z = ly * np.sin(twist)[:, None] + lz * np.cos(twist)[:, None] + 0.35
    v = np.stack([x - length / 2, y, z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments - 1), np.arange(12), indexing="ij")
    a0, a1 = i * 12 + j, i * 12 + (j + 1) % 12
    b0, b1 = a0 + 12, a1 + 12
    tris = np.concatenate([np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)])
    m = material_id("blade")
    blade = Mesh(v, tris.astype(np.int32), np.full(len(tris), m, np.int32), np.full(len(tris), -1, np.int32))
    support = box_mesh((0.3, 0.3, 0.3), material_id("rock"), center=(-length / 2 + 0.1, 0, 0.15))
    return Mesh.concat([blade, support])


class UnderwaterScene(SimScene):
    """ROV orbiting a man-made object at the origin of a rippled seabed (seabed at z ~ 0)."""

    name = "underwater"

    def __init__(self, config: UnderwaterConfig | None = None, seed: int = 0) -> None:
        super().__init__(config or UnderwaterConfig(), seed)
        rng = np.random.default_rng([self.seed, 3])
        cfg = self.config
        n = int(cfg.seabed_size / cfg.seabed_cell) + 1
        xs = -cfg.seabed_size / 2 + cfg.seabed_cell * np.arange(n)
        gx, gy = np.meshgrid(xs, xs)
        ripple_dir = rng.uniform(0, np.pi)
        ripples = 0.04 * np.sin(2 * np.pi * (np.cos(ripple_dir) * gx + np.sin(ripple_dir) * gy) / 0.8)
        h = 0.3 * value_noise(gx, gy, scale=8.0, seed=self.seed + 21) + ripples
        r = np.hypot(gx, gy)
        h = np.where(r < 2.0, h * (r / 2.0), h)  # the object rests on a flattened patch
        cells = 0.25 * (gx[:-1, :-1] + gx[1:, 1:]), 0.25 * (gy[:-1, :-1] + gy[1:, 1:])
        rocky = value_noise(cells[0] * 2, cells[1] * 2, scale=6.0, seed=self.seed + 22) > 0.55
        mat = np.where(rocky, material_id("rock"), material_id("seabed"))
        obj = anchor_mesh() if cfg.object == "anchor" else blade_mesh()
        if cfg.object == "anchor":  # lying on its side: shank along the seabed, one fluke dug in
            obj = obj.transformed(make_transform(rpy_matrix(np.pi / 2, 0.0, 0.0), (0.0, 1.0, 0.0)))
            obj = obj.transformed(make_transform(None, (0.0, 0.0, 0.2 - obj.vertices[:, 2].min())))
        obj = obj.transformed(make_transform(rpy_matrix(0, 0, rng.uniform(-np.pi, np.pi)), (0, 0, 0)), object_id=0)
        self.mesh = Mesh.concat([grid_mesh(h, xs[0], xs[0], cfg.seabed_cell, mat), obj])
        lo, hi = obj.vertices.min(0), obj.vertices.max(0)
        self.object = ObjectState(0, "object", (lo + hi) / 2, hi - lo, 0.0, np.zeros(3))

    def mesh_at(self, t: float) -> tuple[Mesh, list[ObjectState]]:
        return self.mesh, [self.object]

    def platform(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Orbit at constant height, body x axis pointed at the object centre (pitched down)."""
        cfg = self.config
        w = 2 * np.pi / cfg.orbit_period_s
        a = w * t
        p = np.array([cfg.orbit_radius * np.cos(a), cfg.orbit_radius * np.sin(a), cfg.orbit_height])
        target = self.object.center
        d = target - p
        yaw = np.arctan2(d[1], d[0])
        pitch = np.arctan2(-d[2], np.hypot(d[0], d[1]))  # positive = nose down (REP-103)
        pose = np.eye(4)
        pose[:3, :3] = rpy_matrix(0.0, pitch, yaw)
        pose[:3, 3] = p
        v = cfg.orbit_radius * w * np.array([-np.sin(a), np.cos(a), 0.0])
        return pose, v
