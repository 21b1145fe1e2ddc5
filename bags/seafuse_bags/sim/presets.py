"""Named configuration presets: 'default' (full resolution) and 'shipped' (small bags in bags/data)."""

from __future__ import annotations

import dataclasses

from seafuse_bags.sim import make_config

PRESETS = ("default", "shipped")


def _small_camera(cfg, width: int = 160, height: int = 120):
    return dataclasses.replace(cfg.camera, width=width, height=height, noise_std=0.006)


def _small_lidar(cfg, rings: int = 16, columns: int = 512):
    return None if cfg.lidar is None else dataclasses.replace(cfg.lidar, rings=rings, columns=columns)


def preset_config(scene: str, preset: str = "default", **overrides):
    """Config of `scene` for a named preset, with top-level overrides applied last."""
    if preset not in PRESETS:
        raise KeyError(f"unknown preset {preset!r} (have {PRESETS})")
    cfg = make_config(scene)
    if preset == "shipped":
        changes = {"camera": _small_camera(cfg)}
        if scene == "harbor":
            changes["lidar"] = _small_lidar(cfg)
        elif scene == "tidal_flat":
            changes.update(
                lidar=_small_lidar(cfg, 16, 256),
                ambient=dataclasses.replace(cfg.ambient, width=128, height=96),
                cell=2.5,
            )
        elif scene == "underwater":
            changes["seabed_cell"] = 0.4
        cfg = dataclasses.replace(cfg, **changes)
    return dataclasses.replace(cfg, **overrides) if overrides else cfg


# One fixed recipe per shipped bag: (seed, seconds, rate_hz). Change it only together with the bags.
SHIPPED = {
    "harbor": (3, 10.0, 4.0),
    "tidal_flat": (1, 10.0, 3.0),
    "underwater": (2, 10.0, 4.0),
}
