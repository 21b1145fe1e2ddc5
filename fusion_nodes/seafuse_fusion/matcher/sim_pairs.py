"""Simulated tidal_flat camera / LiDAR-ambient pairs with exact plane-induced homographies
(seafuse_bags.sim): viewpoint gaps between the two views and illumination changes; and short streams of
such pairs from one rigid mount (the matcher node's input, for tracking.py)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .data import PairSample

GAPS_DEG = (0.0, 10.0, 20.0, 30.0)
TIMES_S = (2.0, 9.0, 17.0, 25.0)


def tidal_flat_pairs(
    count: int,
    *,
    seed: int = 100,
    gaps_deg: tuple[float, ...] = GAPS_DEG,
    times_s: tuple[float, ...] = TIMES_S,
    camera_tilt_deg: tuple[float, float] | None = None,
) -> list[PairSample]:
    """`count` pairs: RGB camera image (image 0) and uint16 ambient view (image 1), H camera -> ambient.

    Pair i tilts the ambient view by gaps_deg[i % len] (a rotation of its mount about the body
    roll axis, i.e. a viewpoint gap) and draws a new sun direction and diffuse fraction; with camera_tilt_deg
    (lo, hi) the camera also looks off nadir by an angle drawn in [lo, hi] deg toward a random direction.
    """
    streams = tidal_flat_streams(
        count, 1, seed=seed, gaps_deg=gaps_deg, times_s=times_s, camera_tilt_deg=camera_tilt_deg
    )
    return [stream[0] for stream in streams]


def tidal_flat_streams(
    count: int,
    frames: int,
    *,
    seed: int = 100,
    period_s: float = 1.0 / 3.0,
    gaps_deg: tuple[float, ...] = GAPS_DEG,
    times_s: tuple[float, ...] = TIMES_S,
    camera_tilt_deg: tuple[float, float] | None = None,
) -> list[list[PairSample]]:
    """`count` streams of `frames` pairs each, `period_s` apart: stream i is the scene, mount and lighting of
    `tidal_flat_pairs`' pair i (its first pair is that pair; camera_tilt_deg as there), rendered on as the vehicle moves. The sample
    index is i * frames + frame. Frames without a homography (the ambient view off the ground plane) are left
    out, so a stream may be shorter."""
    from seafuse_bags.sim import make_config, make_scene

    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        base = make_config("tidal_flat", lidar=None)
        gap = np.radians(gaps_deg[i % len(gaps_deg)]) * (1 if rng.random() < 0.5 else -1)
        r, p, y = base.ambient.mount.rpy
        mount = dataclasses.replace(base.ambient.mount, rpy=(r + gap, p, y))
        elev = rng.uniform(0.35, 1.3)
        az = rng.uniform(0, 2 * np.pi)
        sun = (np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev))
        lighting = dataclasses.replace(
            base.lighting, sun_dir=tuple(float(v) for v in sun), ambient=rng.uniform(0.15, 0.6)
        )
        cfg = dataclasses.replace(base, ambient=dataclasses.replace(base.ambient, mount=mount), lighting=lighting)
        if camera_tilt_deg is not None:  # drawn after the nadir pairs' draws: those pairs stay as they were
            cfg = dataclasses.replace(cfg, camera=_tilted(cfg.camera, rng, camera_tilt_deg))
        scene = make_scene("tidal_flat", seed=seed + i, config=cfg)
        start = times_s[(i // len(gaps_deg)) % len(times_s)]
        stream = []
        for k in range(frames):
            frame = scene.render(start + k * period_s, index=i + k * count)  # the pair's own at k = 0
            if frame.homography is None or frame.rgb is None or frame.lidar_ambient is None:
                continue
            stream.append(
                PairSample(i * frames + k, frame.rgb, frame.lidar_ambient, np.asarray(frame.homography, np.float64))
            )
        if stream:
            out.append(stream)
    return out


def _tilted(camera, rng: np.random.Generator, tilt_deg: tuple[float, float]):
    """The camera config with its mount turned off nadir by an angle drawn in tilt_deg (deg), toward a random
    azimuth (split into roll and a smaller pitch)."""
    tilt, azimuth = np.radians(rng.uniform(*tilt_deg)), rng.uniform(0, 2 * np.pi)
    r, p, y = camera.mount.rpy
    rpy = (r + float(tilt * np.sin(azimuth)), p - float(tilt * np.cos(azimuth)), y)
    return dataclasses.replace(camera, mount=dataclasses.replace(camera.mount, rpy=rpy))
