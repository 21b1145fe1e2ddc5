"""The timed (real-time) suite replay behind `make bench-suite` and `make soak`, on a real node; the
starved-CPU (--hog) bookkeeping."""

from __future__ import annotations

import math

import pytest

from seafuse_bags.ros import bench_hog, bench_suite
from tests.helpers import ROOT

HARBOR = ROOT / "bags" / "data" / "harbor"


def test_timed_replay_measures_a_ready_node(tmp_path):
    run = bench_suite.run_once(HARBOR, ["icp"], 2.0, tmp_path)
    row = run["nodes"]["icp"]
    assert row["sent"] == 40  # every scan of the 10 s bag, once
    # The replay starts only once the node is up, so its first scans are not lost to start-up.
    assert row["accepted"] >= 30, row
    assert math.isfinite(row["p50_ms"]) and row["p95_ms"] >= row["p50_ms"] > 0, row
    # The node reports how old the input behind each /icp/odom was when published (output age).
    assert math.isfinite(row["age_p50_ms"]) and 0 <= row["age_p50_ms"] <= row["age_max_ms"], row
    assert row["rss_mb_peak"] > 50, row
    # Real-time factor of the playing alone (start-up and discovery are outside play_s).
    assert 0 < run["play_s"] < run["wall_s"]
    assert math.isclose(run["rtf"], 9.75 / run["play_s"], rel_tol=1e-6)


def test_overrides_parse_as_yaml_and_reject_unknown_nodes():
    assert bench_suite.parse_overrides(["detector.threads=1", "icp.odometry.max_num_threads=1"]) == {
        "detector": {"threads": 1},
        "icp": {"odometry.max_num_threads": 1},
    }
    for bad in ("threads=1", "radar.threads=1", "detector.threads"):
        with pytest.raises(SystemExit, match="LABEL.PARAM=VALUE"):
            bench_suite.parse_overrides([bad])


def _row(p95_ms: float, age_max_ms: float, dropped_pct: float = 0.0) -> dict:
    return {"p95_ms": p95_ms, "age_max_ms": age_max_ms, "dropped_pct": dropped_pct}


def test_starvation_verdict_per_target():
    base = {"icp": _row(40.0, 100.0), "detector": _row(100.0, 300.0), "matcher": _row(50.0, 200.0)}
    hog = {"icp": _row(110.0, 400.0, 10.0), "detector": _row(310.0, 500.0), "matcher": _row(60.0, 5000.0)}
    periods = {"icp": 0.25, "detector": 0.25, "matcher": 0.25}
    verdict = bench_hog.starvation_verdict(base, hog, periods, depth=5)
    # Bound: the baseline's worst age plus (depth + 1) input periods.
    assert verdict["icp"]["age_bound_ms"] == 100.0 + 6 * 250.0
    assert verdict["icp"]["p95_pass"] and verdict["icp"]["age_pass"] and verdict["icp"]["dropped_pct"] == 10.0
    assert not verdict["detector"]["p95_pass"] and verdict["detector"]["age_pass"]  # 3.1x
    assert verdict["matcher"]["p95_pass"] and not verdict["matcher"]["age_pass"]  # a queue that grew
    nan = bench_hog.starvation_verdict({"icp": _row(40.0, math.nan)}, {"icp": _row(math.nan, 1.0)}, periods, 5)
    assert not nan["icp"]["p95_pass"] and not nan["icp"]["age_pass"]  # no samples is no pass
    lines = bench_hog.format_verdict(verdict, hog=2)
    assert [line.split()[0] for line in lines[2:]] == ["detector", "icp", "matcher"]
    assert ["FAIL" in line for line in lines[2:]] == [True, False, True]


def test_hog_runs_chosen_from_the_flags():
    assert bench_suite._chosen_runs(None, 2) == (["baseline", "hog"], 2)
    assert bench_suite._chosen_runs("baseline,hog", None) == (["baseline", "hog"], bench_suite.DEFAULT_HOG)
    assert "hog" not in bench_suite._chosen_runs(None, None)[0]
    for runs, hog in (("hog", 2), ("baseline,hog", 0)):
        with pytest.raises(SystemExit):
            bench_suite._chosen_runs(runs, hog)


def test_busy_processes_spin_at_nice_0_and_are_gone_after():
    with bench_hog.BusyProcesses(2) as busy:
        assert len(busy.procs) == 2 and all(p.poll() is None for p in busy.procs)
        assert len(busy.nice) == 2
        procs = list(busy.procs)
    assert all(p.returncode is not None for p in procs)
