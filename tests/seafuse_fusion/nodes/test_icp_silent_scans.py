"""Silent LiDAR (issue 39) on the ICP node: a lockstep run of synthetic room scans and a pose prior
(one each per second of stamps) in which the scans stop for 30 s while the prior goes on.

The scan topic's age in /diagnostics takes the level OK -> WARN (past node.stale_warn_s = 2 s) ->
ERROR (past node.stale_error_s = 10 s); meanwhile the node coasts: /icp/odom goes on at the prior's
stamps, carried on the prior's motion, with a `coasting` fault and a covariance that grows. The
first scan back is registered from the coasted pose, and level, mode and covariance are back to
normal. The NeRF-cloud input, delivered once, stays ungraded however old it gets.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2
from tf2_msgs.msg import TFMessage

from seafuse_fusion.icp import se3
from seafuse_msgs.msg import Registration
from seafuse_ros.convert import make_header, matrix_to_pose, pose_to_matrix, time_to_ns
from tests.helpers import spin_until, start_process
from tests.node_harness import NodeHarness
from tests.seafuse_fusion.nodes.test_icp_node import _room_scan, _scan_msg

S = 1_000_000_000
OK, WARN, ERROR = 0, 1, 2
GAP = range(4, 34)
"""Seconds (stamps) at which no scan is sent; the prior is sent every second 1..35."""
SPEED = 0.3
"""Forward speed of the platform, m/s."""
ORIGIN = se3.exp(np.r_[40.0, -15.0, 0.0, 0.0, 0.0, 0.4])
"""The room (and the first pose) in the map: anchoring has to carry it."""


def _truth(second: int) -> np.ndarray:
    return ORIGIN @ se3.translation([SPEED * second, 0.0, 0.0])


def _prior_msg(second: int) -> Odometry:
    msg = Odometry(header=make_header(second * S, "map"), child_frame_id="base_link")
    msg.pose.pose = matrix_to_pose(_truth(second))
    return msg


@pytest.fixture
def icp(ros_node):
    node, executor = ros_node
    params = ["node.diagnostics_period_s:=0.2", "odometry.max_num_threads:=1"]
    proc = start_process(["icp_node", "--ros-args", *(a for p in params for a in ("-p", p))])
    try:
        harness = NodeHarness(
            node, executor, node_name="icp_aligner",
            inputs={"/lidar/points": PointCloud2, "/nav/odom": Odometry, "/icp/cloud_in": PointCloud2},
            outputs={"/icp/odom": Odometry, "/icp/registration": Registration, "/tf": TFMessage},
        )  # fmt: skip
        harness.wait_ready(60.0)
        yield harness
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert "Traceback" not in out, out


def _level(h) -> tuple[int, str]:
    h.next_level()  # one may have been on its way before the last input was handled
    return h.next_level()


def test_icp_coasts_on_the_prior_while_the_lidar_is_silent(icp):
    h = icp
    rng = np.random.default_rng(0)
    seen: dict[int, tuple[int, str, dict]] = {}
    for second in range(1, 36):
        assert h.send("/nav/odom", _prior_msg(second)).accepted
        if second == 2:  # one NeRF-cloud export, quiet by design afterwards (before a scan: its
            # registration time must not age the scans by the node clock)
            cloud = _room_scan(rng, 0.0, n=3000) @ ORIGIN[:3, :3].T + ORIGIN[:3, 3]
            assert h.send("/icp/cloud_in", _scan_msg(cloud, 2 * S - 1, with_t=False), timeout_s=60.0).accepted
        if second not in GAP:
            scan = _scan_msg(_room_scan(rng, SPEED * second), second * S, with_t=False)
            assert h.send("/lidar/points", scan).accepted
        if second in (3, 8, 20, 33, 34, 35):
            level, message = _level(h)
            seen[second] = (level, message, dict(h.diag))
    # Coasting starts once the scans are stale (> 2 s) and ends with the first scan back; the prior
    # at 34 s still finds them stale, so stamp 34 has a coasted pose, then the scan's (the one kept).
    assert spin_until(h.executor, lambda: len(h.received["/icp/odom"]) >= 34, 10.0)
    odom = {time_to_ns(m.header.stamp) // S: m for m in h.received["/icp/odom"]}
    assert sorted(odom) == [s for s in range(1, 36) if s not in (4, 5)], sorted(odom)
    assert len(h.received["/icp/odom"]) == 34
    assert len(h.received["/tf"]) == len(h.received["/icp/odom"])

    def error_m(second: int) -> float:
        return float(np.linalg.norm(pose_to_matrix(odom[second].pose.pose)[:3, 3] - _truth(second)[:3, 3]))

    def var_x(second: int) -> float:
        return odom[second].pose.covariance[0]

    # Before the gap: scan matching, level OK.
    assert seen[3][0] == OK and seen[3][2]["mode"] == "lidar", seen[3]
    assert error_m(3) < 0.05 and var_x(3) < 0.05
    # In the gap: coasting on the prior's motion, flagged, the covariance growing with the silence.
    assert seen[8][0] == WARN and "/lidar/points stale" in seen[8][1] and "coasting" in seen[8][1], seen[8]
    assert seen[20][0] == ERROR and "/lidar/points silent" in seen[20][1], seen[20]
    assert seen[33][0] == ERROR and float(seen[33][2]["in /lidar/points age_s"]) >= 30.0, seen[33]
    for second in (8, 20, 33):
        assert seen[second][2]["mode"] == "coasting", seen[second]
        assert "/icp/cloud_in" not in seen[second][1], seen[second]
    assert all(error_m(s) < 0.1 for s in range(6, 34)), [round(error_m(s), 3) for s in range(6, 34)]
    assert var_x(3) < var_x(6) < var_x(20) < var_x(33)
    assert var_x(33) == pytest.approx(var_x(3) + 0.05 * 30, rel=0.05)  # odometry.coast_position_rate
    # Back within the first scan: registered from the coasted pose, level and covariance normal,
    # though the cloud input has been silent for 32 s.
    for second in (34, 35):
        assert seen[second][0] == OK, seen[second]
        assert seen[second][2]["mode"] == "lidar" and seen[second][2]["coasted_poses"] == "29", seen[second]
        assert error_m(second) < 0.05 and var_x(second) < 0.05, (error_m(second), var_x(second))
    assert float(seen[35][2]["in /icp/cloud_in age_s"]) >= 30.0, seen[35]
