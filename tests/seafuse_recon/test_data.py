"""transforms.json loading (nerfstudio / instant-ngp conventions)."""

import json
import math

import numpy as np
import pytest

from seafuse_recon.cameras import GL_TO_CV
from seafuse_recon.data import DatasetError, PixelStore, load_transforms, scene_box


def test_loader_reads_intrinsics_poses_depth_and_holdout(tiny_dataset):
    train, test = load_transforms(tiny_dataset, holdout_every=4)
    assert len(train) == 6 and len(test) == 2
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    f = train[0]
    assert f.image.shape == (18, 24, 3) and f.image.dtype == np.uint8
    assert np.allclose(f.intrinsics, [meta["fl_x"], meta["fl_y"], 12, 9])
    gl = np.asarray(meta["frames"][0]["transform_matrix"])
    assert np.allclose(f.c2w, gl @ GL_TO_CV)
    # Optical z axis looks at the scene centre (the synthetic orbit looks at the origin).
    to_origin = -f.c2w[:3, 3] / np.linalg.norm(f.c2w[:3, 3])
    assert np.dot(f.c2w[:3, 2], to_origin) > 0.99
    assert f.depth is not None and f.depth.shape == (18, 24) and f.depth.max() > 1.0
    box = scene_box(train)
    assert (box[0] < -1).all() or box[0][2] < 0


def test_camera_angle_x_and_split_files(tiny_dataset, tmp_path):
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    angle = 2 * math.atan(0.5 * meta["w"] / meta["fl_x"])
    for name, frames in (("train", meta["frames"][:5]), ("test", meta["frames"][5:])):
        entries = [{**fr, "file_path": str(tiny_dataset / fr["file_path"]).removesuffix(".png")} for fr in frames]
        for e in entries:
            e.pop("depth_file_path")
        (tmp_path / f"transforms_{name}.json").write_text(json.dumps({"camera_angle_x": angle, "frames": entries}))
    train, test = load_transforms(tmp_path, downscale=2)
    assert len(train) == 5 and len(test) == 3
    assert train[0].image.shape == (9, 12, 3)
    assert np.isclose(train[0].intrinsics[0], meta["fl_x"] / 2)
    assert train[0].depth is None


def test_bad_folder_is_a_clear_error(tmp_path):
    with pytest.raises(DatasetError, match="transforms"):
        load_transforms(tmp_path)
    (tmp_path / "transforms.json").write_text(json.dumps({"fl_x": 10, "frames": [{"file_path": "nope.png"}]}))
    with pytest.raises(DatasetError, match="transform_matrix"):
        load_transforms(tmp_path)


def test_pixel_store_samples_inside_frames(tiny_dataset):
    import torch

    train, _ = load_transforms(tiny_dataset)
    store = PixelStore(train)
    pick, uv, gidx = store.sample(500, frames=torch.arange(len(train)), generator=torch.Generator().manual_seed(0))
    assert (uv[:, 0] < 24).all() and (uv[:, 1] < 18).all()
    assert (gidx >= store.offsets[pick]).all() and (gidx < store.offsets[pick] + store.counts[pick]).all()
    f = train[int(pick[0])]
    u, v = int(uv[0, 0]), int(uv[0, 1])
    assert (store.colors[gidx[0]].numpy() == f.image[v, u]).all()
