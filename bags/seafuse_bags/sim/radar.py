"""mmWave radar model: ray-cast detections, Doppler, RCS, sea clutter and multipath ghosts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seafuse_bags.sim import materials as mats
from seafuse_bags.sim.geometry import invert, rotate, transform_points
from seafuse_bags.sim.raycast import Raycaster
from seafuse_bags.sim.sensors import RADAR_DTYPE, RadarConfig

GHOST_ID = -2
CLUTTER_ID = -3


@dataclass
class RadarScan:
    """One radar frame."""

    points: np.ndarray
    """[N] structured RADAR_DTYPE in the radar frame (x, y, z, doppler, rcs)."""
    object_id: np.ndarray
    """[N] object id per detection: >= 0 an object, -1 background, -2 ghost, -3 sea clutter."""


def _fan(cfg: RadarConfig) -> np.ndarray:
    """Unit ray directions [A*E x 3] in the radar frame covering the FOV."""
    az = np.radians(np.linspace(-cfg.azimuth_fov_deg / 2, cfg.azimuth_fov_deg / 2, cfg.azimuth_rays))
    el = np.radians(np.linspace(-cfg.elevation_fov_deg / 2, cfg.elevation_fov_deg / 2, cfg.elevation_rays))
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


def _one_per_cell(det: np.ndarray, ranges: np.ndarray, azimuth: np.ndarray, cfg: RadarConfig) -> np.ndarray:
    """Keep one ray hit per (range, azimuth) resolution cell, as a radar's detector does."""
    idx = np.flatnonzero(det)
    cells = np.stack(
        [np.floor(ranges[idx] / cfg.range_resolution), np.floor(azimuth[idx] / np.radians(cfg.azimuth_resolution_deg))],
        -1,
    )
    _, first = np.unique(cells, axis=0, return_index=True)
    out = np.zeros_like(det)
    out[idx[first]] = True
    return out


def _to_spherical(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.linalg.norm(p, axis=1)
    return r, np.arctan2(p[:, 1], p[:, 0]), np.arcsin(np.clip(p[:, 2] / np.maximum(r, 1e-9), -1, 1))


def _from_spherical(r: np.ndarray, az: np.ndarray, el: np.ndarray) -> np.ndarray:
    return np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], -1)


def render_radar(
    caster: Raycaster,
    cfg: RadarConfig,
    t_w_r: np.ndarray,
    *,
    sensor_velocity: np.ndarray,
    object_velocities: np.ndarray,
    rng: np.random.Generator,
    sea_state: float = 1.0,
    water_level: float = 0.0,
) -> RadarScan:
    """Radar detections at world pose t_w_r.

    sensor_velocity [3] and object_velocities [K x 3] are world-frame velocities (m/s); Doppler is
    the radial component of the hit's velocity relative to the sensor (positive = receding).
    """
    dirs_r = _fan(cfg)
    dirs_w = rotate(t_w_r[:3, :3], dirs_r)
    hits = caster.cast(t_w_r[:3, 3][None], dirs_w)
    mat = np.where(hits.hit, hits.material, 0)
    det = hits.hit & (hits.t <= cfg.max_range) & (rng.random(len(dirs_r)) < mats.table("radar_detect_prob")[mat])
    det = _one_per_cell(det, hits.t, np.arctan2(dirs_r[:, 1], dirs_r[:, 0]), cfg)
    oid = hits.object_id[det]
    p_w = hits.points[det]
    v_obj = np.zeros((len(oid), 3))
    moving = oid >= 0
    v_obj[moving] = object_velocities[oid[moving]]
    rcs = mats.table("rcs_dbsm")[mat[det]]

    p_w, v_obj, rcs, oid = _add_ghosts(p_w, v_obj, rcs, oid, cfg.ghost_prob, rng, water_level)

    t_r_w = invert(t_w_r)
    p_r = transform_points(t_r_w, p_w)
    u_w = (p_w - t_w_r[:3, 3]) / np.maximum(np.linalg.norm(p_w - t_w_r[:3, 3], axis=1, keepdims=True), 1e-9)
    doppler = np.sum((v_obj - sensor_velocity[None]) * u_w, axis=1)

    c_r, c_dop, c_rcs = _clutter(cfg, t_w_r, sensor_velocity, rng, sea_state, water_level)
    p_r = np.concatenate([p_r, c_r])
    doppler = np.concatenate([doppler, c_dop])
    rcs = np.concatenate([rcs, c_rcs])
    oid = np.concatenate([oid, np.full(len(c_r), CLUTTER_ID)])

    r, az, el = _to_spherical(p_r)
    r = r + rng.normal(0.0, cfg.range_noise_std, r.shape)
    az = az + np.radians(rng.normal(0.0, cfg.azimuth_noise_deg, az.shape))
    inside = (np.abs(az) <= np.radians(cfg.azimuth_fov_deg / 2)) & (r > 0) & (r <= cfg.max_range)
    idx = np.flatnonzero(inside)
    if len(idx) > cfg.max_points:
        idx = np.sort(rng.choice(idx, cfg.max_points, replace=False))
    xyz = _from_spherical(r[idx], az[idx], el[idx])
    out = np.zeros(len(idx), RADAR_DTYPE)
    out["x"], out["y"], out["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    out["doppler"] = doppler[idx] + rng.normal(0.0, cfg.doppler_noise_std, len(idx))
    out["rcs"] = rcs[idx] + rng.normal(0.0, cfg.rcs_noise_db, len(idx))
    return RadarScan(out, oid[idx].astype(np.int32))


def _add_ghosts(p_w, v_obj, rcs, oid, prob: float, rng, water_level: float):
    """Multipath: a mirrored copy of some object returns below the water surface (longer path, weaker)."""
    ghost = (oid >= 0) & (rng.random(len(oid)) < prob)
    g_w = p_w[ghost].copy()
    g_w[:, 2] = 2 * water_level - g_w[:, 2]
    return (
        np.concatenate([p_w, g_w]),
        np.concatenate([v_obj, v_obj[ghost]]),
        np.concatenate([rcs, rcs[ghost] - 6.0]),
        np.concatenate([oid, np.full(int(ghost.sum()), GHOST_ID)]),
    )


def _clutter(cfg: RadarConfig, t_w_r, sensor_velocity, rng, sea_state: float, water_level: float):
    """Sea clutter: weak returns from wave crests on the water within clutter_range."""
    n = int(rng.poisson(cfg.clutter_per_frame * max(sea_state, 0.0)))
    rr = cfg.clutter_range * np.sqrt(rng.uniform(0.02, 1.0, n))
    az = np.radians(rng.uniform(-cfg.azimuth_fov_deg / 2, cfg.azimuth_fov_deg / 2, n))
    yaw = np.arctan2(t_w_r[1, 0], t_w_r[0, 0])
    p_w = np.stack(
        [t_w_r[0, 3] + rr * np.cos(az + yaw), t_w_r[1, 3] + rr * np.sin(az + yaw), np.full(n, water_level)], -1
    )
    p_w[:, 2] += rng.normal(0.0, 0.2 * sea_state, n)
    u = (p_w - t_w_r[:3, 3]) / np.maximum(np.linalg.norm(p_w - t_w_r[:3, 3], axis=1, keepdims=True), 1e-9)
    wave_v = rng.normal(0.0, 0.5 * sea_state, (n, 3))
    doppler = np.sum((wave_v - sensor_velocity[None]) * u, axis=1)
    rcs = rng.normal(-15.0, 3.0, n)
    return transform_points(invert(t_w_r), p_w), doppler, rcs
