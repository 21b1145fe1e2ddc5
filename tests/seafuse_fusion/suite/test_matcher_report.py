"""The demo report's matcher section on recorded /matcher/correspondences (as the demo reads them: decoded
messages by camera stamp) against the input bag's depth-based ground truth: correspondences placed on their truth
score 100 % and draw green, ones moved 4 px off score 0 and draw red; the harbor, which has no ground-truth
homography, gets precision figures and its figure; the matcher's own correspondences are scored."""

from pathlib import Path
from types import SimpleNamespace

import matplotlib.image as mpimg
import numpy as np
import pytest

from seafuse_fusion.matcher.bag_eval import load_bag_pairs, match_as_node, truth_of
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.panorama import PanoramaConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.suite import report
from seafuse_fusion.suite.outputs import read_topics

BAGS = Path(__file__).resolve().parents[3] / "bags" / "data"


def _message(stamp_ns: int, kpts0: np.ndarray, kpts1: np.ndarray, inliers: np.ndarray) -> SimpleNamespace:
    """What outputs.read_topics decodes of a seafuse_msgs/Correspondences (the fields the report reads)."""
    stamp = SimpleNamespace(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), keypoints_0=kpts0.reshape(-1).tolist(),
                           keypoints_1=kpts1.reshape(-1).tolist(), inliers=inliers.tolist())  # fmt: skip


@pytest.fixture(scope="module")
def harbor():
    if not (BAGS / "harbor" / "sensors.yaml").is_file():
        pytest.skip("shipped harbor bag missing")
    rig, pairs = load_bag_pairs(BAGS / "harbor", limit=3)
    return rig, pairs, read_topics(BAGS / "harbor", report.GT_TOPICS)


def _green_red(png: Path) -> tuple[float, float]:
    rgb = mpimg.imread(png)[..., :3]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(np.mean((g > r + 0.2) & (g > b + 0.1))), float(np.mean((r > g + 0.3) & (r > b + 0.3)))


def test_truth_scores_full_and_draws_green_shifted_scores_zero_and_draws_red(harbor, tmp_path):
    rig, pairs, inp = harbor
    grid = np.stack(np.meshgrid(np.arange(4.0, 156, 6), np.arange(4.0, 116, 6)), -1).reshape(-1, 2)
    msgs = {"exact": [], "off": []}
    for pair in pairs:
        truth = truth_of(rig, pair, grid)
        keep = truth.scorable
        exact = truth.uv[keep]
        msgs["exact"].append(_message(pair.stamp_ns, grid[keep], exact, np.ones(keep.sum(), bool)))
        msgs["off"].append(_message(pair.stamp_ns, grid[keep], exact + np.array([0.0, 4.0]), np.ones(keep.sum(), bool)))
    sensors = BAGS / "harbor" / "sensors.yaml"
    section = report._matcher_section({"/matcher/correspondences": msgs["exact"]}, inp, tmp_path, "exact",
                                      sensors_file=sensors)  # fmt: skip
    m = section["metrics"]
    assert m["precision1"] == m["precision3"] == m["precision5"] == 100.0 and m["scored_pairs"] == 3
    assert m["correct_per_pair"] == m["scorable"] / 3 > 20 and m["no_depth"] == m["outside"] == 0
    assert section["figures"] == ["exact_matcher_truth.png"] and "note" in m  # no GT homography on the harbor
    green, red = _green_red(tmp_path / "exact_matcher_truth.png")
    assert green > 0.002 and red < 0.0005
    section = report._matcher_section(
        {"/matcher/correspondences": msgs["off"]}, inp, tmp_path, "off", sensors_file=sensors
    )
    m = section["metrics"]
    assert m["precision3"] == 0.0 and m["precision5"] == 100.0 and m["correct_per_pair"] == 0
    green, red = _green_red(tmp_path / "off_matcher_truth.png")
    assert red > 0.002 and green < 0.0005


def test_the_matchers_correspondences_are_scored(harbor, tmp_path):
    _, pairs, inp = harbor
    pipeline = CrossModalPipeline(MatchingConfig())
    msgs = []
    for pair in pairs[:2]:
        out = match_as_node(pipeline, pair, PanoramaConfig())
        msgs.append(_message(pair.stamp_ns, out.kpts0, out.kpts1, out.inliers))
    result = report._matcher_section({"/matcher/correspondences": msgs}, inp, tmp_path, "harbor",
                                     sensors_file=BAGS / "harbor" / "sensors.yaml")  # fmt: skip
    m = result["metrics"]
    assert m["scored_pairs"] == 2 and m["matches"] == m["scorable"] + m["no_depth"] + m["outside"] > 0
    assert {"precision1", "precision3", "precision5", "correct_per_pair"} <= set(m)
    assert (tmp_path / "harbor_matcher_truth.png").stat().st_size > 0
