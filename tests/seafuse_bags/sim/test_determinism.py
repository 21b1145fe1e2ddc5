"""Same seed -> identical arrays; another seed -> another scene."""

from __future__ import annotations

import numpy as np
import pytest

from tests.seafuse_bags.sim.conftest import small_scene

ARRAYS = ("rgb", "depth", "lidar_points", "lidar_ambient", "radar_points", "nav_pose", "base_pose", "homography")


def _assert_same(a, b):
    for name in ARRAYS:
        va, vb = getattr(a, name), getattr(b, name)
        assert (va is None) == (vb is None), name
        if va is not None:
            assert va.dtype == vb.dtype and np.array_equal(va, vb), name
    assert [(x.label, x.center.tolist(), x.yaw) for x in a.boxes] == [
        (x.label, x.center.tolist(), x.yaw) for x in b.boxes
    ]


@pytest.mark.parametrize("scene", ["harbor", "tidal_flat", "underwater"])
def test_same_seed_gives_identical_frames(scene):
    first = list(small_scene(scene, seed=11).frames(seconds=1.0, rate_hz=2.0))
    second = list(small_scene(scene, seed=11).frames(seconds=1.0, rate_hz=2.0))
    assert len(first) == len(second) == 2
    for a, b in zip(first, second):
        _assert_same(a, b)


def test_frame_is_independent_of_iteration_start():
    scene = small_scene("harbor", seed=2)
    late = next(iter(scene.frames(seconds=0.5, rate_hz=2.0, start_s=1.0)))
    full = list(scene.frames(seconds=1.5, rate_hz=2.0))
    _assert_same(late, full[2])


def test_other_seed_changes_the_scene():
    a = next(iter(small_scene("harbor", seed=1).frames(seconds=0.5, rate_hz=2.0)))
    b = next(iter(small_scene("harbor", seed=2).frames(seconds=0.5, rate_hz=2.0)))
    assert not np.array_equal(a.rgb, b.rgb)
    assert [x.center.tolist() for x in a.boxes] != [x.center.tolist() for x in b.boxes]
