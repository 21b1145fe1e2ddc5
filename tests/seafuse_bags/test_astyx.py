"""The Astyx HiRes2019 reader and `seafuse bag import astyx`: on a folder written from scratch, and on
the real frames where the data set is present."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from seafuse_bags.astyx import AstyxError, frame_numbers, parse_frames, read_frame
from seafuse_bags.bagio import BagError, BagReader
from seafuse_bags.cli_bag import import_format
from seafuse_bags.ros.astyx_import import import_astyx
from seafuse_bags.ros.messages import deserialize
from seafuse_ros.convert import pointcloud2_to_array
from tests.helpers import real_data
from tests.seafuse_bags.astyx_fixture import write_astyx_folder


@pytest.fixture
def folder(tmp_path):
    return write_astyx_folder(tmp_path / "astyx", frames=3)


def test_parse_frames_ranges_and_errors():
    assert parse_frames("240-242,250") == [240, 241, 242, 250]
    assert parse_frames("7") == [7]
    for bad in ("5-3", "a-b", "1-", "-4"):
        with pytest.raises(ValueError):
            parse_frames(bad)


def test_read_frame_gives_the_published_quantities(folder):
    assert frame_numbers(folder) == [0, 1, 2]
    frame = read_frame(folder, 1)
    assert frame.rgb.shape == (618, 2048, 3) and frame.rgb.dtype == np.uint8
    assert frame.radar.shape == (90, 5) and frame.radar.dtype == np.float32
    assert frame.classnames == ["Car", "Car", "Truck"]
    np.testing.assert_allclose(frame.boxes[:2, 0], [15.5, 30.5])
    np.testing.assert_allclose(frame.boxes[:2, 6], [0.0, 1.5708], atol=1e-4)  # yaw from the (w, x, y, z) quaternion
    np.testing.assert_array_equal(frame.occlusion, [0, 1, 0])
    assert frame.camera_k[0, 0] == pytest.approx(1817.98) and frame.ext_camera[0, 2] == pytest.approx(0.9991)


def test_read_frame_at_the_network_scale_scales_the_intrinsics(folder):
    full = read_frame(folder, 1)
    small = read_frame(folder, 1, image_min_size=(512, 152))
    assert small.rgb.shape == (155, 512, 3)  # 1/4 scale: ceil(618 / 4) rows still cover 152
    np.testing.assert_allclose(small.camera_k[:2], full.camera_k[:2] / 4)
    np.testing.assert_array_equal(small.camera_k[2], full.camera_k[2])
    # The scaled decode is the full image averaged over 4 x 4 blocks, to JPEG precision.
    blocks = full.rgb[:616].reshape(154, 4, 512, 4, 3).astype(float).mean(axis=(1, 3))
    assert np.abs(blocks - small.rgb[:154]).mean() < 4.0


@pytest.mark.parametrize(
    ("damage", "named"),
    [
        (lambda root: (root / "radar_6455" / "000001.txt").write_text("\nX Y Z V_r Mag\n1 2 3 4 5\n1 2 3\n"),
         "radar_6455/000001.txt"),
        (lambda root: (root / "calibration" / "000001.json").unlink(), "calibration/000001.json"),
        (lambda root: (root / "camera_front" / "000001.jpg").write_bytes(b"not a jpeg"), "camera_front/000001.jpg"),
        (lambda root: (root / "groundtruth_obj3d" / "000001.json").write_text('{"objects": [{"classname": "Car"}]}'),
         "groundtruth_obj3d/000001.json"),
    ],
)  # fmt: skip
def test_a_damaged_file_is_named_and_its_frame_skipped_by_the_import(folder, tmp_path, damage, named):
    damage(folder)
    with pytest.raises(AstyxError, match=named) as err:
        read_frame(folder, 1)
    assert "frame 000001" in str(err.value)
    result = import_astyx(folder, tmp_path / "bag", log=lambda _line: None)
    assert result.frames == 2 and len(result.skipped) == 1 and named in result.skipped[0]


def test_import_writes_the_bag_and_its_sidecars(folder, tmp_path):
    out = tmp_path / "bag"
    result = import_astyx(folder, out, frames=[0, 2], rate_hz=4.0)
    assert result.frames == 2 and not result.skipped
    with BagReader(out) as reader:
        assert reader.topics == {
            "/camera/image_raw": "sensor_msgs/msg/Image", "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
            "/camera/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
            "/radar/points": "sensor_msgs/msg/PointCloud2", "/gt/boxes": "seafuse_msgs/msg/BevBoxArray",
        }  # fmt: skip
        msgs = [(m.topic, m.log_time_ns, deserialize(m.data, m.msgtype)) for m in reader.messages()]
    stamps = sorted({t for _, t, _ in msgs})
    assert np.diff(stamps).tolist() == [250_000_000]  # steady 4 Hz
    cloud = pointcloud2_to_array(next(m for t, _, m in msgs if t == "/radar/points"))
    assert cloud.dtype.names == ("x", "y", "z", "doppler", "magnitude") and cloud.size == 90
    jpeg = next(m for t, _, m in msgs if t == "/camera/image_raw/compressed")
    assert jpeg.format == "jpeg" and bytes(jpeg.data) == (folder / "camera_front" / "000000.jpg").read_bytes()
    info = next(m for t, _, m in msgs if t == "/camera/camera_info")
    assert (info.width, info.height) == (2048, 618) and info.k[0] == pytest.approx(1817.98)
    boxes = next(m for t, _, m in msgs if t == "/gt/boxes")
    assert [b.label for b in boxes.boxes] == ["car", "car", "truck"] and boxes.header.frame_id == "base_link"
    sensors = yaml.safe_load((out / "sensors.yaml").read_text())
    assert sensors["source"] == "astyx_hires2019" and sensors["frames_imported"] == "0-2"
    np.testing.assert_allclose(sensors["frames"]["radar"]["base_link_to_sensor"], np.eye(4))
    occlusion = json.loads((out / "gt_occlusion.json").read_text())
    assert list(occlusion.values()) == [[0, 1, 0], [0, 1, 0]]


def test_import_refuses_what_is_no_astyx_folder(tmp_path):
    with pytest.raises(BagError, match="radar_6455"):
        import_astyx(tmp_path, tmp_path / "bag")
    assert import_format(["astyx", "x"]) == ("astyx", "x")
    assert import_format([str(tmp_path / "rec.osf")]) == ("ouster", str(tmp_path / "rec.osf"))
    with pytest.raises(ValueError, match="unknown format"):
        import_format(["kitti", "x"])


def test_real_frames_boxes_hold_their_radar_returns():
    """Length along the yaw of the quaternion: a car box holds more returns than the same box turned 90 deg."""
    root = real_data("astyx_hires2019")
    inside, turned = [], []
    for index in (0, 100, 200, 280):
        frame = read_frame(root, index)
        assert frame.rgb.shape == (618, 2048, 3) and 300 <= len(frame.radar) <= 9400
        for box in frame.boxes[np.array(frame.classnames) == "Car"]:
            d = frame.radar[:, :3] - box[:3]
            c, s = np.cos(box[6]), np.sin(box[6])
            u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
            near_z = np.abs(d[:, 2]) <= box[5] / 2 + 0.3
            inside.append(((np.abs(u) <= box[3] / 2 + 0.3) & (np.abs(v) <= box[4] / 2 + 0.3) & near_z).sum())
            turned.append(((np.abs(v) <= box[3] / 2 + 0.3) & (np.abs(u) <= box[4] / 2 + 0.3) & near_z).sum())
    assert len(inside) >= 20
    assert np.median(inside) >= 10 and np.sum(inside) > 2 * np.sum(turned)
