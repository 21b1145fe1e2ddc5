"""The matcher's correspondence accuracy on the shipped bags (matcher/bag_eval.py), at today's measured level: the
node's configuration, every pair searched, on the first pairs of each bag, scored against the depth-based ground
truth. A drop below these thresholds is a regression (docs/matcher.md has the full-bag figures)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from seafuse_fusion.matcher.bag_eval import evaluate_bag, load_bag_pairs, match_as_node, score_correspondences
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.panorama import PanoramaConfig, guess_from_sensors
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.tracking import TrackingConfig

BAGS = Path(__file__).resolve().parents[3] / "bags" / "data"


def _pairs(scene: str, limit: int):
    if not (BAGS / scene / "sensors.yaml").is_file():
        pytest.skip(f"shipped {scene} bag missing")
    return load_bag_pairs(BAGS / scene, limit=limit)


def test_the_evaluation_runs_what_the_node_runs():
    from seafuse_fusion.nodes.matcher_node import MatcherNodeConfig

    node = MatcherNodeConfig()
    assert node.matching == MatchingConfig() and node.tracking == TrackingConfig()
    assert node.panorama == PanoramaConfig()


def test_tidal_flat_precision_at_todays_level():
    # Measured on these 3 pairs (2 threads): precision@1/3/5 px 35.5 / 42.5 / 47.1 % of the scorable published
    # correspondences (all mutual nearest matches), 100 % within 3 px of those flagged inliers, 68.3 correct a pair.
    rig, pairs = _pairs("tidal_flat", 3)
    report = evaluate_bag(rig, pairs, matching=MatchingConfig())
    assert report["pairs"] == 3 and report["searched"] == 3
    assert report["precision1"] >= 30.0 and report["precision3"] >= 38.0 and report["precision5"] >= 42.0
    assert report["inlier_precision3"] >= 95.0
    assert report["correct_per_pair"] >= 60.0 and report["min_correct"] >= 45
    assert report["pck5"] >= 95.0  # the homography is right: the wrong correspondences are the non-inliers


def test_harbor_correspondences_at_the_lidars_range_at_todays_level():
    # The panorama is not matched (panorama.py): its correspondences are the rig's camera projection at the range
    # of the LiDAR scan. Measured on these 2 pairs: precision@1/3/5 px 100 / 100 / 100 %, 191.5 correct a pair
    # (worst 162); projected at infinite range instead (no scan) 11.2 / 49.1 / 83.3 %, 129.5 correct a pair.
    rig, pairs = _pairs("harbor", 2)
    assert rig.ambient.panoramic and all(p.sweep is not None and p.homography is None for p in pairs)
    assert all(p.lidar_points is not None and len(p.lidar_points) > 500 for p in pairs)
    guess = guess_from_sensors(PanoramaConfig(), BAGS / "harbor" / "sensors.yaml")
    report = evaluate_bag(rig, pairs, panorama=guess)
    assert report["precision1"] >= 90.0 and report["precision3"] >= 98.0
    assert report["correct_per_pair"] >= 150.0 and report["min_correct"] >= 130
    unranged = evaluate_bag(rig, [dataclasses.replace(p, lidar_points=None) for p in pairs], panorama=guess)
    assert 40.0 <= unranged["precision3"] <= 60.0 and unranged["precision5"] >= 75.0
    assert unranged["correct_per_pair"] >= 105.0
    out = match_as_node(CrossModalPipeline(MatchingConfig()), pairs[0], guess)
    assert out.H is None and np.all((out.kpts1[:, 0] >= -0.5) & (out.kpts1[:, 0] < pairs[0].image1.shape[1]))
    score = score_correspondences(rig, pairs[0], out.kpts0, out.kpts1, out.inliers)
    assert score.scorable + score.no_depth + score.outside == score.matches
