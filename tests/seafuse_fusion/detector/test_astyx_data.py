"""Astyx frames as detector records: classes, FV masks from the projected boxes, the cache, the
scene-rotation augmentation and the scores with ignored regions and difficulties."""

from __future__ import annotations

import numpy as np
import pytest

from seafuse_bags.astyx import read_frame
from seafuse_fusion.detector.astyx_data import box_rows, class_mask, frame_record, load_records
from seafuse_fusion.detector.augment import rotate_scene
from seafuse_fusion.detector.config import load_profile
from seafuse_fusion.detector.dataset import DetectionDataset, gt_boxes
from seafuse_fusion.detector.evaluate import score
from seafuse_fusion.detector.types import Boxes
from tests.seafuse_bags.astyx_fixture import write_astyx_folder

CFG = load_profile("astyx")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return write_astyx_folder(tmp_path_factory.mktemp("astyx"), frames=3)


def test_profile_is_the_astyx_rig():
    assert CFG.classes == ("car",) and CFG.encoder.intensity_field == "magnitude"
    assert (CFG.model.image_width, CFG.model.image_height) == (512, 152) and CFG.grid.cell == pytest.approx(1.25)


def test_cars_are_the_class_and_trucks_ignored(folder):
    boxes, occlusion, ignore = box_rows(read_frame(folder, 0), CFG.classes)
    assert boxes[:, 7].tolist() == [0, 0] and occlusion.tolist() == [0, 1]
    assert len(ignore) == 1 and ignore[0, 7] == -1 and ignore[0, 3] == pytest.approx(9.0)


def test_the_fv_mask_covers_the_projected_cars(folder):
    record = frame_record(read_frame(folder, 0), CFG)
    assert record["image"].shape == (152, 512, 3) and record["mask"].shape == (152, 512)
    k, ext = record["camera_k"].astype(np.float64), record["ext_camera"].astype(np.float64)
    for box in record["boxes"]:
        cam = (box[:3] - ext[:3, 3]) @ ext[:3, :3]
        u, v = (k @ cam)[:2] / (k @ cam)[2]
        assert record["mask"][int(v), int(u)] == 1  # the car's own class + 1 at its projected centre
    assert 0 < (record["mask"] > 0).mean() < 0.2
    behind = record["boxes"].copy()
    behind[:, 0] = -10.0
    assert not class_mask(behind, k, ext, (512, 152)).any()


def test_records_are_cached_and_a_broken_frame_is_skipped(folder, tmp_path):
    (folder / "radar_6455" / "000002.txt").rename(folder / "radar_6455" / "000002.bak")
    try:
        records, skipped = load_records(folder, [0, 1, 2], CFG, cache=tmp_path, log=lambda _line: None)
    finally:
        (folder / "radar_6455" / "000002.bak").rename(folder / "radar_6455" / "000002.txt")
    assert [r["index"] for r in records] == [0, 1] and len(skipped) == 1 and "000002.txt" in skipped[0]
    assert len(list((tmp_path / "512x152").glob("*.npz"))) == 2
    again, _ = load_records(folder, [0, 1], CFG, cache=tmp_path)
    for a, b in zip(records, again):
        np.testing.assert_array_equal(a["image"], b["image"])
        np.testing.assert_array_equal(a["radar"], b["radar"])
        np.testing.assert_array_equal(a["boxes"], b["boxes"])


def test_a_turned_scene_keeps_image_and_boxes_together(folder):
    record = frame_record(read_frame(folder, 0), CFG)
    turned = rotate_scene(record, np.radians(8.0))
    redrawn = class_mask(turned["boxes"], record["camera_k"], record["ext_camera"], (512, 152))
    overlap = ((redrawn > 0) & (turned["mask"] > 0)).sum() / ((redrawn > 0) | (turned["mask"] > 0)).sum()
    assert overlap > 0.9
    np.testing.assert_allclose(np.linalg.norm(turned["radar"][:, :2], axis=1),
                               np.linalg.norm(record["radar"][:, :2], axis=1), rtol=1e-5)  # fmt: skip
    np.testing.assert_allclose(turned["boxes"][:, 6] - record["boxes"][:, 6], np.radians(8.0), atol=1e-6)
    sample = DetectionDataset([record], CFG, flip=True, scene_rotation_deg=10.0)[0]
    assert sample["raster"].shape == (3, CFG.encoder.size, CFG.encoder.size) and (sample["index"] >= 0).any()


def test_scores_ignore_trucks_and_harder_objects(folder):
    records, _ = load_records(folder, [0], CFG, cache=None)
    f = records[0]
    perfect = gt_boxes(f["boxes"])
    truck = gt_boxes(f["ignore"])
    truck.class_id[:] = 0
    res = score([Boxes.concat([perfect, truck])], [f], CFG)
    assert res["ap_bev50"]["car"] == pytest.approx(100.0)  # the box on the truck is no false positive
    assert res["ap3d50"]["car"] == pytest.approx(100.0)
    # Only the visible car found: easy is complete (the occluded one is ignored there), moderate is not.
    res = score([perfect.select(np.array([True, False]))], [f], CFG)
    assert res["ap_bev50_by_difficulty"]["car"]["easy"] == pytest.approx(100.0)
    assert res["ap_bev50_by_difficulty"]["car"]["moderate"] == pytest.approx(50.0)
    assert res["gt_by_difficulty"]["car"] == {"easy": 1, "moderate": 2, "hard": 2}
