"""Bags written by other tools (rosbags alone, other robots' topic names, MCAP and sqlite3 storage):
`seafuse bag info` reads them and `seafuse bag play --remap` feeds a running node with them."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import PointCloud2

from seafuse_bags.bag_info import bag_summary
from seafuse_bags.bagio import BagError
from seafuse_bags.cli_bag import remap_rule
from seafuse_bags.ros.player import BagPlayer
from tests.helpers import PYTHON, spin_until, start_process
from tests.node_harness import NodeHarness
from tests.seafuse_fusion.nodes.test_icp_node import _room_scan

STORE = get_typestore(Stores.ROS2_JAZZY)
SCANS = 6


def cloud(xyz: np.ndarray, stamp_ns: int):
    """A sensor_msgs/PointCloud2 (x, y, z float32) built from the rosbags types alone."""
    t = STORE.types
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="os_sensor"
    )
    fields = [t["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    data = np.ascontiguousarray(xyz, np.float32).view(np.uint8).reshape(-1)
    return t["sensor_msgs/msg/PointCloud2"](header=header, height=1, width=len(xyz), fields=fields, is_bigendian=False,
                                           point_step=12, row_step=12 * len(xyz), data=data, is_dense=True)  # fmt: skip


def write_foreign_bag(path, storage: StoragePlugin) -> None:
    """An Ouster-named bag: /ouster/points moving 0.4 m per scan along x, and a topic nobody reads."""
    rng = np.random.default_rng(0)
    with Writer(path, version=9, storage_plugin=storage) as writer:
        points = writer.add_connection("/ouster/points", "sensor_msgs/msg/PointCloud2", typestore=STORE)
        other = writer.add_connection("/ouster/temperature", "std_msgs/msg/Float32", typestore=STORE)
        for k in range(SCANS):
            stamp = 5_000_000_000 + k * 100_000_000
            msg = cloud(_room_scan(rng, 0.4 * k), stamp)
            writer.write(points, stamp, STORE.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))
            temp = STORE.types["std_msgs/msg/Float32"](data=21.5)
            writer.write(other, stamp, STORE.serialize_cdr(temp, "std_msgs/msg/Float32"))


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_info_reads_a_foreign_bag(tmp_path, storage):
    write_foreign_bag(tmp_path / "bag", storage)
    summary = bag_summary(tmp_path / "bag")
    assert summary["topics"]["/ouster/points"]["count"] == SCANS
    assert summary["topics"]["/ouster/points"]["type"] == "sensor_msgs/msg/PointCloud2"


def test_a_foreign_sqlite3_bag_played_remapped_into_the_icp_node(tmp_path, ros_node):
    write_foreign_bag(tmp_path / "bag", StoragePlugin.SQLITE3)
    node, executor = ros_node
    proc = start_process(["icp_node", "--ros-args", "-p", "prior_type:=none", "-p", "node.diagnostics_period_s:=0.2",
                          "-p", "node.expected_frames:=[/lidar/points=os_sensor]"])  # fmt: skip
    try:
        h = NodeHarness(node, executor, node_name="icp_aligner", inputs={"/lidar/points": PointCloud2},
                        outputs={"/icp/odom": Odometry})  # fmt: skip
        h.wait_ready(60.0)
        player = BagPlayer(tmp_path / "bag", lockstep=True, lockstep_nodes=("/icp_aligner",),
                           remap={"/ouster/points": "/lidar/points"}, exclude=["/ouster/temperature"],
                           context=node.context)  # fmt: skip
        stats = player.run()
        assert stats.acks_missing == 0 and stats.per_topic == {"/ouster/points": SCANS}, stats
        assert spin_until(executor, lambda: len(h.received["/icp/odom"]) >= SCANS, 20.0)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    x = [m.pose.pose.position.x for m in h.received["/icp/odom"]]
    assert x[-1] == pytest.approx(0.4 * (SCANS - 1), abs=0.15), x


def test_bad_remaps_and_bags_are_refused_before_anything_is_played(tmp_path):
    write_foreign_bag(tmp_path / "bag", StoragePlugin.MCAP)
    with pytest.raises(BagError, match="does not play: /velodyne_points"):
        BagPlayer(tmp_path / "bag", remap={"/velodyne_points": "/lidar/points"})
    with pytest.raises(BagError, match="two bag topics on /lidar/points"):
        BagPlayer(tmp_path / "bag", remap={"/ouster/points": "/lidar/points", "/ouster/temperature": "/lidar/points"})
    with pytest.raises(BagError, match="absolute topic names"):
        BagPlayer(tmp_path / "bag", remap={"/ouster/points": "lidar/points"})
    assert remap_rule("/a:=/b") == ("/a", "/b")
    (tmp_path / "bag" / "metadata.yaml").unlink()
    res = subprocess.run([PYTHON, "-m", "seafuse_ros.cli", "bag", "play", str(tmp_path / "bag"), "--remap",
                          "/ouster/points:=/lidar/points"], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2 and "metadata.yaml" in res.stderr and "sent" not in res.stdout, res


def test_a_type_this_installation_cannot_read_is_named(tmp_path):
    from rosbags.typesys import get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("float32 range\nuint8 quality\n", "acme_msgs/msg/Sonar"))
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection("/acme/sonar", "acme_msgs/msg/Sonar", typestore=store)
        sonar = store.types["acme_msgs/msg/Sonar"](range=3.5, quality=7)
        writer.write(conn, 1_000, store.serialize_cdr(sonar, "acme_msgs/msg/Sonar"))
    assert bag_summary(tmp_path / "bag")["topics"]["/acme/sonar"]["type"] == "acme_msgs/msg/Sonar"
    with pytest.raises(BagError, match=r"not installed here: acme_msgs/msg/Sonar \(topics /acme/sonar\)"):
        BagPlayer(tmp_path / "bag")
