"""Radar-localisation oracle: hand-made frames with known returns, and one real rendered frame."""

from types import SimpleNamespace

import numpy as np
import pytest

from seafuse_bags.sim.frame import Box
from seafuse_fusion.detector.ceiling import SHIFT_NAMES, SHIFTS_M, frame_outcomes, run, summarize
from seafuse_fusion.detector.config import DetectorConfig

CFG = DetectorConfig()


def box(object_id: int, class_id: int, xy, size=(1.0, 1.0, 1.6), yaw=0.0) -> Box:
    label = ("boat", "buoy", "debris")[class_id]
    return Box(label, class_id, np.array([*xy, 0.5]), np.array(size), yaw, np.zeros(3), object_id)


def frame(points_xy, ids, boxes, radar_x=1.0):
    pts = np.zeros(len(points_xy), [(n, "f4") for n in ("x", "y", "z", "doppler", "rcs")])
    if len(points_xy):
        pts["x"], pts["y"] = np.asarray(points_xy, np.float32).T
    ext = np.eye(4)
    ext[0, 3] = radar_x  # returns are in the radar frame, boxes in base_link
    return SimpleNamespace(radar_points=pts, radar_object_id=np.asarray(ids, np.int32), boxes=boxes,
                           extrinsics={"radar": ext})  # fmt: skip


def test_oracle_boxes_from_the_objects_own_returns():
    boxes = [box(7, 1, (20.0, 0.0)), box(8, 2, (10.0, 2.0), size=(0.6, 0.4, 0.2)), box(9, 0, (-5.0, 0.0)),
             box(10, 1, (30.0, 30.0))]  # fmt: skip
    # Buoy 7: one return 0.4 m short of its centre on the sight line; clutter (-3) beside it is not its own.
    f = frame([(19.0 - 0.4, 0.0), (19.0, 0.3)], [7, -3], boxes)
    out = frame_outcomes(f, CFG)
    assert [o.class_id for o in out] == [1, 2]  # behind the boat, and outside the camera FOV: not evaluated
    buoy, debris = out
    assert buoy.returns == 1 and debris.returns == 0 and debris.iou == [0.0] * len(SHIFT_NAMES)
    assert buoy.range_m == pytest.approx(20.0)
    k = SHIFTS_M.index(0.4)
    assert buoy.iou[k] == pytest.approx(1.0, abs=1e-6)
    assert buoy.iou[0] == pytest.approx(0.6 / 1.4, abs=1e-6)  # 0.4 m short: overlap 0.6 of 1.4 along x


def test_summary_takes_the_best_shift_per_class():
    f = frame([(19.0 - 0.4, 0.0)], [7], [box(7, 1, (20.0, 0.0)), box(8, 1, (40.0, 0.0))])
    table = summarize(frame_outcomes(f, CFG))
    buoy = table["buoy"]
    assert buoy["objects"] == 2 and buoy["with_returns_pct"] == 50.0
    # Shifts 0.2, 0.4 and 0.6 m all reach IoU >= 0.5 on a 0.4 m offset (|0.4 - s| <= 1/3): ties take the smallest.
    assert buoy["best_shift"] == "0.2 m" and buoy["recall50_pct"] == 50.0
    assert buoy["recall50_pct_per_range"] == {"0-25 m": 100.0, "25-45 m": 0.0}
    assert table["mean_recall50_pct"] == 50.0 and "boat" not in table


def test_one_rendered_scene():
    report = run("val", 1, 2)
    classes = report["classes"]
    assert report["objects"] and len(classes) >= 2 and "mean_recall50_pct" in classes
    for name, row in classes.items():
        if name != "mean_recall50_pct":
            assert 0 <= row["recall50_pct"] <= row["with_returns_pct"] <= 100
