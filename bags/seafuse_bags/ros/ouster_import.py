"""`seafuse bag import`: an Ouster OSF recording -> a SeaFuse bag (docs/topics.md contract).

Per scan (LidarFrame of `ouster.sdk.open_source`):
- /lidar/points (sensor_msgs/PointCloud2, frame `lidar`): every return with range > 0, in
  firing order (column by column), fields x, y, z, intensity (float32; the REFLECTIVITY channel,
  the recording has no SIGNAL channel), ring (uint16, beam index 0 = top), t (float32, seconds
  since the scan's first valid column). Points come from the SDK's XYZLut (metres, sensor frame).
- /lidar/ambient (sensor_msgs/Image mono16, 128 x 1024): destaggered NEAR_IR.
- /lidar/reflectivity (mono16, destaggered REFLECTIVITY), unless disabled.
Stamps (header and log time) are the scan's first valid column timestamp, as the sensor
recorded it (here the sensor's internal clock, ~991 s). Topics are stored with sensor-data QoS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.qos import qos_profile_sensor_data

from seafuse_bags.bagio import BagError, BagWriter
from seafuse_bags.ros.bag_qos import to_bag_qos
from seafuse_bags.ros.messages import serialize
from seafuse_ros.convert import array_to_image, array_to_pointcloud2, make_header, xyz_to_cloud_array

POINTS, AMBIENT, REFLECTIVITY = "/lidar/points", "/lidar/ambient", "/lidar/reflectivity"
CLOUD_TYPE, IMAGE_TYPE = "sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/Image"
FRAME = "lidar"


@dataclass
class ImportResult:
    """What `import_osf` wrote."""

    path: Path
    scans: int = 0
    points: int = 0
    points_per_scan: list[int] = field(default_factory=list)
    stamps_ns: list[int] = field(default_factory=list)


def scan_to_cloud(frame, xyz_lut) -> tuple[np.ndarray, int]:
    """LidarFrame -> (structured cloud [N] in firing order, stamp ns of the first valid column)."""
    ranges = frame.field("RANGE")  # [H x W] uint32 mm, staggered
    xyz = xyz_lut(frame)  # [H x W x 3] float64 metres
    stamps = np.asarray(frame.timestamp, dtype=np.int64)  # [W] ns per column
    valid_cols = (np.asarray(frame.status) & 1).astype(bool)
    if not valid_cols.any():
        raise BagError(f"scan {frame.frame_id} has no valid column")
    t0 = int(stamps[valid_cols][0])
    # Column-major order = firing order, so t grows along the cloud (what deskewing expects).
    keep = (ranges > 0) & valid_cols[None, :]
    rows, cols = np.nonzero(keep.T)[::-1]  # nonzero on [W x H]: (cols, rows), column-major
    intensity = frame.field("REFLECTIVITY")[rows, cols].astype(np.float32)
    t = ((stamps[cols] - t0) / 1e9).astype(np.float32)
    cloud = xyz_to_cloud_array(xyz[rows, cols], intensity=intensity, ring=rows.astype(np.uint16), t=t)
    return cloud, t0


def import_osf(
    source: str | Path,
    output: str | Path,
    *,
    compression: bool = False,
    max_scans: int | None = None,
    reflectivity: bool = True,
) -> ImportResult:
    """Convert an Ouster OSF (or pcap + json) recording into a bag at `output`."""
    from ouster.sdk import core, open_source

    source = Path(source)
    if not source.exists():
        raise BagError(f"recording {source} does not exist")
    try:
        reader = open_source(str(source))
    except (RuntimeError, ValueError) as exc:
        raise BagError(f"cannot open Ouster recording {source}: {exc}") from exc
    info = reader.sensor_info[0]
    xyz_lut = core.XYZLut(info)
    result = ImportResult(Path(output))
    qos = [to_bag_qos(qos_profile_sensor_data)]
    with BagWriter(output, compression=compression) as bag:
        bag.add_topic(POINTS, CLOUD_TYPE, qos=qos)
        bag.add_topic(AMBIENT, IMAGE_TYPE, qos=qos)
        if reflectivity:
            bag.add_topic(REFLECTIVITY, IMAGE_TYPE, qos=qos)
        for frames in reader:
            frame = frames[0]
            if frame is None:
                continue
            cloud, stamp = scan_to_cloud(frame, xyz_lut)
            header = make_header(stamp, FRAME)
            bag.write(POINTS, CLOUD_TYPE, stamp, serialize(array_to_pointcloud2(cloud, header=header, is_dense=True)))
            ambient = core.destagger(info, frame.field("NEAR_IR")).astype(np.uint16)
            bag.write(AMBIENT, IMAGE_TYPE, stamp, serialize(array_to_image(ambient, encoding="mono16", header=header)))
            if reflectivity:
                refl = core.destagger(info, frame.field("REFLECTIVITY")).astype(np.uint16)
                bag.write(
                    REFLECTIVITY, IMAGE_TYPE, stamp, serialize(array_to_image(refl, encoding="mono16", header=header))
                )
            result.scans += 1
            result.points += cloud.size
            result.points_per_scan.append(int(cloud.size))
            result.stamps_ns.append(stamp)
            if max_scans is not None and result.scans >= max_scans:
                break
    return result
