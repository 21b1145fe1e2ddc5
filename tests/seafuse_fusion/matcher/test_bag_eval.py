"""The matcher's correspondence accuracy on the shipped bags (matcher/bag_eval.py), at today's measured level: the
node's configuration, every pair searched, on the first pairs of each bag, scored against the depth-based ground
truth. A drop below these thresholds is a regression (docs/matcher.md has the full-bag figures)."""

from pathlib import Path

import numpy as np
import pytest

from seafuse_fusion.matcher.bag_eval import evaluate_bag, load_bag_pairs, match_as_node, score_correspondences
from seafuse_fusion.matcher.frontend import PanoramaConfig
from seafuse_fusion.matcher.matching_config import MatchingConfig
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


def test_harbor_correspondences_are_scored_against_the_panorama():
    # Today the node finds no right fit on the harbor's panorama (issue 38): measured precision@3 px 0 on these
    # pairs; what is asserted is that its published correspondences are scored (in panorama columns).
    rig, pairs = _pairs("harbor", 2)
    assert rig.ambient.panoramic and all(p.sweep is not None and p.homography is None for p in pairs)
    pipeline = CrossModalPipeline(MatchingConfig())
    scorable = 0
    for pair in pairs:
        out = match_as_node(pipeline, pair, PanoramaConfig())
        assert len(out.kpts0) == len(out.kpts1) > 0
        assert np.all((out.kpts1[:, 0] >= 0) & (out.kpts1[:, 0] < pair.image1.shape[1]))
        score = score_correspondences(rig, pair, out.kpts0, out.kpts1, out.inliers)
        assert score.scorable + score.no_depth + score.outside == score.matches
        scorable += score.scorable
    assert scorable > 0
