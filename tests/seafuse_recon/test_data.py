"""transforms.json loading (nerfstudio / instant-ngp conventions)."""

import json
import math

import numpy as np
import pytest

from seafuse_recon.cameras import GL_TO_CV
from seafuse_recon.data import DatasetError, PixelStore, declared_box, load_transforms, scene_box


def test_loader_reads_intrinsics_poses_depth_and_holdout(tiny_dataset):
    train, test = load_transforms(tiny_dataset, holdout_every=4)
    assert len(train) == 6 and len(test) == 2
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    f = train[0]
    assert f.image.shape == (18, 24, 3) and f.image.dtype == np.uint8
    assert np.allclose(f.intrinsics, [meta["fl_x"], meta["fl_y"], 12, 9])
    gl = np.asarray(meta["frames"][1]["transform_matrix"])  # frames 0 and 4 are held out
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


def copy_with_frames(tiny_dataset, tmp_path, edit):
    """A copy of the tiny dataset's transforms.json (images referenced in place), frames edited by `edit`."""
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    for fr in meta["frames"]:
        fr["file_path"] = str(tiny_dataset / fr["file_path"])
        fr.pop("depth_file_path", None)
    meta["frames"] = edit(meta["frames"])
    (tmp_path / "transforms.json").write_text(json.dumps(meta))
    return tmp_path


def test_frames_without_an_image_or_pose_are_skipped_with_one_warning(tiny_dataset, tmp_path, caplog):
    def edit(frames):
        broken = [{**frames[1], "file_path": "gone/0001.png"}, {**frames[2], "file_path": "gone/0002.png"}]
        (tmp_path / "bad.png").write_bytes(b"not a png")
        broken.append({**frames[3], "file_path": str(tmp_path / "bad.png")})
        broken.append({"file_path": frames[4]["file_path"]})  # no pose
        return [frames[0], *broken, *frames[5:]]

    folder = copy_with_frames(tiny_dataset, tmp_path, edit)
    with caplog.at_level("WARNING", logger="seafuse_recon.data"):
        train, test = load_transforms(folder, holdout_every=2)
    assert len(caplog.records) == 1
    message = caplog.records[0].getMessage()
    assert "skipped 4 of 8 frames" in message and "gone/0001.png" in message and "using 4" in message
    assert len(train) + len(test) == 4 and len(test) == 2  # usable frames 0, 2 held out (0, 2, 4, ...)


def test_too_few_usable_frames_is_a_clear_error(tiny_dataset, tmp_path):
    folder = copy_with_frames(tiny_dataset, tmp_path, lambda frames: [frames[0], {**frames[1], "file_path": "x.png"}])
    with pytest.raises(DatasetError, match=r"1 usable frames of 2, need 3; first problem: image .*x.png not found"):
        load_transforms(folder, min_frames=3)


def test_held_out_views_are_every_eighth_from_the_first(tiny_dataset):
    train, test = load_transforms(tiny_dataset)
    everything, _ = load_transforms(tiny_dataset, holdout_every=0)
    assert len(test) == 1 and np.array_equal(test[0].c2w, everything[0].c2w)
    assert [f.c2w.tolist() for f in train] == [f.c2w.tolist() for f in everything[1:]]


def test_opencv_distortion_is_undone(tiny_dataset, tmp_path):
    """A dot drawn where the distorted camera sees a point lands, after loading, where a pinhole sees it."""
    import cv2

    k1, k2, p1, p2 = 0.25, -0.05, 0.004, -0.003
    fx, fy, cx, cy, w, h = 300.0, 300.0, 200.0, 150.0, 400, 300
    point = np.array([[0.45, 0.35]])  # normalised image coordinates x/z, y/z
    distorted = cv2.projectPoints(np.array([[*point[0], 1.0]]), np.zeros(3), np.zeros(3),
                                  np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), np.array([k1, k2, p1, p2]))[0]  # fmt: skip
    image = np.zeros((h, w, 3), np.uint8)
    cv2.circle(image, tuple(int(np.rint(v)) for v in distorted[0, 0]), 2, (255, 255, 255), -1)
    cv2.imwrite(str(tmp_path / "dot.png"), image)
    frame = {"file_path": "dot.png", "transform_matrix": np.eye(4).tolist()}
    meta = {"fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy, "w": w, "h": h, "frames": [frame]}
    for name, coeffs in (("distorted", dict(k1=k1, k2=k2, p1=p1, p2=p2)), ("pinhole", {})):
        (tmp_path / "transforms.json").write_text(json.dumps({**meta, **coeffs}))
        (loaded,), _ = load_transforms(tmp_path, holdout_every=0)
        gray = loaded.image[:, :, 0].astype(float)
        vs, us = np.mgrid[:h, :w]
        found = np.array([(us * gray).sum(), (vs * gray).sum()]) / gray.sum()  # the dot's centroid
        if name == "distorted":
            assert np.abs(found - [cx + fx * point[0, 0], cy + fy * point[0, 1]]).max() <= 0.7
        else:
            assert np.abs(found - distorted[0, 0]).max() <= 0.7


def test_aabb_scale_declares_instant_ngps_box_around_the_cameras(tiny_dataset, tmp_path):
    assert declared_box(tiny_dataset, []) is None  # the tiny dataset declares none
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    (tmp_path / "transforms.json").write_text(json.dumps({**meta, "aabb_scale": 4}))
    # Instant-NGP's defaults (scale 0.33, offset 0.5): the cube of side 4 about 0.5 is |p| <= 2 / 0.33.
    assert np.allclose(declared_box(tmp_path, []), [[-2 / 0.33] * 3, [2 / 0.33] * 3])
    # Its own scale and a per-axis offset, given in Instant-NGP's axis order (p_y, p_z, p_x).
    (tmp_path / "transforms.json").write_text(json.dumps({**meta, "aabb_scale": 2, "scale": 0.5,
                                                          "offset": [0.5, 1.5, 0.0]}))  # fmt: skip
    assert np.allclose(declared_box(tmp_path, []), [[-1.0, -2.0, -4.0], [3.0, 2.0, 0.0]])
    train, _ = load_transforms(tiny_dataset)
    far = max(train, key=lambda f: np.abs(f.c2w[:3, 3]).max())
    far.c2w = far.c2w.copy()
    far.c2w[:3, 3] = [50.0, -60.0, 1.0]
    box = declared_box(tmp_path, [far])
    assert box[1][0] == 50.0 and box[0][1] == -60.0 and box[0][2] == -4.0, "the cameras are inside the box"
    for bad in ({"scale": "big"}, {"offset": [1, 2]}, {"scale": 0}):
        (tmp_path / "transforms.json").write_text(json.dumps({**meta, "aabb_scale": 4, **bad}))
        with pytest.raises(DatasetError, match="aabb_scale"):
            declared_box(tmp_path, [])
