"""mAP_BEV@0.5 / mIoU_BEV on hand-made predictions."""

import numpy as np
import pytest

from seafuse_fusion.detector.config import GridConfig
from seafuse_fusion.detector.metrics import BevEvaluator, average_precision
from seafuse_fusion.detector.types import Boxes

CLASSES = ("boat", "buoy")


def boxes(rows, score=None):
    a = np.asarray(rows, np.float32).reshape(-1, 6)  # x, y, l, w, yaw, class
    n = len(a)
    return Boxes(np.c_[a[:, :2], np.zeros(n)], np.c_[a[:, 2:4], np.ones(n)], a[:, 4], a[:, 5].astype(int),
                 np.ones(n, np.float32) if score is None else np.asarray(score, np.float32), np.zeros((n, 3)))  # fmt: skip


def test_average_precision():
    assert average_precision(np.array([0.9, 0.8]), np.array([True, True]), 2) == pytest.approx(1.0)
    assert average_precision(np.array([0.9, 0.8]), np.array([False, True]), 2) == pytest.approx(0.25)
    assert average_precision(np.zeros(0), np.zeros(0, bool), 3) == 0.0


def test_perfect_and_shifted_predictions():
    gt = boxes([[20, 0, 8, 3, 0.3, 0], [15, 2, 1, 1, 0, 1]])
    ev = BevEvaluator(CLASSES, GridConfig())
    ev.add(gt, gt)
    res = ev.result()
    assert res["map_bev50"] == pytest.approx(100.0)
    assert res["miou_bev"] == pytest.approx(100.0)
    ev = BevEvaluator(CLASSES, GridConfig())
    ev.add(boxes([[20, 0, 8, 3, 0.3, 0], [15, 3, 1, 1, 0, 1]]), gt)  # buoy 1 m off: IoU 0
    res = ev.result()
    assert res["ap_per_class"]["boat"] == pytest.approx(100.0)
    assert res["ap_per_class"]["buoy"] == pytest.approx(0.0)
    assert res["map_bev50"] == pytest.approx(50.0)


def test_wrong_class_and_outside_area_ignored():
    gt = boxes([[20, 0, 8, 3, 0, 0], [20, -60, 8, 3, 0, 0]])  # second: outside the grid / FOV
    ev = BevEvaluator(CLASSES, GridConfig())
    ev.add(boxes([[20, 0, 8, 3, 0, 1]]), gt)
    res = ev.result()
    assert res["gt_per_class"]["boat"] == 1
    assert res["ap_per_class"]["boat"] == 0.0


def test_3d_iou_needs_the_heights_to_overlap():
    from seafuse_fusion.detector.geometry import iou_matrix_3d

    box = np.array([[20.0, 0.0, 4.0, 2.0, 0.3]])
    same = iou_matrix_3d(box, box, [[0.7, 1.5]], [[0.7, 1.5]])
    half = iou_matrix_3d(box, box, [[0.7, 1.5]], [[1.45, 1.5]])  # shifted up by half its height
    apart = iou_matrix_3d(box, box, [[0.7, 1.5]], [[3.0, 1.5]])
    assert same[0, 0] == pytest.approx(1.0) and half[0, 0] == pytest.approx(1 / 3) and apart[0, 0] == 0.0


def test_a_detection_on_an_ignored_box_is_no_false_positive():
    gt = boxes([[20, 0, 4, 2, 0, 0]])
    ignored = boxes([[40, 5, 9, 2.5, 0, 0]])
    ignored.class_id[:] = -1
    pred = boxes([[40, 5, 9, 2.5, 0, 0], [20, 0, 4, 2, 0, 0], [30, -3, 4, 2, 0, 0]], score=[0.9, 0.8, 0.7])
    ev = BevEvaluator(CLASSES, GridConfig())
    ev.add(pred, gt, ignored)
    assert ev.result()["ap_per_class"]["boat"] == pytest.approx(100.0)  # the miss at 30 m ranks last
    ev = BevEvaluator(CLASSES, GridConfig())
    ev.add(pred, gt)  # without the ignored region the top box is a false positive
    assert ev.result()["ap_per_class"]["boat"] == pytest.approx(50.0)
