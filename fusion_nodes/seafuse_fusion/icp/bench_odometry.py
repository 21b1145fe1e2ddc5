"""Odometry drift on simulated sequences (shipped bags or seafuse_bags.sim.make_scene), with and
without degeneracy handling; the real Ouster OS-1-128 scans against the SDK's SLAM poses."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from seafuse_bags.decoded import cloud_fields
from seafuse_common.transforms import pose_matrix
from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import DegeneracyConfig, OdometryConfig
from seafuse_fusion.icp.odometry import LidarOdometry


@dataclass
class ScanRecord:
    stamp_ns: int
    xyz: np.ndarray
    """[N x 3] lidar frame."""
    t: np.ndarray | None
    nav: np.ndarray
    """4x4 map -> base_link prior."""
    gt: np.ndarray
    """4x4 map -> base_link truth."""


def _cloud(msg) -> tuple[np.ndarray, np.ndarray | None]:
    """rosbags PointCloud2 -> (xyz, t) without ROS (float32 fields by name)."""
    has_t = "t" in {f.name for f in msg.fields}
    cols = cloud_fields(msg, ("x", "y", "z", "t") if has_t else ("x", "y", "z")).astype(np.float64)
    return cols[:, :3], (cols[:, 3] if has_t else None)


def load_bag(bag: Path) -> tuple[list[ScanRecord], np.ndarray]:
    """Scans with the nearest /nav/odom and /gt/odom, and the base_link -> lidar extrinsic."""
    from seafuse_bags.bagio import BagReader, typestore

    store = typestore()
    scans, nav, gt = [], {}, {}
    with BagReader(bag) as reader:
        for m in reader.messages(["/lidar/points", "/nav/odom", "/gt/odom"]):
            msg = store.deserialize_cdr(m.data, m.msgtype)
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            if m.topic == "/lidar/points":
                scans.append((stamp, *_cloud(msg)))
            else:
                (nav if m.topic == "/nav/odom" else gt)[stamp] = pose_matrix(
                    msg.pose.pose.position, msg.pose.pose.orientation
                )
    info = yaml.safe_load((Path(bag) / "sensors.yaml").read_text())
    extrinsic = np.asarray(info["frames"]["lidar"]["base_link_to_sensor"], dtype=np.float64)
    near = lambda table, s: table[min(table, key=lambda k: abs(k - s))]  # noqa: E731
    return [ScanRecord(s, xyz, t, near(nav, s), near(gt, s)) for s, xyz, t in scans], extrinsic


def load_scene(name: str, *, seconds: float, rate_hz: float = 10.0, seed: int = 0):
    """Full-resolution frames from the simulator API (lidar only)."""
    from seafuse_bags.sim import make_scene

    scene = make_scene(name, seed=seed)
    records, extrinsic = [], None
    for f in scene.frames(seconds=seconds, rate_hz=rate_hz, sensors=("lidar",)):
        p = f.lidar_points
        xyz = np.stack([p["x"], p["y"], p["z"]], axis=1).astype(np.float64)
        records.append(ScanRecord(f.stamp_ns, xyz, p["t"].astype(np.float64), f.nav_pose, f.base_pose))
        extrinsic = f.extrinsics["lidar"]
    return records, extrinsic


def run_sequence(records, extrinsic, config: OdometryConfig, degeneracy: DegeneracyConfig | None = None) -> dict:
    """Odometry over a sequence: ATE in the map (frame anchored at the first prior when fusing,
    at the first true pose otherwise), final error / path length, runtime."""
    odo = LidarOdometry(config, degeneracy)
    anchor = (records[0].nav if config.fuse_prior else records[0].gt) @ extrinsic
    errors, times, degenerate, first, last = [], [], 0, None, None
    for rec in records:
        prior = np.linalg.inv(anchor) @ rec.nav @ extrinsic
        res = odo.register_frame(rec.xyz, rec.t if config.deskew else None, prior=prior)
        est = anchor @ res.pose
        first, last = est if first is None else first, est
        errors.append(np.linalg.norm(est[:3, 3] - (rec.gt @ extrinsic)[:3, 3]))
        times.append(res.runtime_s)
        degenerate += res.degeneracy.degenerate
    gt = np.array([(r.gt @ extrinsic)[:3, 3] for r in records])
    path = float(np.linalg.norm(np.diff(gt, axis=0), axis=1).sum())
    nav_err = [np.linalg.norm(r.nav[:3, 3] - r.gt[:3, 3]) for r in records]
    err = np.asarray(errors)
    # Start-aligned end-point error (KITTI-style relative motion): the first-to-last motion of the
    # estimate vs the truth's, which leaves out where the anchor (the first prior) put the start.
    gt_rel = np.linalg.inv(records[0].gt @ extrinsic) @ records[-1].gt @ extrinsic
    rel_err = float(np.linalg.norm((np.linalg.inv(first) @ last)[:3, 3] - gt_rel[:3, 3]))
    return {
        "frames": len(records),
        "points_per_scan": float(np.mean([len(r.xyz) for r in records])),
        "path_m": path,
        "final_error_m": float(err[-1]),
        "drift_pct": float(100.0 * err[-1] / max(path, 1e-9)),
        "start_aligned_drift_pct": float(100.0 * rel_err / max(path, 1e-9)),
        "ate_rmse_m": float(np.sqrt(np.mean(err**2))),
        "max_error_m": float(err.max()),
        "prior_rmse_m": float(np.sqrt(np.mean(np.square(nav_err)))),
        "degenerate_frames": int(degenerate),
        "median_ms": float(1000 * np.median(times)),
        "p95_ms": float(1000 * np.percentile(times, 95)),
    }


def odometry_variants(records, extrinsic, base: OdometryConfig) -> dict:
    """The sequence with degeneracy handling (prior fusion) on and off."""
    return {
        "with_degeneracy": run_sequence(records, extrinsic, replace(base, fuse_prior=True)),
        "without": run_sequence(records, extrinsic, replace(base, fuse_prior=False)),
    }


OUSTER = "OS-1-128_v2.3.0_1024x10_lb_n3"


def ouster_scans(folder: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Real OS-1-128 scans ([N x 3] sensor frame, per-point time s) and the KITTI poses [K x 4 x 4]."""
    from ouster.sdk import core, open_source

    source = open_source(str(folder / f"{OUSTER}.osf"))
    lut = core.XYZLut(source.sensor_info[0])
    scans = []
    for frame in source:
        scan = frame[0]
        xyz = lut(scan.field(core.ChanField.RANGE)).reshape(-1, 3)
        ts = np.tile(scan.timestamp[None, :].astype(np.float64) * 1e-9, (scan.h, 1)).reshape(-1)
        keep = np.linalg.norm(xyz, axis=1) > 0.0
        scans.append((xyz[keep], ts[keep]))
    rows = np.loadtxt(folder / f"{OUSTER}_poses_kitti.txt").reshape(-1, 3, 4)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows
    return scans, poses


def ouster_odometry(folder: Path, config: OdometryConfig, *, repeats: int = 5) -> dict:
    """KISS-ICP odometry on the 3 real scans vs the SDK SLAM poses; runtime per 128 x 1024 scan."""
    scans, poses = ouster_scans(folder)
    out = {}
    for deskew in (True, False):
        times, errs = [], []
        for _ in range(repeats):
            odo = LidarOdometry(replace(config, fuse_prior=False, deskew=deskew))
            est = [odo.register_frame(xyz, ts if deskew else None) for xyz, ts in scans]
            times += [r.runtime_s for r in est[1:]]  # the first scan only fills the map
            rel = [np.linalg.inv(poses[0]) @ p for p in poses]
            errs = [se3.pose_error(r.pose, g) for r, g in zip(est, rel)]
        out["deskew" if deskew else "no_deskew"] = {
            "median_ms": float(1000 * np.median(times)),
            "p95_ms": float(1000 * np.percentile(times, 95)),
            "final_error_m": float(errs[-1][0]),
            "final_error_deg": float(errs[-1][1]),
            "path_m": float(np.linalg.norm(poses[-1][:3, 3] - poses[0][:3, 3])),
        }
    return out
