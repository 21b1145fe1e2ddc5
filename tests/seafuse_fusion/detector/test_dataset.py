"""The rendered-scene cache: reused only while its render key matches, rendered again otherwise."""

from __future__ import annotations

import numpy as np

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.dataset import cached_render_key, generate_split, load_frames, render_key, scene_recipe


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
