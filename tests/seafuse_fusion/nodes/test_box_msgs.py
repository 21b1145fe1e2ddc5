"""Detector boxes <-> BevBoxArray and vision_msgs/Detection3DArray, both ways."""

from __future__ import annotations

import numpy as np
import pytest

from seafuse_fusion.detector.types import Boxes
from seafuse_fusion.nodes.box_msgs import (
    boxes_to_detections,
    boxes_to_msg,
    detections_to_boxes,
    markers_msg,
    msg_to_boxes,
)

LABELS = ("car", "truck")


def some_boxes() -> Boxes:
    return Boxes(
        centers=np.array([[12.0, -3.5, 0.7], [40.2, 8.1, 1.1], [25.0, 0.0, 0.5]], np.float32),
        sizes=np.array([[4.4, 1.8, 1.5], [9.0, 2.5, 3.0], [4.0, 1.7, 1.4]], np.float32),
        yaw=np.array([0.3, -2.9, 3.1], np.float32),
        class_id=np.array([0, 1, 0]),
        score=np.array([0.9, 0.55, 0.31], np.float32),
        velocity=np.zeros((3, 3), np.float32),
    )


def test_detection3d_array_round_trip():
    boxes = some_boxes()
    msg = boxes_to_detections(boxes, LABELS, stamp_ns=1_500_000_000, frame_id="base_link")
    assert msg.header.frame_id == "base_link" and msg.header.stamp.sec == 1 and msg.header.stamp.nanosec == 500_000_000
    assert [d.results[0].hypothesis.class_id for d in msg.detections] == ["car", "truck", "car"]
    first = msg.detections[0]
    assert first.bbox.size.x == pytest.approx(4.4) and first.results[0].hypothesis.score == pytest.approx(0.9)
    q = first.bbox.center.orientation
    assert q.z == pytest.approx(np.sin(0.15), abs=1e-6) and q.w == pytest.approx(np.cos(0.15), abs=1e-6)
    assert first.results[0].pose.pose == first.bbox.center and first.header == msg.header
    back = detections_to_boxes(msg, LABELS)
    np.testing.assert_allclose(back.centers, boxes.centers, atol=1e-5)
    np.testing.assert_allclose(back.sizes, boxes.sizes, atol=1e-5)
    np.testing.assert_allclose(np.cos(back.yaw - boxes.yaw), 1.0, atol=1e-6)
    np.testing.assert_array_equal(back.class_id, boxes.class_id)
    np.testing.assert_allclose(back.score, boxes.score, atol=1e-6)
    assert len(detections_to_boxes(msg, ("car",))) == 2  # a label outside the list is dropped


def test_bev_box_array_round_trip_and_markers():
    boxes = some_boxes()
    msg = boxes_to_msg(boxes, LABELS, stamp_ns=7, frame_id="base_link", camera_only=False)
    assert [b.label for b in msg.boxes] == ["car", "truck", "car"]
    back = msg_to_boxes(msg)
    np.testing.assert_allclose(back.centers, boxes.centers, atol=1e-6)
    np.testing.assert_allclose(np.cos(back.yaw - boxes.yaw), 1.0, atol=1e-6)
    markers = markers_msg(msg)
    assert len(markers.markers) == 1 + 2 * len(boxes) and markers.markers[2].text == "car 0.90"
