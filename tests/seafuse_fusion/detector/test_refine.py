"""Radar centre refinement of small-object boxes (refine.py) on hand-computed cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from seafuse_common.config import ConfigError, validate
from seafuse_fusion.detector.config import DetectorConfig, PostConfig
from seafuse_fusion.detector.infer import postprocess
from seafuse_fusion.detector.model import cell_centres
from seafuse_fusion.detector.refine import refine_centers_with_radar
from seafuse_fusion.detector.types import Boxes

CLASSES = ("boat", "buoy", "debris")


def boxes(centers_xy, class_ids) -> Boxes:
    n = len(class_ids)
    centers = np.concatenate([np.asarray(centers_xy, np.float32), np.full((n, 1), 0.8, np.float32)], 1)
    return Boxes(
        centers=centers,
        sizes=np.ones((n, 3), np.float32),
        yaw=np.zeros(n, np.float32),
        class_id=np.asarray(class_ids, np.int64),
        score=np.full(n, 0.9, np.float32),
        velocity=np.zeros((n, 3), np.float32),
    )


def radar(xy) -> np.ndarray:
    pts = np.zeros((len(xy), 5), np.float32)
    pts[:, :2] = xy
    return pts


def test_buoy_centre_moves_to_the_centroid_pushed_along_the_line_of_sight():
    post = PostConfig(radar_refine_radius_m=1.5, radar_refine_offset_m=0.4, radar_position_m=(1.0, 0.0))
    # Radar frame points at x 29 and 29.2 (y +-0.2): base_link x 30 / 30.2, centroid (30.1, 0).
    pts = radar([[29.0, 0.2], [29.2, -0.2], [10.0, 5.0]])
    out = refine_centers_with_radar(boxes([[30.6, 0.5]], [1]), pts, post, CLASSES)
    # Line of sight from the radar (1, 0) to (30.1, 0) is +x: the centre is 0.4 m beyond.
    np.testing.assert_allclose(out.centers[0], [30.5, 0.0, 0.8], atol=1e-5)


def test_other_classes_far_points_and_nan_points_leave_boxes_unchanged():
    post = PostConfig(radar_position_m=(1.0, 0.0))
    before = boxes([[20.0, 3.0], [40.0, -5.0]], [0, 1])  # a boat beside its points; a buoy with none near
    pts = radar([[19.0, 3.0], [np.nan, np.nan], [30.0, -5.0]])
    out = refine_centers_with_radar(before, pts, post, CLASSES)
    np.testing.assert_array_equal(out.centers, before.centers)
    off = dataclasses.replace(post, radar_refine_classes=())
    buoy_near = boxes([[20.0, 3.0]], [1])
    np.testing.assert_array_equal(refine_centers_with_radar(buoy_near, pts, off, CLASSES).centers, buoy_near.centers)
    assert refine_centers_with_radar(buoy_near, np.zeros((0, 5)), post, CLASSES) is buoy_near


def test_weak_returns_do_not_refine():
    post = PostConfig(radar_refine_offset_m=0.0, radar_refine_min_rcs_dbsm=-2.0, radar_position_m=(0.0, 0.0))
    pts = radar([[20.0, 0.0], [20.0, 1.0], [20.0, -1.0]])
    pts[:, 4] = [3.0, -15.0, np.nan]  # a buoy-strength return, sea clutter, an rcs that is not a number
    out = refine_centers_with_radar(boxes([[20.5, 0.3]], [1]), pts, post, CLASSES)
    np.testing.assert_allclose(out.centers[0, :2], [20.0, 0.0], atol=1e-6)  # only the 3 dBsm return counts
    ungated = dataclasses.replace(post, radar_refine_min_rcs_dbsm=-100.0)
    out = refine_centers_with_radar(boxes([[20.5, 0.3]], [1]), pts, ungated, CLASSES)
    np.testing.assert_allclose(out.centers[0, :2], [20.0, 0.5], atol=1e-6)  # the NaN-rcs point stays out
    # Without an rcs column (x, y, z, doppler) every point counts.
    out = refine_centers_with_radar(boxes([[20.5, 0.3]], [1]), pts[:, :4], post, CLASSES)
    np.testing.assert_allclose(out.centers[0, :2], [20.0, 0.0], atol=1e-6)
    with pytest.raises(ConfigError, match="min_rcs"):
        validate(DetectorConfig(post=PostConfig(radar_refine_min_rcs_dbsm=float("nan"))))


def test_a_buoy_box_without_a_strong_return_ranks_lower():
    post = PostConfig(radar_refine_miss_score_scale=0.5, radar_position_m=(0.0, 0.0))
    before = boxes([[20.0, 0.0], [30.0, 0.0], [25.0, 4.0]], [1, 1, 0])
    pts = radar([[20.2, 0.0], [30.0, 0.5]])
    pts[:, 4] = [3.0, -15.0]  # the second buoy sees only clutter
    out = refine_centers_with_radar(before, pts, post, CLASSES)
    np.testing.assert_allclose(out.score, [0.9, 0.45, 0.9])  # boats are not refined, so not rescored
    np.testing.assert_array_equal(out.centers[1], before.centers[1])
    assert refine_centers_with_radar(before, None, post, CLASSES) is before  # camera-only: nothing changes


def test_decoding_applies_the_threshold_after_the_rescoring():
    """One buoy cell scoring 0.6 against a 0.4 threshold: published refined, dropped when only clutter is near."""
    cfg = DetectorConfig()
    cfg = dataclasses.replace(cfg, post=dataclasses.replace(cfg.post, score_threshold=0.4, radar_position_m=(0.0, 0.0)))
    head = torch.full((1, 12, cfg.grid.cells_x, cfg.grid.cells_y), -12.0)
    cell = (10, 16)
    head[0, 0, cell[0], cell[1]] = float(np.log(0.6 / 0.4))  # objectness 0.6
    head[0, 2, cell[0], cell[1]] = 12.0  # class buoy
    head[0, 4:12, cell[0], cell[1]] = torch.tensor([0.0, 0.0, -0.7, -0.7, 0.0, 1.0, 0.5, 0.0])
    cx, cy = (t.reshape(cfg.grid.cells_x, cfg.grid.cells_y)[cell].item() for t in cell_centres(cfg))
    strong, clutter = radar([[cx + 0.3, cy]]), radar([[cx + 0.3, cy]])
    strong[:, 4], clutter[:, 4] = 3.0, -15.0
    (refined,) = postprocess(head, cfg, radar_points=[strong])
    assert len(refined) == 1 and refined.score[0] == pytest.approx(0.6, abs=1e-3)
    (dropped,) = postprocess(head, cfg, radar_points=[clutter])
    assert len(dropped) == 0
    (camera_only,) = postprocess(head, cfg, radar_points=None)
    assert len(camera_only) == 1


def test_diagonal_line_of_sight():
    post = PostConfig(radar_refine_offset_m=1.0, radar_position_m=(0.0, 0.0))
    out = refine_centers_with_radar(boxes([[10.0, 10.0]], [1]), radar([[10.0, 10.0]]), post, CLASSES)
    np.testing.assert_allclose(out.centers[0, :2], [10.0 + np.sqrt(0.5), 10.0 + np.sqrt(0.5)], atol=1e-5)


def test_unknown_refined_class_is_a_config_error():
    cfg = DetectorConfig(post=PostConfig(radar_refine_classes=("kayak",)))
    with pytest.raises(ConfigError, match="radar_refine_classes"):
        validate(cfg)
