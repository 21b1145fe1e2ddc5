"""Small, fast scene configurations shared by the simulator tests."""

from __future__ import annotations

import dataclasses

import pytest

from seafuse_bags.sim import make_scene
from seafuse_bags.sim.presets import preset_config


def small_scene(name: str, seed: int = 0, **overrides):
    """Scene with the 'shipped' preset and a 96 x 72 camera (fast to render)."""
    cfg = preset_config(name, "shipped")
    overrides.setdefault("camera", dataclasses.replace(cfg.camera, width=96, height=72))
    cfg = dataclasses.replace(cfg, **overrides)
    return make_scene(name, seed=seed, config=cfg)


@pytest.fixture(scope="module")
def harbor_frames():
    return list(small_scene("harbor", seed=5).frames(seconds=1.0, rate_hz=2.0))
