"""The timed (real-time) suite replay behind `make bench-suite` and `make soak`, on a real node."""

from __future__ import annotations

import math

import pytest

from seafuse_bags.ros import bench_suite
from tests.helpers import ROOT

HARBOR = ROOT / "bags" / "data" / "harbor"


def test_timed_replay_measures_a_ready_node(tmp_path):
    run = bench_suite.run_once(HARBOR, ["icp"], 2.0, tmp_path)
    row = run["nodes"]["icp"]
    assert row["sent"] == 40  # every scan of the 10 s bag, once
    # The replay starts only once the node is up, so its first scans are not lost to start-up.
    assert row["accepted"] >= 30, row
    assert math.isfinite(row["p50_ms"]) and row["p95_ms"] >= row["p50_ms"] > 0, row
    assert row["rss_mb_peak"] > 50, row
    # Real-time factor of the playing alone (start-up and discovery are outside play_s).
    assert 0 < run["play_s"] < run["wall_s"]
    assert math.isclose(run["rtf"], 9.75 / run["play_s"], rel_tol=1e-6)


def test_overrides_parse_as_yaml_and_reject_unknown_nodes():
    assert bench_suite.parse_overrides(["detector.threads=1", "icp.odometry.voxel_size=0.5"]) == {
        "detector": {"threads": 1},
        "icp": {"odometry.voxel_size": 0.5},
    }
    for bad in ("threads=1", "radar.threads=1", "detector.threads"):
        with pytest.raises(SystemExit, match="LABEL.PARAM=VALUE"):
            bench_suite.parse_overrides([bad])
