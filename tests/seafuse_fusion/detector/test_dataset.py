"""The rendered-scene cache: reused only while its render key matches, rendered again otherwise."""

from __future__ import annotations

import numpy as np

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.dataset import (
    cached_render_key,
    generate_split,
    load_frames,
    render_key,
    scene_recipe,
    split_dir,
)


def test_cache_is_reused_while_its_key_matches_and_rendered_again_when_stale(tmp_path):
    cfg = DetectorConfig()
    logs: list[str] = []
    (path,) = generate_split("val", 1, 2, cfg=cfg, root=tmp_path, log=logs.append)
    key = render_key(scene_recipe("val", 0), 2, 1.0, cfg)
    assert cached_render_key(path) == key and len(logs) == 1
    frames = load_frames([path])
    assert len(frames) == 2 and frames[0]["image"].shape == (cfg.model.image_height, cfg.model.image_width, 3)

    generate_split("val", 1, 2, cfg=cfg, root=tmp_path, log=logs.append)
    assert len(logs) == 1  # same key: not rendered again

    # A cache written by another simulator version (here: its key rewritten) is rendered again.
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["render_key"] = np.array("written-by-an-older-simulator")
    np.savez_compressed(path, **arrays)
    generate_split("val", 1, 2, cfg=cfg, root=tmp_path, log=logs.append)
    assert len(logs) == 2 and cached_render_key(path) == key
    np.testing.assert_array_equal(load_frames([path])[1]["image"], frames[1]["image"])  # deterministic render

    # Another sampling of the same scene is another key.
    assert render_key(scene_recipe("val", 0), 3, 1.0, cfg) != key
    assert cached_render_key(tmp_path / "missing.npz") is None


def test_each_image_size_has_its_own_cache_of_the_same_scenes(tmp_path):
    small, large = DetectorConfig(), DetectorConfig().with_image_size(320, 240)
    (path_small,) = generate_split("val", 1, 1, cfg=small, root=tmp_path, log=lambda _m: None)
    (path_large,) = generate_split("val", 1, 1, cfg=large, root=tmp_path, log=lambda _m: None)
    assert path_small == split_dir(tmp_path, "val", small) / "scene_0000.npz" == tmp_path / "160x120/val/scene_0000.npz"
    assert path_large == tmp_path / "320x240/val/scene_0000.npz"
    assert cached_render_key(path_small) == render_key(scene_recipe("val", 0), 1, 1.0, small)  # not overwritten
    (f_small,), (f_large,) = load_frames([path_small]), load_frames([path_large])
    assert f_small["image"].shape == (120, 160, 3) and f_large["image"].shape == (240, 320, 3)
    # Same scene: radar and labels are identical, the intrinsics scale with the image.
    np.testing.assert_array_equal(f_small["radar"], f_large["radar"])
    np.testing.assert_array_equal(f_small["boxes"], f_large["boxes"])
    np.testing.assert_allclose(f_large["camera_k"][:2], 2 * f_small["camera_k"][:2], rtol=1e-6)
