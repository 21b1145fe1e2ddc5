"""`seafuse bag import` of the real Ouster OS-1-128 recording (from the third-party data folder)."""

from __future__ import annotations

import numpy as np
import pytest

from seafuse_bags.bag_info import bag_summary
from seafuse_bags.bagio import BagReader
from seafuse_bags.ros.messages import deserialize
from seafuse_bags.ros.ouster_import import import_osf
from seafuse_ros.convert import image_to_array, pointcloud2_to_array
from tests.helpers import data_path, requires_data

OSF = data_path("ouster_os1_128/OS-1-128_v2.3.0_1024x10_lb_n3.osf")
pytestmark = requires_data("ouster_os1_128/OS-1-128_v2.3.0_1024x10_lb_n3.osf")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("ouster") / "bag"
    result = import_osf(OSF, out, compression=True)
    with BagReader(out) as reader:
        msgs = [(m.topic, deserialize(m.data, m.msgtype)) for m in reader.messages()]
    return out, result, msgs


def test_three_clouds_of_plausible_size(imported):
    _, result, msgs = imported
    clouds = [pointcloud2_to_array(m) for t, m in msgs if t == "/lidar/points"]
    assert result.scans == 3 and len(clouds) == 3
    for cloud in clouds:
        # 128 x 1024 = 131k beams; a street scene returns most of them.
        assert 80_000 < cloud.size <= 128 * 1024
        assert cloud.dtype.names == ("x", "y", "z", "intensity", "ring", "t")
        assert cloud["ring"].dtype == np.uint16 and cloud["ring"].max() == 127
        assert cloud["t"].min() == 0.0 and 0.09 < cloud["t"].max() < 0.1  # 10 Hz scan
        ranges = np.linalg.norm(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1), axis=1)
        assert np.isfinite(ranges).all() and 0.1 < np.median(ranges) < 100


def test_ambient_and_reflectivity_images(imported):
    _, _, msgs = imported
    for topic in ("/lidar/ambient", "/lidar/reflectivity"):
        images = [m for t, m in msgs if t == topic]
        assert len(images) == 3
        for msg in images:
            assert msg.encoding == "mono16" and msg.header.frame_id == "lidar"
            img = image_to_array(msg)
            assert img.shape == (128, 1024) and img.std() > 1.0


def test_stamps_come_from_the_scans(imported):
    out, result, msgs = imported
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for t, m in msgs if t == "/lidar/points"]
    assert stamps == result.stamps_ns
    assert np.diff(stamps) == pytest.approx([1e8, 1e8], rel=0.01)  # 10 Hz
    summary = bag_summary(out)
    assert summary["topics"]["/lidar/points"]["rate_hz"] == pytest.approx(10.0, rel=0.01)


def test_cli_import_one_scan(tmp_path):
    import subprocess

    out = tmp_path / "one"
    res = subprocess.run(
        ["seafuse", "bag", "import", str(OSF), "-o", str(out), "--max-scans", "1", "--no-reflectivity"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "imported 1 scans" in res.stdout
    with BagReader(out) as reader:
        assert reader.topics == {
            "/lidar/points": "sensor_msgs/msg/PointCloud2",
            "/lidar/ambient": "sensor_msgs/msg/Image",
        }
        assert reader.message_count == 2
