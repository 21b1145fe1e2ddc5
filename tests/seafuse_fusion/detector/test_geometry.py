"""Rotated IoU against known overlaps, rotated NMS, box rasterisation."""

import numpy as np
import pytest

from seafuse_fusion.detector.geometry import corners, fuse_boxes, iou_matrix, rasterize_boxes, rotated_nms


def test_corners_of_rotated_box():
    c = corners(np.array([[1.0, 2.0, 4.0, 2.0, np.pi / 2]]))[0]
    np.testing.assert_allclose(c[0], [0.0, 4.0], atol=1e-12)  # (+l/2, +w/2) rotated by 90 deg
    np.testing.assert_allclose(c.mean(0), [1.0, 2.0])


@pytest.mark.parametrize(
    ("b", "expected"),
    [
        ([0, 0, 2, 2, 0], 1.0),
        ([1, 0, 2, 2, 0], 1 / 3),  # half overlap: 2 / (4 + 4 - 2)
        ([0, 0, 2, 2, np.pi / 4], (8 * (np.sqrt(2) - 1)) / (8 - 8 * (np.sqrt(2) - 1))),  # octagon
        ([0, 0, 2, 2, np.pi / 2], 1.0),
        ([0, 0, 1, 1, 0.3], 0.25),  # contained
        ([3, 0, 2, 2, 0], 0.0),
        ([0, 0, 2, 2, np.pi], 1.0),  # yaw + pi is the same box
        ([1, 1, 2, 2, 0], 1 / 7),  # quarter overlap: 1 / (4 + 4 - 1)
    ],
)
def test_known_overlaps(b, expected):
    assert iou_matrix(np.array([[0, 0, 2, 2, 0]]), np.array([b]))[0, 0] == pytest.approx(expected, abs=1e-9)


def test_long_thin_cross():
    # 4 x 1 boxes crossing at right angles: intersection 1, union 7.
    iou = iou_matrix(np.array([[0, 0, 4, 1, 0]]), np.array([[0, 0, 4, 1, np.pi / 2]]))
    assert iou[0, 0] == pytest.approx(1 / 7)


def test_nms_keeps_best_of_overlapping_and_all_disjoint():
    boxes = np.array([[0, 0, 2, 2, 0], [0.1, 0, 2, 2, 0.05], [5, 5, 1, 1, 0], [0, 0, 2, 2, np.pi / 2]])
    keep = rotated_nms(boxes, np.array([0.5, 0.9, 0.4, 0.3]), 0.3)
    assert keep.tolist() == [1, 2]


def test_rasterize_boxes_marks_cells():
    m = rasterize_boxes(np.array([[3.0, 0.0, 2.0, 2.0, 0.0]]), np.array([1]), x_max=8, y_half=4, rows=8, cols=8)
    # rows: x = 7.5 .. 0.5, box spans x 2..4 -> rows 4, 5; cols: y = 3.5 .. -3.5, y -1..1 -> cols 3, 4
    assert set(zip(*np.nonzero(m))) == {(4, 3), (4, 4), (5, 3), (5, 4)}
    assert m.max() == 2


def test_fuse_boxes_averages_overlapping_boxes_by_score():
    boxes = np.array(
        [
            [10.0, 0.0, 8.0, 3.0, 1.5],  # kept
            [11.0, 0.0, 8.0, 3.0, -1.5],  # same orientation (yaw + pi), overlaps: fused
            [30.0, 0.0, 8.0, 3.0, 0.0],  # far away: not fused
        ]
    )
    scores = np.array([0.6, 0.2, 0.5])
    fused = fuse_boxes(boxes, scores, np.array([0, 2]), 0.3)
    assert fused.shape == (2, 5)
    assert fused[0, 0] == pytest.approx(10.25)  # (0.6 * 10 + 0.2 * 11) / 0.8
    # Circular mean of the doubled angles: near +-pi/2, not the arithmetic mean 0.75.
    assert abs(abs(fused[0, 4]) - np.pi / 2) < 0.1
    np.testing.assert_allclose(fused[1], boxes[2])
