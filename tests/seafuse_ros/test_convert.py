"""Round trips and malformed inputs for seafuse_ros.convert."""

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from sensor_msgs.msg import CompressedImage, Image, PointCloud2, PointField

from seafuse_ros import convert as cv
from seafuse_ros.convert import ConversionError

HEADER = cv.make_header(1_700_000_000_123_456_789, "os_lidar")


def lidar_cloud(n=128 * 1024, seed=0):
    rng = np.random.default_rng(seed)
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("t", "<u4")]
    pts = np.zeros(n, dtype=dtype)
    for name in ("x", "y", "z", "intensity"):
        pts[name] = rng.normal(size=n)
    pts["ring"] = np.arange(n) % 128
    pts["t"] = np.arange(n, dtype=np.uint32) * 97
    return pts


def test_stamp_roundtrip():
    assert cv.time_to_ns(cv.ns_to_time(1_700_000_000_123_456_789)) == 1_700_000_000_123_456_789


def test_pointcloud2_roundtrip_keeps_every_field():
    pts = lidar_cloud()
    msg = cv.array_to_pointcloud2(pts, header=HEADER, height=128)
    assert (msg.height, msg.width, msg.point_step) == (128, 1024, pts.dtype.itemsize)
    back = cv.pointcloud2_to_array(msg)
    assert back.dtype.names == pts.dtype.names
    for name in pts.dtype.names:
        np.testing.assert_array_equal(back[name], pts[name])


def test_pointcloud2_with_row_padding_and_offsets():
    # A cloud as some drivers send it: padded points and padded rows.
    n_rows, n_cols, point_step, row_step = 2, 3, 16, 16 * 3 + 8
    raw = np.zeros((n_rows, row_step), dtype=np.uint8)
    xyz = np.arange(n_rows * n_cols * 3, dtype="<f4").reshape(n_rows, n_cols, 3)
    for r in range(n_rows):
        raw[r, : n_cols * point_step].view("<f4").reshape(n_cols, 4)[:, :3] = xyz[r]
    msg = PointCloud2(height=n_rows, width=n_cols, point_step=point_step, row_step=row_step)
    msg.fields = [PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xyz")]
    msg.data = raw.tobytes()
    got = cv.xyz_array(cv.pointcloud2_to_array(msg))
    np.testing.assert_array_equal(got, xyz.reshape(-1, 3))


def test_xyz_array_drops_nan_rows():
    pts = lidar_cloud(10)
    pts["x"][3] = np.nan
    pts["z"][7] = np.inf
    assert cv.xyz_array(pts).shape == (8, 3)
    assert cv.xyz_array(pts, drop_invalid=False).shape == (10, 3)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda m: setattr(m, "data", bytes(m.data)[:-5]), "bytes, expected"),
        (lambda m: setattr(m, "row_step", m.row_step - 1), "row_step"),
        (lambda m: setattr(m, "point_step", 4), "exceeds point_step"),
        (lambda m: setattr(m.fields[0], "datatype", 42), "unknown datatype"),
        (lambda m: setattr(m, "fields", []), "no fields"),
    ],
)
def test_pointcloud2_malformed(mutate, match):
    msg = cv.array_to_pointcloud2(lidar_cloud(16), header=HEADER)
    mutate(msg)
    with pytest.raises(ConversionError, match=match):
        cv.pointcloud2_to_array(msg)


def test_cloud_without_xyz_is_rejected():
    pts = np.zeros(4, dtype=[("intensity", "<f4")])
    with pytest.raises(ConversionError, match="'x'"):
        cv.xyz_array(pts)


@pytest.mark.parametrize(
    "encoding, shape, dtype",
    [
        ("rgb8", (48, 64, 3), np.uint8),
        ("bgr8", (48, 64, 3), np.uint8),
        ("mono8", (48, 64), np.uint8),
        ("mono16", (128, 1024), np.uint16),
        ("32FC1", (30, 40), np.float32),
    ],
)
def test_image_roundtrip(encoding, shape, dtype):
    rng = np.random.default_rng(1)
    arr = (rng.random(shape) * 1000).astype(dtype)
    msg = cv.array_to_image(arr, encoding=encoding, header=HEADER)
    assert msg.step == shape[1] * (shape[2] if len(shape) == 3 else 1) * np.dtype(dtype).itemsize
    np.testing.assert_array_equal(cv.image_to_array(msg), arr)


def test_image_with_padded_step_and_big_endian():
    arr = np.arange(12, dtype=np.uint16).reshape(3, 4)
    padded = np.zeros((3, 10), dtype=np.uint8)
    padded[:, :8] = arr.astype(">u2").view(np.uint8)
    msg = Image(height=3, width=4, encoding="mono16", is_bigendian=True, step=10)
    msg.data = padded.tobytes()
    np.testing.assert_array_equal(cv.image_to_array(msg), arr)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda m: setattr(m, "encoding", "yuv422_weird"), "unsupported image encoding"),
        (lambda m: setattr(m, "step", m.step - 1), "step"),
        (lambda m: setattr(m, "data", bytes(m.data)[:-1]), "bytes, expected"),
        (lambda m: setattr(m, "height", 0), "zero size"),
        (lambda m: setattr(m, "width", m.width + 1), "step"),
    ],
)
def test_image_malformed(mutate, match):
    msg = cv.array_to_image(np.zeros((4, 5, 3), np.uint8), encoding="rgb8", header=HEADER)
    mutate(msg)
    with pytest.raises(ConversionError, match=match):
        cv.image_to_array(msg)


def test_array_to_image_checks_dtype_and_channels():
    with pytest.raises(ConversionError, match="dtype"):
        cv.array_to_image(np.zeros((4, 5), np.float64), encoding="mono8", header=HEADER)
    with pytest.raises(ConversionError, match="channels"):
        cv.array_to_image(np.zeros((4, 5), np.uint8), encoding="rgb8", header=HEADER)


def test_to_rgb_orders_channels():
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[..., 0] = 255
    assert cv.to_rgb(bgr, "bgr8")[0, 0].tolist() == [0, 0, 255]


def test_compressed_roundtrip_png_is_lossless():
    arr = np.random.default_rng(2).integers(0, 255, size=(20, 30, 3), dtype=np.uint8)
    msg = cv.array_to_compressed(arr, header=HEADER, fmt="png")
    np.testing.assert_array_equal(cv.compressed_to_array(msg), arr)
    bad = CompressedImage(format="jpeg")
    bad.data = b"not an image"
    with pytest.raises(ConversionError, match="could not be decoded"):
        cv.compressed_to_array(bad)


def test_camera_info_roundtrip_and_validation():
    intr = cv.CameraIntrinsics(width=640, height=480, fx=500.0, fy=505.0, cx=320.5, cy=240.5)
    msg = cv.intrinsics_to_camera_info(intr, header=HEADER)
    back = cv.camera_info_to_intrinsics(msg)
    assert back == intr
    np.testing.assert_allclose(back.matrix, intr.matrix)
    msg.k[0] = 0.0
    with pytest.raises(ConversionError, match="invalid"):
        cv.camera_info_to_intrinsics(msg)


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return cv.quaternion_to_matrix(*q)


def test_pose_and_transform_roundtrip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        t = np.eye(4)
        t[:3, :3] = random_rotation(rng)
        t[:3, 3] = rng.normal(size=3) * 10
        np.testing.assert_allclose(cv.pose_to_matrix(cv.matrix_to_pose(t)), t, atol=1e-12)
        np.testing.assert_allclose(cv.transform_to_matrix(cv.matrix_to_transform(t)), t, atol=1e-12)


def test_zero_quaternion_is_rejected():
    pose = Pose()
    pose.orientation.w = 0.0
    with pytest.raises(ConversionError, match="quaternion"):
        cv.pose_to_matrix(pose)


def test_compressed_jpeg_decodes_at_the_scale_a_consumer_needs():
    arr = np.random.default_rng(3).integers(0, 255, size=(240, 320, 3), dtype=np.uint8)
    msg = cv.array_to_compressed(arr, header=HEADER, fmt="jpeg")
    assert cv.compressed_to_array(msg).shape == (240, 320, 3)
    assert cv.compressed_to_array(msg, min_size=(80, 60)).shape == (60, 80, 3)
    assert cv.compressed_to_array(msg, min_size=(100, 70)).shape == (120, 160, 3)
