"""Sensor configurations (one dataclass per sensor) and their vectorised ray-cast models.

Each model takes a `Raycaster`, the sensor's world pose and a `Lighting` and returns NumPy
arrays; there are no Python loops over pixels, beams or points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seafuse_bags.sim import materials as mats
from seafuse_bags.sim.geometry import interpolate_poses, rotate, sensor_extrinsic, transform_points
from seafuse_bags.sim.noise import value_noise
from seafuse_bags.sim.raycast import Hits, Raycaster
from seafuse_common.config import require


@dataclass
class Mount:
    """Mounting pose of a sensor on base_link (REP-103 body axes before any optical rotation)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position on base_link, metres."""
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Roll, pitch, yaw of the sensor body axes on base_link, radians (pitch > 0 looks down)."""

    def extrinsic(self, *, optical: bool) -> np.ndarray:
        """base_link -> sensor 4x4 (camera_optical axes if optical)."""
        return sensor_extrinsic(*self.xyz, *self.rpy, optical=optical)


@dataclass
class CameraConfig:
    """Pinhole RGB camera."""

    width: int = 320
    """Image width, pixels."""
    height: int = 240
    """Image height, pixels."""
    hfov_deg: float = 70.0
    """Horizontal field of view, degrees (fx = fy from it, principal point at the centre)."""
    mount: Mount = field(default_factory=lambda: Mount((0.5, 0.0, 1.5), (0.0, 0.05, 0.0)))
    """Pose on base_link."""
    noise_std: float = 0.01
    """Gaussian pixel noise, fraction of full scale."""
    exposure: float = 1.0
    """Mean exposure gain."""
    exposure_variation: float = 0.25
    """Relative amplitude of the slow exposure change (auto-exposure drift), 0 = fixed exposure."""
    exposure_period_s: float = 7.0
    """Period of the exposure change, seconds."""

    def validate(self) -> None:
        require(self.width > 0 and self.height > 0, "camera width and height must be > 0")
        require(0.0 < self.hfov_deg < 170.0, "camera.hfov_deg must be in (0, 170)")
        require(self.noise_std >= 0.0, "camera.noise_std must be >= 0")
        require(self.exposure > 0.0, "camera.exposure must be > 0")
        require(0.0 <= self.exposure_variation < 1.0, "camera.exposure_variation must be in [0, 1)")
        require(self.exposure_period_s > 0.0, "camera.exposure_period_s must be > 0")

    @property
    def k(self) -> np.ndarray:
        """3x3 intrinsic matrix (pixel centres at integer coordinates)."""
        f = 0.5 * self.width / np.tan(np.radians(self.hfov_deg) / 2)
        return np.array([[f, 0.0, (self.width - 1) / 2], [0.0, f, (self.height - 1) / 2], [0.0, 0.0, 1.0]])

    def exposure_at(self, t: float) -> float:
        """Exposure gain at time t (s)."""
        return self.exposure * (1.0 + self.exposure_variation * np.sin(2 * np.pi * t / self.exposure_period_s))


@dataclass
class LidarConfig:
    """Spinning multi-beam LiDAR (Ouster-like) with an ambient (near-IR) channel."""

    rings: int = 32
    """Number of beams (rows); presets 32 and 128."""
    columns: int = 1024
    """Azimuth samples per revolution."""
    vfov_deg: tuple[float, float] = (-22.5, 22.5)
    """Lowest and highest beam elevation, degrees."""
    mount: Mount = field(default_factory=lambda: Mount((0.0, 0.0, 2.0), (0.0, 0.0, 0.0)))
    """Pose on base_link."""
    min_range: float = 0.5
    """Minimum range, metres."""
    max_range: float = 120.0
    """Maximum range, metres."""
    range_noise_std: float = 0.02
    """Gaussian range noise, metres."""
    scan_period_s: float = 0.1
    """Duration of one revolution, seconds (per-point time t in [0, scan_period_s))."""
    ambient_noise_std: float = 20.0
    """Gaussian noise of the ambient image, counts (of 0..65535)."""

    def validate(self) -> None:
        require(self.rings > 0 and self.columns > 0, "lidar rings and columns must be > 0")
        require(self.vfov_deg[0] < self.vfov_deg[1], "lidar.vfov_deg must be (low, high) with low < high")
        require(0.0 <= self.min_range < self.max_range, "lidar ranges must satisfy 0 <= min_range < max_range")
        require(self.range_noise_std >= 0.0, "lidar.range_noise_std must be >= 0")
        require(self.scan_period_s > 0.0, "lidar.scan_period_s must be > 0")


def lidar_preset(name: str, **overrides) -> LidarConfig:
    """'os32' (32 x 1024, 45 deg) or 'os128' (128 x 1024, 45 deg) LiDAR configs."""
    presets = {"os32": dict(rings=32, columns=1024), "os128": dict(rings=128, columns=1024)}
    if name not in presets:
        raise KeyError(f"unknown LiDAR preset {name!r} (have {sorted(presets)})")
    return LidarConfig(**{**presets[name], **overrides})


@dataclass
class RadarConfig:
    """mmWave radar: sparse detections with range/azimuth noise, clutter and multipath ghosts."""

    mount: Mount = field(default_factory=lambda: Mount((1.0, 0.0, 1.2), (0.0, 0.0, 0.0)))
    """Pose on base_link."""
    azimuth_fov_deg: float = 120.0
    """Total horizontal field of view, degrees."""
    elevation_fov_deg: float = 20.0
    """Total vertical field of view, degrees."""
    azimuth_rays: int = 241
    """Rays cast across the azimuth FOV (the angular sampling of the model)."""
    elevation_rays: int = 9
    """Rays cast across the elevation FOV."""
    max_range: float = 150.0
    """Maximum range, metres."""
    range_resolution: float = 0.5
    """Range cell size, metres: ray hits falling into one (range, azimuth) cell give one detection."""
    azimuth_resolution_deg: float = 1.5
    """Azimuth cell size, degrees."""
    range_noise_std: float = 0.15
    """Gaussian range noise, metres."""
    azimuth_noise_deg: float = 0.5
    """Gaussian azimuth noise, degrees."""
    doppler_noise_std: float = 0.1
    """Gaussian radial velocity noise, m/s."""
    rcs_noise_db: float = 2.0
    """Gaussian RCS noise, dB."""
    clutter_per_frame: float = 6.0
    """Mean number of sea clutter detections per frame at sea state 1 (scaled by the sea state)."""
    clutter_range: float = 60.0
    """Sea clutter appears within this range, metres."""
    ghost_prob: float = 0.15
    """Probability that an object detection has a multipath ghost mirrored below the water."""
    max_points: int = 128
    """At most this many detections per frame (a random subset is kept)."""

    def validate(self) -> None:
        require(0 < self.azimuth_fov_deg <= 360, "radar.azimuth_fov_deg must be in (0, 360]")
        require(0 < self.elevation_fov_deg < 180, "radar.elevation_fov_deg must be in (0, 180)")
        require(self.azimuth_rays > 0 and self.elevation_rays > 0, "radar ray counts must be > 0")
        require(self.max_range > 0, "radar.max_range must be > 0")
        require(self.range_resolution > 0 and self.azimuth_resolution_deg > 0, "radar resolutions must be > 0")
        require(min(self.range_noise_std, self.azimuth_noise_deg, self.doppler_noise_std) >= 0, "radar noise >= 0")
        require(0.0 <= self.ghost_prob <= 1.0, "radar.ghost_prob must be in [0, 1]")
        require(self.max_points > 0, "radar.max_points must be > 0")


@dataclass
class PoseNoiseConfig:
    """GNSS/IMU-like navigation pose: white noise plus a slowly drifting bias."""

    position_std: float = 0.3
    """White position noise per axis, metres."""
    position_drift: float = 0.05
    """Random-walk position bias growth, metres per sqrt(second)."""
    rotation_std_deg: float = 0.3
    """White attitude noise per axis, degrees."""

    def validate(self) -> None:
        require(min(self.position_std, self.position_drift, self.rotation_std_deg) >= 0, "pose noise must be >= 0")


@dataclass
class Lighting:
    """Illumination and medium of a scene."""

    sun_dir: tuple[float, float, float] = (0.3, 0.2, 0.93)
    """Unit vector towards the sun (map frame)."""
    ambient: float = 0.35
    """Fraction of light that is diffuse sky light (no shadowing in this model)."""
    sky_rgb: tuple[float, float, float] = (0.62, 0.74, 0.90)
    """Colour of rays that hit nothing."""
    sky_nir: float = 0.05
    """NIR level of rays that hit nothing."""
    attenuation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Per-channel attenuation beta_c (1/m), underwater only (red is absorbed fastest)."""
    backscatter: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Per-channel veiling light B_c in [0, 1] (underwater)."""
    texture_seed: int = 0
    """Seed of the procedural surface texture."""

    def validate(self) -> None:
        require(float(np.linalg.norm(self.sun_dir)) > 1e-6, "lighting.sun_dir must be a non-zero vector")
        require(0.0 <= self.ambient <= 1.0, "lighting.ambient must be in [0, 1]")
        require(min(self.attenuation) >= 0.0, "lighting.attenuation must be >= 0")
        require(all(0.0 <= b <= 1.0 for b in self.backscatter), "lighting.backscatter must be in [0, 1]")


def _shade(hits: Hits, base: np.ndarray, texture: np.ndarray, lighting: Lighting, seed_offset: int) -> np.ndarray:
    """Lambertian radiance of hits: base [N x C] modulated by procedural texture, sun + sky light."""
    p = np.nan_to_num(hits.points)
    tex = value_noise(p[:, 0], p[:, 1] + 0.37 * p[:, 2], scale=4.0, seed=lighting.texture_seed + seed_offset, octaves=4)
    mod = 1.0 + texture * tex
    sun = np.asarray(lighting.sun_dir) / np.linalg.norm(lighting.sun_dir)
    lambert = np.clip(np.einsum("nj,j->n", hits.normals, sun), 0.0, 1.0)
    light = lighting.ambient + (1.0 - lighting.ambient) * lambert
    return base * (mod * light)[:, None]


# Linear radiance (4096 levels) -> sRGB-like 8-bit (gamma 2.2), as a table: pow() per pixel is slow.
_GAMMA_LUT = (np.linspace(0.0, 1.0, 4096) ** (1 / 2.2) * 255.0 + 0.5).astype(np.uint8)


@dataclass
class CameraImage:
    """One rendered camera frame."""

    rgb: np.ndarray
    """[H x W x 3] uint8."""
    depth: np.ndarray
    """[H x W] float32 z-depth, metres (0 = no hit)."""
    object_id: np.ndarray
    """[H x W] int32 object id per pixel (-1 background or sky)."""


def pinhole_rays(k: np.ndarray, width: int, height: int, t_w_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World origin [3] and directions [H*W x 3] with unit z in the optical frame (t = z-depth)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    d = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    return t_w_c[:3, 3], rotate(t_w_c[:3, :3], d)


def render_camera(
    caster: Raycaster, cfg: CameraConfig, t_w_c: np.ndarray, lighting: Lighting, rng: np.random.Generator, t: float
) -> CameraImage:
    """Render RGB, z-depth and object ids of the camera with world pose t_w_c (camera_optical)."""
    origin, dirs = pinhole_rays(cfg.k, cfg.width, cfg.height, t_w_c)
    hits = caster.cast(origin[None], dirs)
    hit = hits.hit
    mat = np.where(hit, hits.material, 0)
    radiance = _shade(hits, mats.table("albedo")[mat], mats.table("texture")[mat], lighting, 0)
    # Water mirrors the sky (Schlick's Fresnel): bright at grazing angles, wave normals give texture.
    water = np.isin(mat, mats.WATER_IDS) & hit
    cos_i = np.abs(np.einsum("nj,nj->n", hits.normals, dirs)) / np.linalg.norm(dirs, axis=1)
    fresnel = np.where(water, 0.02 + 0.98 * (1.0 - cos_i) ** 5, 0.0)[:, None]
    sky = np.asarray(lighting.sky_rgb)[None]
    radiance = np.where(hit[:, None], radiance * (1.0 - fresnel) + fresnel * sky, sky)
    beta = np.asarray(lighting.attenuation)
    if beta.any():
        dist = np.where(hit, hits.t * np.linalg.norm(dirs, axis=1), np.inf)
        trans = np.exp(-beta[None] * dist[:, None])
        radiance = radiance * trans + np.asarray(lighting.backscatter)[None] * (1.0 - trans)
    noise = rng.standard_normal(radiance.shape, dtype=np.float32) * np.float32(cfg.noise_std)
    img = radiance.astype(np.float32) * np.float32(cfg.exposure_at(t)) + noise
    rgb = _GAMMA_LUT[(np.clip(img, 0.0, 1.0) * (len(_GAMMA_LUT) - 1)).astype(np.int32)]
    depth = np.where(hit, hits.t, 0.0).astype(np.float32)
    shape = (cfg.height, cfg.width)
    return CameraImage(rgb.reshape(*shape, 3), depth.reshape(shape), hits.object_id.reshape(shape).astype(np.int32))


def nir_radiance(hits: Hits, lighting: Lighting) -> np.ndarray:
    """[N] near-IR radiance of hits (sunlight reflected with the NIR reflectance), sky for misses."""
    mat = np.where(hits.hit, hits.material, 0)
    nir = _shade(hits, mats.table("nir")[mat][:, None], mats.table("texture")[mat], lighting, 101)[:, 0]
    return np.where(hits.hit, nir, lighting.sky_nir)


def to_mono16(values: np.ndarray, noise_std: float, rng: np.random.Generator, *, gain: float = 30000.0) -> np.ndarray:
    """Radiance in about [0, 1] -> uint16 counts with Gaussian noise."""
    counts = values * gain + rng.normal(0.0, noise_std, values.shape)
    return np.clip(counts, 0, 65535).astype(np.uint16)


def lidar_directions(cfg: LidarConfig) -> tuple[np.ndarray, np.ndarray]:
    """Unit beam directions [rings x columns x 3] in the lidar frame and the column azimuths.

    Row 0 is the highest beam; column c looks at azimuth pi - 2 pi (c + 0.5) / columns, so the
    middle column looks forward (+x) and the image left is the sensor's left, as a destaggered
    Ouster image.
    """
    el = np.radians(np.linspace(cfg.vfov_deg[1], cfg.vfov_deg[0], cfg.rings))
    az = np.pi - 2 * np.pi * (np.arange(cfg.columns) + 0.5) / cfg.columns
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1), az


LIDAR_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("t", "<f4")])
RADAR_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("doppler", "<f4"), ("rcs", "<f4")])


@dataclass
class LidarScan:
    """One LiDAR revolution."""

    points: np.ndarray
    """[N] structured LIDAR_DTYPE (lidar frame), valid returns only."""
    object_id: np.ndarray
    """[N] object id per point (-1 background)."""
    ambient: np.ndarray | None
    """[rings x columns] uint16 panoramic ambient (near-IR) image (None when not requested)."""


def render_lidar(
    caster: Raycaster,
    cfg: LidarConfig,
    t_w_l: np.ndarray,
    lighting: Lighting,
    rng: np.random.Generator,
    *,
    t_w_l_end: np.ndarray | None = None,
    ambient: bool = True,
) -> LidarScan:
    """Spin the LiDAR once, starting at world pose t_w_l.

    With t_w_l_end (the pose one scan period later) every column fires from the pose interpolated
    at its time, so the points (in the sensor frame at their own time t, not deskewed) carry the
    motion distortion of a real spinning LiDAR; the scene itself is frozen during the sweep.
    ambient=False skips the panoramic ambient image (scenes with a pinhole ambient view).
    """
    dirs_grid, _ = lidar_directions(cfg)
    dirs_l = dirs_grid.reshape(-1, 3)
    if t_w_l_end is None:
        origins, dirs_w = t_w_l[:3, 3][None], rotate(t_w_l[:3, :3], dirs_l)
    else:
        poses = interpolate_poses(t_w_l, t_w_l_end, np.arange(cfg.columns) / cfg.columns)  # [C x 4 x 4]
        dirs_w = np.einsum("cij,rcj->rci", poses[:, :3, :3], dirs_grid).reshape(-1, 3)
        origins = np.broadcast_to(poses[None, :, :3, 3], (cfg.rings, cfg.columns, 3)).reshape(-1, 3)
    hits = caster.cast(origins, dirs_w)
    mat = np.where(hits.hit, hits.material, 0)
    cos_inc = np.abs(np.sum(hits.normals * dirs_w, axis=1))
    # Water returns only near normal incidence (specular): dropout rises with the grazing angle.
    drop = mats.table("lidar_dropout")[mat] * (1.0 - 0.5 * cos_inc**4)
    rng_ = hits.t + rng.normal(0.0, cfg.range_noise_std, hits.t.shape)
    keep = hits.hit & (rng_ >= cfg.min_range) & (rng_ <= cfg.max_range) & (rng.random(hits.t.shape) >= drop)
    ring, col = np.divmod(np.arange(cfg.rings * cfg.columns), cfg.columns)
    xyz = dirs_l[keep] * rng_[keep, None]
    pts = np.zeros(int(keep.sum()), LIDAR_DTYPE)
    pts["x"], pts["y"], pts["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    pts["intensity"] = (1000.0 * mats.table("nir")[mat] * cos_inc)[keep]
    pts["ring"] = ring[keep]
    pts["t"] = (col[keep] / cfg.columns * cfg.scan_period_s).astype(np.float32)
    image = None
    if ambient:
        image = to_mono16(nir_radiance(hits, lighting), cfg.ambient_noise_std, rng).reshape(cfg.rings, cfg.columns)
    return LidarScan(pts, hits.object_id[keep].astype(np.int32), image)


__all__ = [
    "CameraConfig",
    "LidarConfig",
    "Lighting",
    "Mount",
    "PoseNoiseConfig",
    "RadarConfig",
    "render_camera",
    "render_lidar",
    "transform_points",
]
