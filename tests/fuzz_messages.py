"""Malformed-message factories for the bad-input fuzz suite (issue 9).

Each factory returns (reason, message) pairs for one kind of input. `base_ns` is the stamp of the
last valid message the node has seen on that topic; bad messages that are not about stamps get
fresh, increasing stamps so that only the defect under test can cause their rejection.
"""

from __future__ import annotations

import itertools

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from seafuse_ros import convert as cv

NS = 1_000_000_000
_counter = itertools.count(1)


def fresh_stamp(base_ns: int) -> int:
    """A new stamp after base_ns, unique within this process (1 ms apart)."""
    return base_ns + next(_counter) * 1_000_000


def _image(width=64, height=48, encoding="rgb8", frame="camera_optical", stamp_ns=0):
    channels = 3 if encoding == "rgb8" else 1
    dtype = np.uint16 if encoding == "mono16" else np.uint8
    arr = np.full((height, width, channels) if channels == 3 else (height, width), 100, dtype)
    return cv.array_to_image(arr, encoding=encoding, header=cv.make_header(stamp_ns, frame))


def bad_images(base_ns: int, *, frame: str, encoding: str = "rgb8") -> list[tuple[str, Image]]:
    out = []
    m = _image(encoding=encoding, frame=frame, stamp_ns=fresh_stamp(base_ns))
    m.encoding = "yuv422_unknown"
    out.append(("unknown_encoding", m))
    m = _image(encoding=encoding, frame=frame, stamp_ns=fresh_stamp(base_ns))
    m.step = m.step - 1
    out.append(("step_mismatch", m))
    m = _image(encoding=encoding, frame=frame, stamp_ns=fresh_stamp(base_ns))
    m.data = bytes(m.data)[: len(m.data) // 2]
    out.append(("truncated", m))
    m = _image(encoding=encoding, frame=frame, stamp_ns=fresh_stamp(base_ns))
    m.width, m.height = 0, 0
    out.append(("zero_size", m))
    m = _image(encoding=encoding, frame="no_such_frame", stamp_ns=fresh_stamp(base_ns))
    out.append(("unknown_frame", m))
    out.extend(_stamp_cases(lambda s: _image(encoding=encoding, frame=frame, stamp_ns=s), base_ns))
    return out


def huge_image(base_ns: int, *, frame: str) -> Image:
    """A ~50 MB rgb8 image (4096 x 4096 x 3)."""
    return _image(width=4096, height=4096, frame=frame, stamp_ns=fresh_stamp(base_ns))


def _cloud(n=500, frame="lidar", stamp_ns=0, fields=("x", "y", "z", "intensity")):
    rng = np.random.default_rng(0)
    pts = np.zeros(n, dtype=[(f, "<f4") for f in fields])
    for f in fields:
        pts[f] = rng.uniform(-20, 20, n)
    return cv.array_to_pointcloud2(pts, header=cv.make_header(stamp_ns, frame))


def bad_clouds(base_ns: int, *, frame: str, fields=("x", "y", "z", "intensity")) -> list[tuple[str, PointCloud2]]:
    out = []
    m = _cloud(0, frame, fresh_stamp(base_ns), fields)
    out.append(("empty", m))
    nan = cv.pointcloud2_to_array(_cloud(500, frame, 0, fields)).copy()
    nan["x"][:] = np.nan
    out.append(("all_nan", cv.array_to_pointcloud2(nan, header=cv.make_header(fresh_stamp(base_ns), frame))))
    inf = cv.pointcloud2_to_array(_cloud(500, frame, 0, fields)).copy()
    inf["y"][::2] = np.inf
    inf["x"][1::2] = np.nan
    out.append(("inf_nan", cv.array_to_pointcloud2(inf, header=cv.make_header(fresh_stamp(base_ns), frame))))
    out.append(("missing_xyz", _cloud(500, frame, fresh_stamp(base_ns), ("a", "b", "intensity"))))
    m = _cloud(500, frame, fresh_stamp(base_ns), fields)
    m.data = bytes(m.data)[:-7]
    out.append(("truncated", m))
    m = _cloud(500, frame, fresh_stamp(base_ns), fields)
    m.row_step = m.row_step + 16
    out.append(("row_step_mismatch", m))
    out.append(("unknown_frame", _cloud(500, "no_such_frame", fresh_stamp(base_ns), fields)))
    out.extend(_stamp_cases(lambda s: _cloud(500, frame, s, fields), base_ns))
    return out


def bad_camera_infos(base_ns: int, *, frame: str) -> list[tuple[str, CameraInfo]]:
    m = CameraInfo(width=64, height=48)
    m.header = cv.make_header(fresh_stamp(base_ns), frame)
    m.k = [0.0] * 9
    n = CameraInfo(width=64, height=48)
    n.header = cv.make_header(fresh_stamp(base_ns), frame)
    n.k = [float("nan")] * 9
    return [("zero_k", m), ("nan_k", n)]


def bad_poses(base_ns: int, *, frame: str, kind: str = "pose") -> list[tuple[str, object]]:
    out = []
    for reason, (pos, quat) in {
        "zero_quaternion": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
        "nan_position": ((float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
    }.items():
        if kind == "odom":
            m = Odometry(child_frame_id="base_link")
            pose = m.pose.pose
        else:
            m = PoseStamped()
            pose = m.pose
        m.header = cv.make_header(fresh_stamp(base_ns), frame)
        pose.position.x, pose.position.y, pose.position.z = pos
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = quat
        out.append((reason, m))
    return out


def _stamp_cases(make, base_ns: int):
    """Stamp defects relative to the last valid stamp base_ns: duplicate, backwards, future."""
    return [
        ("duplicate_stamp", make(base_ns)),
        ("stamp_backwards", make(base_ns - NS // 4)),
        ("stamp_in_future", make(base_ns + 10_000 * NS)),
    ]
