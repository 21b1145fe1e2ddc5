"""The odometry benchmark's drift metrics on a synthetic room: a prior that is off by a constant
1 m at the start shifts the anchored estimate (drift_pct counts it), while the start-aligned
drift, the error of the first-to-last motion, does not."""

import numpy as np
import pytest

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.bench_odometry import ScanRecord, run_sequence
from seafuse_fusion.icp.config import OdometryConfig

from .test_odometry import _room


def _records(offset_m: float) -> list[ScanRecord]:
    rng = np.random.default_rng(0)
    out = []
    for k in range(8):
        gt = se3.translation([0.5 * k, 0.0, 0.0])
        nav = se3.translation([0.5 * k + offset_m, 0.0, 0.0])
        out.append(ScanRecord(stamp_ns=k * 100_000_000, xyz=_room(rng, 0.5 * k), t=None, nav=nav, gt=gt))
    return out


def test_start_aligned_drift_leaves_out_the_anchor_error():
    config = OdometryConfig(deskew=False, voxel_size=0.5)
    report = run_sequence(_records(1.0), np.eye(4), config)
    assert report["path_m"] == pytest.approx(3.5)
    # The room constrains every direction: the estimate keeps the scans' motion, anchored 1 m off.
    assert report["final_error_m"] == pytest.approx(1.0, abs=0.1)
    assert report["drift_pct"] == pytest.approx(100 / 3.5, abs=3.0)
    assert report["start_aligned_drift_pct"] < 3.0
    exact = run_sequence(_records(0.0), np.eye(4), config)
    assert exact["drift_pct"] < 3.0 and exact["start_aligned_drift_pct"] < 3.0
