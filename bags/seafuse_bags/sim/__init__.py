"""Procedural, seeded multimodal sensor simulator (core: NumPy + Open3D ray casting, no ROS).

Generate training data without bags::

    from seafuse_bags.sim import make_scene

    # detector: harbor camera + radar + GT boxes (skip the LiDAR for speed)
    scene = make_scene("harbor", seed=3, boats=6, sea_state=2.0)
    for frame in scene.frames(seconds=60, rate_hz=5, sensors=("camera", "radar")):
        frame.rgb, frame.camera_k, frame.radar_points, frame.boxes  # boxes in base_link

    # matcher: tidal_flat camera / NIR ambient pairs with the plane-induced homography
    for frame in make_scene("tidal_flat", seed=1, altitude=80.0).frames(seconds=30, rate_hz=1):
        frame.rgb, frame.lidar_ambient, frame.homography  # p_ambient ~ H @ p_camera

    # recon: posed images with depth (camera_pose = map -> camera_optical)
    for frame in make_scene("underwater", seed=2, object="blade").frames(seconds=40, rate_hz=1):
        frame.rgb, frame.depth, frame.camera_k, frame.camera_pose

Vary datasets through the per-scene configs (HarborConfig, TidalFlatConfig, UnderwaterConfig:
resolution via ``camera=CameraConfig(...)``, sea state, lighting, object counts...), or with
dotted overrides (``seafuse_bags.sim.overrides.apply_overrides(cfg, ["camera.width=640"])``).
Frame k of a scene is a pure function of (seed, k, rate): iterating twice gives identical arrays.
"""

from __future__ import annotations

import dataclasses

from seafuse_bags.sim.frame import CLASS_NAMES, Box, Frame
from seafuse_bags.sim.harbor import HarborConfig, HarborScene
from seafuse_bags.sim.scene import SimScene
from seafuse_bags.sim.sensors import CameraConfig, LidarConfig, Lighting, Mount, PoseNoiseConfig, RadarConfig
from seafuse_bags.sim.tidal_flat import AmbientViewConfig, TidalFlatConfig, TidalFlatScene
from seafuse_bags.sim.underwater import UnderwaterConfig, UnderwaterScene

SCENES: dict[str, tuple[type, type]] = {
    "harbor": (HarborScene, HarborConfig),
    "tidal_flat": (TidalFlatScene, TidalFlatConfig),
    "underwater": (UnderwaterScene, UnderwaterConfig),
}


def make_config(name: str, **overrides):
    """Default config of scene `name` with top-level fields replaced (e.g. boats=8, camera=CameraConfig(...))."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r} (have {sorted(SCENES)})")
    return dataclasses.replace(SCENES[name][1](), **overrides)


def make_scene(name: str, seed: int = 0, config=None, **overrides) -> SimScene:
    """Build scene `name` ('harbor', 'tidal_flat', 'underwater') with a seed and config overrides."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r} (have {sorted(SCENES)})")
    cfg = config if config is not None else make_config(name, **overrides)
    if config is not None and overrides:
        cfg = dataclasses.replace(config, **overrides)
    cfg.validate()
    return SCENES[name][0](cfg, seed=seed)


__all__ = [
    "CLASS_NAMES",
    "SCENES",
    "AmbientViewConfig",
    "Box",
    "CameraConfig",
    "Frame",
    "HarborConfig",
    "LidarConfig",
    "Lighting",
    "Mount",
    "PoseNoiseConfig",
    "RadarConfig",
    "SimScene",
    "TidalFlatConfig",
    "UnderwaterConfig",
    "make_config",
    "make_scene",
]
