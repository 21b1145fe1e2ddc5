"""Replay regression (issue 8): the shipped bags through the whole suite in lockstep.

Thresholds on every node's end-to-end output metric (recorded outputs vs the bag's ground truth,
the same evaluation as `seafuse demo`), and two replays of the same bag must produce identical
output messages (content hashes of the decoded messages).
"""

from __future__ import annotations

import math

import pytest

from seafuse_bags.launcher import load_suite
from seafuse_bags.rig import configure_for_rig
from seafuse_bags.ros.replay import replay_through_suite
from seafuse_fusion.suite.demo import LOCKSTEP_LABELS, NODE_NAMES, OUTPUT_REGEX
from seafuse_fusion.suite.fingerprint import bag_fingerprint
from seafuse_fusion.suite.report import evaluate_scene
from tests.helpers import ROOT

BAGS = ROOT / "bags" / "data"
# Periodic (wall-clock timed) outputs cannot be compared message by message.
NONDETERMINISTIC = ("/recon/",)


def replay(scene, tmp_path, name, labels):
    suite = load_suite(ROOT / "ros_ws" / "config" / "suite_demo.yaml").select(labels)
    configure_for_rig(suite, BAGS / scene)  # survey area and LiDAR extrinsic, as the demo does
    result = replay_through_suite(
        BAGS / scene,
        suite,
        tmp_path / name,
        record_regex=OUTPUT_REGEX,
        lockstep=True,
        lockstep_nodes=tuple(NODE_NAMES[label] for label in labels if label in LOCKSTEP_LABELS),
        settle_s=20.0 if "recon" in labels else 2.0,
        log_dir=tmp_path / f"{name}_logs",
    )
    assert result.launcher_exit == 0, result.log[-8000:]
    assert result.play.acks_missing == 0, result.play.missing
    return result


@pytest.fixture(scope="module")
def harbor_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("harbor")
    labels = ["detector", "icp", "matcher"]
    return tmp, [replay("harbor", tmp, f"run{i}", labels) for i in range(2)]


def test_harbor_replay_is_deterministic(harbor_runs):
    _, (first, second) = harbor_runs
    a = bag_fingerprint(first.output_bag, exclude_prefixes=NONDETERMINISTIC)
    b = bag_fingerprint(second.output_bag, exclude_prefixes=NONDETERMINISTIC)
    assert {"/detector/boxes", "/icp/odom", "/matcher/homography"} <= set(a)
    assert a == b, _differences(a, b)


def _differences(a: dict[str, list[str]], b: dict[str, list[str]]) -> dict[str, str]:
    """Per differing topic: message counts and the first index whose hashes differ."""
    out = {}
    for topic in sorted(set(a) | set(b)):
        x, y = a.get(topic, []), b.get(topic, [])
        if x != y:
            first = next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), min(len(x), len(y)))
            out[topic] = f"{len(x)} vs {len(y)} messages, first difference at {first}"
    return out


def test_harbor_outputs_meet_thresholds(harbor_runs):
    tmp, (first, _) = harbor_runs
    results = evaluate_scene("harbor", BAGS / "harbor", first.output_bag, tmp / "figs")
    det, icp = results["detector"]["metrics"], results["icp"]["metrics"]
    assert det["frames"] >= 30
    # `seafuse detect eval` gives the shipped detector 34.4 % mAP_BEV@0.5 on this bag (score threshold 0.05;
    # the node publishes from 0.3, issue 6); guard against regressions.
    assert det["map_bev50"] >= 3.0, det
    assert icp["frames"] >= 30
    assert icp["ate_rmse_m"] < 3.0, icp
    assert math.isfinite(icp["drift_pct"])


def test_tidal_flat_replay_all_nodes(tmp_path):
    result = replay("tidal_flat", tmp_path, "run", ["icp", "matcher", "recon"])
    results = evaluate_scene("tidal_flat", BAGS / "tidal_flat", result.output_bag, tmp_path / "figs")
    match, recon, icp = (results[k]["metrics"] for k in ("matcher", "recon", "icp"))
    assert match["pairs"] >= 20
    assert match["pck5"] >= 15.0, match  # ~25 % today (issue 5)
    assert recon["reports"] >= 1 and math.isfinite(recon["heldout_psnr"]), recon
    assert icp["frames"] >= 20
    assert icp["ate_rmse_m"] < 2.0, icp  # 0.93 m with the rig extrinsic, 45 m without (issue 7)
