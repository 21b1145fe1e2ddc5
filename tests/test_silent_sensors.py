"""Silent sensors: a lockstep replay (each input acked before the next) in which one
input topic goes silent for 30 s of stamp time and comes back. The node's /diagnostics report the
topic's age, the level goes OK -> WARN (past node.stale_warn_s = 2 s) -> ERROR (past
node.stale_error_s = 10 s) and back to OK within 2 inputs of the return; meanwhile the detector
runs camera-only without waiting for the silent radar, and is back on radar + camera after it; the
matcher keeps its track through the gap (ICP coasting: tests/seafuse_fusion/nodes/test_icp_silent_scans.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from seafuse_ros.convert import ns_to_time
from tests.seafuse_fusion.nodes.test_detector_node import image_msg, radar_msg, untrained_detector
from tests.seafuse_fusion.nodes.test_matcher_node import TIDAL_BAG, _bag_pairs, _pck5, matcher_harness

S = 1_000_000_000
OK, WARN, ERROR = 0, 1, 2
GAP = range(4, 34)
"""Seconds (stamps, one input pair per second) at which the silent topic sends nothing."""
RADAR = [[20.0, 1.0, 0.5, 1.0, 5.0], [21.0, 1.5, 0.6, 1.0, 6.0]]


@pytest.fixture
def detector(tmp_path, ros_node):
    with untrained_detector(tmp_path, *ros_node, radar_wait_s=5.0) as harness:
        yield harness


@pytest.fixture
def matcher(ros_node):
    with matcher_harness(*ros_node) as harness:
        yield harness


def _level(h) -> tuple[int, str]:
    h.next_level()  # one may have been on its way before the last input was handled
    return h.next_level()


@pytest.mark.parametrize("silent", ["/radar/points", "/camera/image_raw"])
def test_detector_grades_a_silent_input_and_recovers(detector, silent):
    h = detector
    seen: dict[int, tuple[int, str, str]] = {}
    for second in range(1, 36):
        stamp = second * S
        if not (silent == "/camera/image_raw" and second in GAP):
            h.send("/camera/image_raw", image_msg(stamp))
        if not (silent == "/radar/points" and second in GAP):
            h.send("/radar/points", radar_msg(RADAR, stamp))
        if second in (3, 8, 20, 33, 34):
            level, message = _level(h)
            seen[second] = (level, message, h.diag.get(f"in {silent} age_s"))
        if silent == "/radar/points" and second in (3, 20, 35):
            boxes = h.output_at("/detector/boxes", stamp, timeout_s=2.0)  # radar_wait_s is 5 s
            assert boxes.camera_only == (second == 20), (second, boxes.camera_only)
    assert seen[3][0] == OK, seen  # both inputs flowing
    assert seen[8][0] == WARN and f"{silent} stale" in seen[8][1] and float(seen[8][2]) >= 5.0, seen
    assert seen[20][0] == ERROR and f"{silent} silent" in seen[20][1] and float(seen[20][2]) >= 17.0, seen
    assert seen[33][0] == ERROR and float(seen[33][2]) >= 30.0, seen
    assert seen[34][0] == OK and float(seen[34][2]) < 2.0, seen  # the first input after the gap


@pytest.mark.skipif(not TIDAL_BAG.exists(), reason="shipped tidal_flat bag not present")
@pytest.mark.parametrize("silent", ["/lidar/ambient", "/camera/image_raw"])
def test_matcher_keeps_its_track_through_a_silent_input(matcher, silent):
    """The matcher grades the silent input like any node, publishes nothing it cannot pair, and keeps its
    track: the first pair after the gap is tracked from the fit before it (a reset would search it)."""
    h = matcher
    (cam, amb, truth), *_ = _bag_pairs(1)
    size0, size1 = (cam.width, cam.height), (amb.width, amb.height)
    seen = {}
    for second in range(1, 36):
        stamp = second * S
        for topic, msg in (("/camera/image_raw", cam), ("/lidar/ambient", amb)):
            if not (topic == silent and second in GAP):
                msg.header.stamp = ns_to_time(stamp)
                h.send(topic, msg, timeout_s=120.0)
        if second in (3, 8, 20, 34):
            seen[second] = (*_level(h), h.diag.get(f"in {silent} age_s"))
    assert seen[3][0] == OK and seen[8][0] == WARN and seen[20][0] == ERROR, seen
    assert seen[34][0] == OK and float(seen[34][2]) < 2.0, seen  # the first input after the gap
    after = h.output_at("/matcher/homography", 34 * S, timeout_s=10.0)
    assert after.status == after.STATUS_OK and _pck5(np.array(after.h).reshape(3, 3), truth, size0, size1) >= 90.0
    h.output_at("/matcher/homography", 35 * S, timeout_s=10.0)
    assert [m.header.stamp.sec for m in h.received["/matcher/homography"]] == [1, 2, 3, 34, 35]
    assert h.counter("pairs_searched", "1") and h.counter("pairs_tracked", "4"), h.diag
