"""Conversions between ROS 2 messages and NumPy: PointCloud2, Image, CompressedImage, CameraInfo,
Pose and Transform. Vectorised throughout (np.frombuffer / tobytes), never a Python loop over
points or pixels. Malformed messages raise ConversionError with the reason.

The message classes come from the ROS message packages; rclpy itself is not imported, so the same
functions serve the nodes, the bag tools and the tests.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Transform, Vector3
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointField
from std_msgs.msg import Header

from seafuse_common.transforms import TransformError, matrix_to_quaternion, quaternion_to_matrix


class ConversionError(ValueError):
    """A message cannot be converted: inconsistent sizes, unknown encoding, truncated data..."""


# ---------------------------------------------------------------------------------------------
# Header and time helpers
# ---------------------------------------------------------------------------------------------
def make_header(stamp_ns: int, frame_id: str) -> Header:
    """Header from an integer nanosecond stamp."""
    return Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)


def ns_to_time(stamp_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    stamp_ns = int(stamp_ns)
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def time_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


# ---------------------------------------------------------------------------------------------
# PointCloud2
# ---------------------------------------------------------------------------------------------
_POINTFIELD_TO_NUMPY = {
    PointField.INT8: np.int8,
    PointField.UINT8: np.uint8,
    PointField.INT16: np.int16,
    PointField.UINT16: np.uint16,
    PointField.INT32: np.int32,
    PointField.UINT32: np.uint32,
    PointField.FLOAT32: np.float32,
    PointField.FLOAT64: np.float64,
}
_NUMPY_TO_POINTFIELD = {np.dtype(v).str[1:]: k for k, v in _POINTFIELD_TO_NUMPY.items()}


def _cloud_dtype(msg_fields, point_step: int, big_endian: bool) -> np.dtype:
    names, formats, offsets = [], [], []
    order = ">" if big_endian else "<"
    for f in msg_fields:
        if f.datatype not in _POINTFIELD_TO_NUMPY:
            raise ConversionError(f"PointCloud2 field {f.name!r} has unknown datatype {f.datatype}")
        base = np.dtype(_POINTFIELD_TO_NUMPY[f.datatype]).newbyteorder(order)
        count = max(int(f.count), 1)
        fmt = base if count == 1 else np.dtype((base, (count,)))
        if f.offset + fmt.itemsize > point_step:
            raise ConversionError(
                f"PointCloud2 field {f.name!r} (offset {f.offset}, {fmt.itemsize} B) exceeds point_step {point_step}"
            )
        names.append(f.name)
        formats.append(fmt)
        offsets.append(f.offset)
    if len(set(names)) != len(names):
        raise ConversionError(f"PointCloud2 has duplicate field names {names}")
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})


def pointcloud2_to_array(msg) -> np.ndarray:
    """PointCloud2 -> structured array of shape [height * width] (zero-copy where possible).

    Raises ConversionError when point_step, row_step, width, height and len(data) disagree.
    """
    height, width, point_step, row_step = int(msg.height), int(msg.width), int(msg.point_step), int(msg.row_step)
    if not msg.fields:
        raise ConversionError("PointCloud2 has no fields")
    if point_step <= 0:
        raise ConversionError(f"PointCloud2 point_step {point_step} must be positive")
    if row_step < width * point_step:
        raise ConversionError(f"PointCloud2 row_step {row_step} < width {width} * point_step {point_step}")
    dtype = _cloud_dtype(msg.fields, point_step, bool(msg.is_bigendian))
    data = memoryview(msg.data).cast("B") if not isinstance(msg.data, bytes) else msg.data
    if len(data) != height * row_step:
        raise ConversionError(
            f"PointCloud2 data has {len(data)} bytes, expected height {height} * row_step {row_step} = {height * row_step}"
        )
    if height * width == 0:
        return np.zeros(0, dtype=dtype)
    raw = np.frombuffer(data, dtype=np.uint8)
    if row_step != width * point_step:
        raw = raw.reshape(height, row_step)[:, : width * point_step].reshape(-1)
    return raw.view(dtype).reshape(-1)


def array_to_pointcloud2(points: np.ndarray, *, header: Header, height: int = 1, is_dense: bool = False):
    """Structured array [N] (fields of fixed numeric types) -> PointCloud2 with width N / height."""
    from sensor_msgs.msg import PointCloud2

    if points.dtype.names is None:
        raise ConversionError("array_to_pointcloud2 needs a structured array (e.g. fields x, y, z)")
    points = np.ascontiguousarray(points.reshape(-1))
    if height <= 0 or points.size % height:
        raise ConversionError(f"{points.size} points cannot form {height} rows")
    fields = []
    for name in points.dtype.names:
        ftype, offset = points.dtype.fields[name][:2]
        base, count = (ftype.base, int(np.prod(ftype.shape))) if ftype.shape else (ftype, 1)
        key = base.str[1:]
        if key not in _NUMPY_TO_POINTFIELD:
            raise ConversionError(f"field {name!r} has dtype {base} that PointCloud2 cannot carry")
        if base.byteorder == ">" or (base.byteorder == "=" and sys.byteorder == "big"):
            raise ConversionError("big-endian arrays are not supported; convert to little-endian first")
        fields.append(PointField(name=name, offset=offset, datatype=_NUMPY_TO_POINTFIELD[key], count=count))
    msg = PointCloud2()
    msg.header = header
    msg.height = height
    msg.width = points.size // height
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = points.dtype.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = is_dense
    msg.data = points.tobytes()
    return msg


def xyz_array(points: np.ndarray, *, drop_invalid: bool = True) -> np.ndarray:
    """Structured cloud -> [N x 3] float64 xyz; drops NaN/Inf rows when drop_invalid."""
    for name in ("x", "y", "z"):
        if points.dtype.names is None or name not in points.dtype.names:
            raise ConversionError(f"cloud has no {name!r} field (fields: {points.dtype.names})")
    xyz = np.stack([points["x"], points["y"], points["z"]], axis=-1).astype(np.float64, copy=False)
    if drop_invalid:
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return xyz


def xyz_to_cloud_array(xyz: np.ndarray, **extra: np.ndarray) -> np.ndarray:
    """[N x 3] xyz plus optional per-point 1-D fields -> float32/typed structured array."""
    xyz = np.asarray(xyz)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ConversionError(f"xyz must be [N x 3], got {xyz.shape}")
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    for name, values in extra.items():
        values = np.asarray(values)
        if values.shape != (xyz.shape[0],):
            raise ConversionError(f"field {name!r} has shape {values.shape}, expected ({xyz.shape[0]},)")
        dtype.append((name, values.dtype.newbyteorder("<").str))
    out = np.empty(xyz.shape[0], dtype=dtype)
    out["x"], out["y"], out["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    for name, values in extra.items():
        out[name] = values
    return out


# ---------------------------------------------------------------------------------------------
# Image and CompressedImage
# ---------------------------------------------------------------------------------------------
# encoding -> (numpy dtype, channels)
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "rgba8": (np.dtype(np.uint8), 4),
    "bgra8": (np.dtype(np.uint8), 4),
    "mono8": (np.dtype(np.uint8), 1),
    "8UC1": (np.dtype(np.uint8), 1),
    "8UC3": (np.dtype(np.uint8), 3),
    "mono16": (np.dtype(np.uint16), 1),
    "16UC1": (np.dtype(np.uint16), 1),
    "32FC1": (np.dtype(np.float32), 1),
}


def image_to_array(msg) -> np.ndarray:
    """Image -> ndarray [H x W] (one channel) or [H x W x C], dtype from the encoding.

    Raises ConversionError for unknown encodings, a step smaller than a row, or data that does
    not hold height * step bytes.
    """
    if msg.encoding not in IMAGE_ENCODINGS:
        raise ConversionError(f"unsupported image encoding {msg.encoding!r} (supported: {sorted(IMAGE_ENCODINGS)})")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise ConversionError(f"image has zero size ({width} x {height})")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise ConversionError(f"image step {step} < width {width} * {channels} ch * {dtype.itemsize} B = {row_bytes}")
    data = msg.data if isinstance(msg.data, bytes) else memoryview(msg.data).cast("B")
    if len(data) != height * step:
        raise ConversionError(
            f"image data has {len(data)} bytes, expected height {height} * step {step} = {height * step}"
        )
    raw = np.frombuffer(data, dtype=np.uint8).reshape(height, step)[:, :row_bytes]
    order = ">" if msg.is_bigendian else "<"
    arr = np.ascontiguousarray(raw).view(dtype.newbyteorder(order)).reshape(height, width, channels)
    if msg.is_bigendian and dtype.itemsize > 1:
        arr = arr.astype(dtype)
    return arr[:, :, 0] if channels == 1 else arr


def array_to_image(array: np.ndarray, *, encoding: str, header: Header):
    """ndarray [H x W] or [H x W x C] -> Image with the given encoding (dtype must match)."""
    if encoding not in IMAGE_ENCODINGS:
        raise ConversionError(f"unsupported image encoding {encoding!r}")
    dtype, channels = IMAGE_ENCODINGS[encoding]
    array = np.asarray(array)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] != channels:
        raise ConversionError(f"array of shape {array.shape} does not fit encoding {encoding} ({channels} channels)")
    if array.dtype != dtype:
        raise ConversionError(f"array dtype {array.dtype} does not fit encoding {encoding} ({dtype})")
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise ConversionError("cannot encode an empty image")
    msg = Image()
    msg.header = header
    msg.height, msg.width = int(array.shape[0]), int(array.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = False
    msg.step = msg.width * channels * dtype.itemsize
    msg.data = np.ascontiguousarray(array, dtype=dtype.newbyteorder("<")).tobytes()
    return msg


def to_rgb(array: np.ndarray, encoding: str) -> np.ndarray:
    """Colour image in any supported 8-bit encoding -> [H x W x 3] uint8 RGB."""
    if encoding in ("rgb8", "8UC3"):
        return array
    if encoding == "bgr8":
        return array[:, :, ::-1]
    if encoding == "rgba8":
        return array[:, :, :3]
    if encoding == "bgra8":
        return array[:, :, 2::-1]
    if encoding in ("mono8", "8UC1"):
        return np.repeat(array[:, :, None], 3, axis=2)
    raise ConversionError(f"encoding {encoding!r} is not an 8-bit colour or mono image")


def compressed_to_array(msg, *, min_size: tuple[int, int] | None = None) -> np.ndarray:
    """CompressedImage (jpeg/png) -> ndarray as decoded by OpenCV (BGR order for colour).

    min_size: (width, height) the consumer needs: a JPEG is decoded at the smallest 1/2^k scale that
    still covers it, as 3-channel BGR (`seafuse_common.images.decode_image`); None: full size.
    """
    from seafuse_common.images import decode_image

    buf = np.frombuffer(msg.data if isinstance(msg.data, bytes) else memoryview(msg.data).cast("B"), dtype=np.uint8)
    if buf.size == 0:
        raise ConversionError("CompressedImage has no data")
    image = decode_image(buf, min_size=min_size)
    if image is None:
        raise ConversionError(f"CompressedImage ({msg.format!r}) could not be decoded")
    return image


def array_to_compressed(array: np.ndarray, *, header: Header, fmt: str = "jpeg", quality: int = 90):
    """ndarray (BGR for colour, as OpenCV) -> CompressedImage in jpeg or png."""
    import cv2

    ext = {"jpeg": ".jpg", "jpg": ".jpg", "png": ".png"}.get(fmt)
    if ext is None:
        raise ConversionError(f"unsupported compressed format {fmt!r} (jpeg or png)")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if ext == ".jpg" else []
    ok, buf = cv2.imencode(ext, array, params)
    if not ok:
        raise ConversionError(f"OpenCV could not encode array {array.shape} {array.dtype} as {fmt}")
    msg = CompressedImage()
    msg.header = header
    msg.format = "jpeg" if ext == ".jpg" else "png"
    msg.data = buf.tobytes()
    return msg


# ---------------------------------------------------------------------------------------------
# CameraInfo
# ---------------------------------------------------------------------------------------------
@dataclass
class CameraIntrinsics:
    """Pinhole intrinsics of one camera, pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = "plumb_bob"
    distortion: list[float] = field(default_factory=lambda: [0.0] * 5)

    @property
    def matrix(self) -> np.ndarray:
        """3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def camera_info_to_intrinsics(msg) -> CameraIntrinsics:
    """CameraInfo -> CameraIntrinsics; rejects zero sizes and non-positive focal lengths."""
    k = np.asarray(msg.k, dtype=np.float64)
    if k.shape != (9,):
        raise ConversionError(f"CameraInfo.k must have 9 values, has {k.shape}")
    if msg.width <= 0 or msg.height <= 0:
        raise ConversionError(f"CameraInfo has zero size ({msg.width} x {msg.height})")
    fx, fy, cx, cy = k[0], k[4], k[2], k[5]
    if not (np.isfinite(k).all() and fx > 0 and fy > 0):
        raise ConversionError(f"CameraInfo.k is invalid (fx={fx}, fy={fy})")
    return CameraIntrinsics(
        width=int(msg.width),
        height=int(msg.height),
        fx=float(fx),
        fy=float(fy),
        cx=float(cx),
        cy=float(cy),
        distortion_model=msg.distortion_model,
        distortion=[float(v) for v in msg.d],
    )


def intrinsics_to_camera_info(intr: CameraIntrinsics, *, header: Header):
    """CameraIntrinsics -> CameraInfo (identity rectification, P = [K | 0])."""
    msg = CameraInfo()
    msg.header = header
    msg.width, msg.height = int(intr.width), int(intr.height)
    msg.distortion_model = intr.distortion_model
    msg.d = [float(v) for v in intr.distortion]
    k = intr.matrix
    msg.k = k.reshape(-1).tolist()
    msg.r = np.eye(3).reshape(-1).tolist()
    msg.p = np.hstack([k, np.zeros((3, 1))]).reshape(-1).tolist()
    return msg


# ---------------------------------------------------------------------------------------------
# Pose / Transform <-> 4x4
# ---------------------------------------------------------------------------------------------
def _rotation(q) -> np.ndarray:
    try:
        return quaternion_to_matrix(q.x, q.y, q.z, q.w)
    except TransformError as exc:
        raise ConversionError(str(exc)) from exc


def pose_to_matrix(pose) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4 homogeneous transform."""
    t = np.eye(4)
    o = pose.orientation
    t[:3, :3] = _rotation(o)
    t[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    if not np.isfinite(t).all():
        raise ConversionError("pose has non-finite position")
    return t


def transform_to_matrix(transform) -> np.ndarray:
    """geometry_msgs/Transform -> 4x4 homogeneous transform."""
    t = np.eye(4)
    t[:3, :3] = _rotation(transform.rotation)
    t[:3, 3] = [transform.translation.x, transform.translation.y, transform.translation.z]
    if not np.isfinite(t).all():
        raise ConversionError("transform has non-finite translation")
    return t


def _check_matrix(mat: np.ndarray) -> np.ndarray:
    mat = np.asarray(mat, dtype=np.float64)
    if mat.shape != (4, 4) or not np.isfinite(mat).all():
        raise ConversionError(f"expected a finite 4x4 matrix, got shape {mat.shape}")
    return mat


def matrix_to_pose(mat: np.ndarray) -> Pose:
    """4x4 homogeneous transform -> geometry_msgs/Pose."""
    mat = _check_matrix(mat)
    x, y, z, w = matrix_to_quaternion(mat[:3, :3])
    return Pose(
        position=Point(x=float(mat[0, 3]), y=float(mat[1, 3]), z=float(mat[2, 3])),
        orientation=Quaternion(x=x, y=y, z=z, w=w),
    )


def matrix_to_transform(mat: np.ndarray) -> Transform:
    """4x4 homogeneous transform -> geometry_msgs/Transform."""
    mat = _check_matrix(mat)
    x, y, z, w = matrix_to_quaternion(mat[:3, :3])
    return Transform(
        translation=Vector3(x=float(mat[0, 3]), y=float(mat[1, 3]), z=float(mat[2, 3])),
        rotation=Quaternion(x=x, y=y, z=z, w=w),
    )
