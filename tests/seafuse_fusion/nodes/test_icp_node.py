"""icp_node as a separate process over real DDS: bad input rejected and counted in /diagnostics,
odometry published for good scans (lockstep via /seafuse/ack), a cloud registered to the map,
and a lockstep replay of the shipped harbor bag compared with /gt/odom."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
import yaml
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2, PointField
from tf2_msgs.msg import TFMessage

from seafuse_msgs.msg import Registration
from seafuse_ros.convert import (
    array_to_pointcloud2,
    make_header,
    pose_to_matrix,
    time_to_ns,
    transform_to_matrix,
    xyz_to_cloud_array,
)
from tests.helpers import ROOT, spin_until, start_process
from tests.node_harness import NodeHarness, play_lockstep

HARBOR = ROOT / "bags" / "data" / "harbor"
TIDAL_FLAT = ROOT / "bags" / "data" / "tidal_flat"


def _room_scan(rng, x: float, n: int = 6000) -> np.ndarray:
    """Points on the inside of a 40 x 24 x 8 m box with pillars, seen from (x, 0, 0)."""
    lo, hi = np.array([-20.0, -12.0, -2.0]), np.array([20.0, 12.0, 6.0])
    pts = rng.uniform(lo, hi, size=(n, 3))
    face = rng.integers(0, 6, n)
    for axis in range(3):
        pts[face == 2 * axis, axis] = lo[axis]
        pts[face == 2 * axis + 1, axis] = hi[axis]
    pillars = np.column_stack(
        [rng.choice([-8.0, 0.5, 9.0], 900), rng.choice([-5.0, 6.0], 900), rng.uniform(-2, 6, 900)]
    )
    pillars[:, :2] += rng.normal(scale=0.3, size=(900, 2))
    return np.vstack([pts, pillars]) - np.array([x, 0.0, 0.0])


def _scan_msg(xyz: np.ndarray, stamp_ns: int, *, with_t: bool = True) -> PointCloud2:
    extra = {"t": np.linspace(0.0, 0.1, len(xyz), dtype=np.float32)} if with_t else {}
    return array_to_pointcloud2(xyz_to_cloud_array(xyz, **extra), header=make_header(stamp_ns, "lidar"))


def icp_harness(node, executor) -> NodeHarness:
    """The test side of a running icp_node: its scan and cloud inputs, odometry and registrations."""
    harness = NodeHarness(
        node, executor, node_name="icp_aligner",
        inputs={"/lidar/points": PointCloud2, "/icp/cloud_in": PointCloud2},
        outputs={"/icp/odom": Odometry, "/icp/registration": Registration, "/tf": TFMessage},
    )  # fmt: skip
    harness.wait_ready(60.0)
    return harness


@pytest.fixture
def icp_process():
    procs = []

    def start(*params: str):
        args = ["icp_node", "--ros-args", "-p", "node.diagnostics_period_s:=0.2"]
        for p in params:
            args += ["-p", p]
        procs.append(start_process(args))
        return procs[-1]

    yield start
    for proc in procs:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert "Traceback" not in out, out


def test_bad_input_rejected_and_odometry_published(ros_node, icp_process):
    node, executor = ros_node
    icp_process("prior_type:=none")
    h = icp_harness(node, executor)
    empty = _scan_msg(np.zeros((0, 3)), 1_000_000_000)
    nan = _scan_msg(np.full((100, 3), np.nan), 1_100_000_000)
    no_z = PointCloud2(header=make_header(1_200_000_000, "lidar"), height=1, width=2, point_step=8, row_step=16)
    no_z.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xy")]
    no_z.data = np.zeros(4, np.float32).tobytes()
    for msg in (empty, nan, no_z):
        assert h.send("/lidar/points", msg).accepted is False
    rng = np.random.default_rng(0)
    for k in range(6):
        # No t field: the synthetic scans have no motion distortion to undo.
        scan = _scan_msg(_room_scan(rng, 0.4 * k), 2_000_000_000 + k * 100_000_000, with_t=False)
        assert h.send("/lidar/points", scan).accepted
    cloud = _scan_msg(_room_scan(rng, 0.0, n=3000) + np.array([0.3, -0.2, 0.0]), 2_700_000_000, with_t=False)
    assert h.send("/icp/cloud_in", cloud, timeout_s=60.0).accepted
    assert spin_until(
        executor, lambda: len(h.received["/icp/odom"]) >= 6 and len(h.received["/icp/registration"]) >= 7, 10.0
    )
    x = [m.pose.pose.position.x for m in h.received["/icp/odom"]]
    assert x[-1] == pytest.approx(2.0, abs=0.15), x  # moved 5 x 0.4 m along x
    assert (
        h.received["/icp/odom"][-1].header.frame_id == "map"
        and h.received["/icp/odom"][-1].child_frame_id == "base_link"
    )
    # REP-105 on /tf: map -> odom -> base_link, whose product is the published odometry.
    assert spin_until(executor, lambda: len(h.received["/tf"]) >= 6, 10.0)
    tf = {(t.header.frame_id, t.child_frame_id): t for t in h.received["/tf"][-1].transforms}
    assert set(tf) == {("map", "odom"), ("odom", "base_link")}
    assert tf[("odom", "base_link")].header.stamp == h.received["/icp/odom"][-1].header.stamp
    chained = transform_to_matrix(tf[("map", "odom")].transform) @ transform_to_matrix(
        tf[("odom", "base_link")].transform
    )
    np.testing.assert_allclose(chained, pose_to_matrix(h.received["/icp/odom"][-1].pose.pose), atol=1e-6)
    first = {(t.header.frame_id, t.child_frame_id): t for t in h.received["/tf"][0].transforms}
    np.testing.assert_allclose(transform_to_matrix(first[("odom", "base_link")].transform), np.eye(4), atol=1e-9)
    reg = h.received["/icp/registration"][-1]
    transform = np.array(reg.transform).reshape(4, 4)
    # The cloud was offset by (+0.3, -0.2) in the map: the registration undoes it.
    assert np.allclose(transform[:2, 3], [-0.3, 0.2], atol=0.1), transform
    assert reg.fitness > 0.8 and reg.converged
    keys = lambda: h.diag.get("in /lidar/points accepted") == "6"  # noqa: E731
    assert spin_until(executor, keys, 10.0), h.diag
    assert h.diag["in /lidar/points rejected.empty_cloud"] == "1"
    assert h.diag["in /lidar/points rejected.missing_fields"] == "1"
    assert h.diag["in /lidar/points rejected.nan_points"] == "1"
    assert int(h.diag["out /icp/odom published"]) == 6
    # A looped replay: stamps jump back by > 1 s -> the map is reset and odometry restarts.
    assert h.send("/lidar/points", _scan_msg(_room_scan(rng, 1.2), 500_000_000, with_t=False)).accepted
    assert spin_until(executor, lambda: h.diag.get("resets") == "1", 10.0), h.diag
    assert h.received["/icp/odom"][-1].pose.pose.position.x == pytest.approx(0.0, abs=1e-6)  # new map, new origin


def _base_to_lidar(bag: Path) -> list[float]:
    info = yaml.safe_load((bag / "sensors.yaml").read_text())
    return [float(v) for row in info["frames"]["lidar"]["base_link_to_sensor"] for v in row]


def _replay_errors(bag: Path, ros_node, icp_process, *params: str) -> tuple[np.ndarray, float, dict]:
    """Play bag's /lidar/points and /nav/odom through a fresh icp_node in lockstep; position errors
    of /icp/odom against /gt/odom at every scan stamp, the true path length, the node's diagnostics."""
    from seafuse_bags.bagio import BagReader
    from seafuse_bags.ros.messages import deserialize

    node, executor = ros_node
    icp_process(*params)
    h = icp_harness(node, executor)
    stats = play_lockstep(h, bag, topics=["/lidar/points", "/nav/odom"])
    assert stats.acks_missing == 0, stats
    gt = {}
    with BagReader(bag) as reader:
        for m in reader.messages(["/gt/odom", "/lidar/points"]):
            msg = deserialize(m.data, m.msgtype)
            if m.topic == "/gt/odom":
                gt[time_to_ns(msg.header.stamp)] = pose_to_matrix(msg.pose.pose)
            else:
                gt.setdefault("scans", []).append(time_to_ns(msg.header.stamp))
    scans = gt.pop("scans")
    assert spin_until(executor, lambda: len(h.received["/icp/odom"]) >= len(scans), 10.0), (
        len(h.received["/icp/odom"]),
        len(scans),
    )
    est = {time_to_ns(m.header.stamp): pose_to_matrix(m.pose.pose) for m in h.received["/icp/odom"]}
    stamps = sorted(set(gt) & set(est))
    assert stamps == sorted(scans)
    err = np.array([np.linalg.norm(est[s][:3, 3] - gt[s][:3, 3]) for s in stamps])
    travelled = np.linalg.norm(np.diff([gt[s][:3, 3] for s in stamps], axis=0), axis=1).sum()
    done = lambda: h.diag.get("in /lidar/points accepted") == str(len(scans))  # noqa: E731
    assert spin_until(executor, done, 10.0), h.diag
    return err, float(travelled), h.diag


def test_replay_harbor_bag_against_ground_truth(ros_node, icp_process):
    if not (HARBOR / "metadata.yaml").is_file():
        pytest.skip("shipped harbor bag missing")
    extrinsic = ",".join(repr(v) for v in _base_to_lidar(HARBOR))  # doubles only: "1.0", not "1"
    err, travelled, _ = _replay_errors(HARBOR, ros_node, icp_process, f"base_to_lidar:=[{extrinsic}]")
    assert len(err) == 40 and travelled > 5.0
    # The 16-ring harbor scans are degenerate: the GNSS prior carries the unconstrained axes
    # (prior RMSE 0.53 m), ICP the rest; without that fusion the error grows to ~12 m RMSE.
    assert err.max() < 2.0 and np.sqrt(np.mean(err**2)) < 1.0, (err, travelled)


def test_replay_tidal_flat_fuses_prior_through_the_rig_extrinsic(ros_node, icp_process):
    """The tidal_flat lidar is pitched ~88 deg: the prior (base_link) only helps in the lidar frame
    through the extrinsic, read here from the bag's sensors.yaml. With identity (the default, as
    the demo suite ran it) the fused odometry diverges: ATE 45 m; the core bench gets 1.0 m."""
    if not (TIDAL_FLAT / "metadata.yaml").is_file():
        pytest.skip("shipped tidal_flat bag missing")
    err, travelled, diag = _replay_errors(
        TIDAL_FLAT, ros_node, icp_process, f"sensors_file:={TIDAL_FLAT / 'sensors.yaml'}", "odometry.max_num_threads:=1"
    )
    assert len(err) == 30 and travelled > 5.0
    assert err.max() < 3.0 and np.sqrt(np.mean(err**2)) < 1.5, (err, travelled)
    # Prior and scans agree where the scans constrain the pose (identity extrinsic: ~39 m).
    assert float(diag["prior_disagreement_m"]) < 2.0, diag
