"""Procedural, seeded multimodal sensor simulator (core: NumPy + Open3D ray casting, no ROS).

from seafuse_bags.sim import make_scene
scene = make_scene("harbor", seed=3, boats=6, sea_state=2.0)
for frame in scene.frames(seconds=10, rate_hz=10):
    frame.rgb, frame.radar_points, frame.boxes, ...
"""

from __future__ import annotations

import dataclasses

from seafuse_bags.sim.frame import CLASS_NAMES, Box, Frame
from seafuse_bags.sim.harbor import HarborConfig, HarborScene
from seafuse_bags.sim.scene import SimScene

SCENES: dict[str, tuple[type, type]] = {"harbor": (HarborScene, HarborConfig)}


def _register_optional() -> None:
    try:
        from seafuse_bags.sim.tidal_flat import TidalFlatConfig, TidalFlatScene

        SCENES["tidal_flat"] = (TidalFlatScene, TidalFlatConfig)
    except ImportError:
        pass
    try:
        from seafuse_bags.sim.underwater import UnderwaterConfig, UnderwaterScene

        SCENES["underwater"] = (UnderwaterScene, UnderwaterConfig)
    except ImportError:
        pass


_register_optional()


def make_config(name: str, **overrides):
    """Default config of scene `name` with top-level fields replaced (e.g. boats=8, camera=CameraConfig(...))."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r} (have {sorted(SCENES)})")
    return dataclasses.replace(SCENES[name][1](), **overrides)


def make_scene(name: str, seed: int = 0, config=None, **overrides) -> SimScene:
    """Build scene `name` ('harbor', 'tidal_flat', 'underwater') with a seed and config overrides."""
    cfg = config if config is not None else make_config(name, **overrides)
    if config is not None and overrides:
        cfg = dataclasses.replace(config, **overrides)
    cfg.validate()
    return SCENES[name][0](cfg, seed=seed)


__all__ = ["CLASS_NAMES", "SCENES", "Box", "Frame", "HarborConfig", "SimScene", "make_config", "make_scene"]
