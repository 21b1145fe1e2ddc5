"""The verified pipeline on a real cross-modal pair: the dense score picks the right rotation where
counting inliers picks the attention matcher's position prior (docs/matcher.md)."""

import pytest

from seafuse_fusion.matcher.data import load_pair
from seafuse_fusion.matcher.geometry import FitStatus, pck
from seafuse_fusion.matcher.pipeline import CrossModalPipeline, MatchingConfig
from seafuse_fusion.matcher.verify import VerifyConfig
from tests.helpers import REAL_DATA

INFRARED = REAL_DATA / "srif" / "Optical-Infrared"
PAIR = 46  # development split; GT rotation -69 deg, within 10 deg of the 300 deg candidate


@pytest.mark.skipif(not (INFRARED / f"gt_{PAIR}.txt").exists(), reason="needs ../shared/data/real/srif")
def test_dense_verification_picks_the_rotation_inlier_counting_misses():
    sample = load_pair(INFRARED, PAIR)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    results = {}
    for verify in (True, False):
        cfg = MatchingConfig(rotations=(0.0, 300.0), verify=VerifyConfig(enabled=verify), extra_checkpoints=())
        results[verify] = CrossModalPipeline(cfg).match(sample.image0, sample.image1)
    verified, counted = results[True], results[False]
    assert verified.homography.status == FitStatus.OK and verified.rotation_deg == 300.0
    assert pck(verified.homography.H, sample.H, size0=size0, size1=size1)["pck5"] > 90.0
    assert -1.0 <= verified.verify_score <= 1.0
    # most inliers: the 0 deg fit of "same place" matches wins and misses the GT
    assert counted.rotation_deg == 0.0
    assert pck(counted.homography.H, sample.H, size0=size0, size1=size1)["pck5"] < 10.0


@pytest.mark.skipif(not (INFRARED / f"gt_{PAIR}.txt").exists(), reason="needs ../shared/data/real/srif")
def test_two_shipped_networks_share_one_verified_pool():
    pipe = CrossModalPipeline(MatchingConfig(rotations=(0.0, 300.0)))
    assert len(pipe.nets) == 2
    assert [net.cfg.positions for net in pipe.nets] == ["absolute", "rotary"]
    sample = load_pair(INFRARED, PAIR)
    result = pipe.match(sample.image0, sample.image1)
    assert result.homography.status == FitStatus.OK
    score = pck(result.homography.H, sample.H, size0=sample.image0.shape[1::-1], size1=sample.image1.shape[1::-1])
    assert score["pck5"] > 90.0
