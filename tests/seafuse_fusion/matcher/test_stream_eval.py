"""evaluate_streams on a short simulated stream: the searched and the tracked methods take turns on each pair."""

import numpy as np
import pytest

from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.sim_pairs import tidal_flat_streams
from seafuse_fusion.matcher.stream_eval import evaluate_streams, resized
from seafuse_fusion.matcher.tracking import TrackingConfig


@pytest.fixture(scope="module")
def stream():
    return tidal_flat_streams(1, 2, seed=100)


def test_resized_pairs_keep_their_ground_truth(stream):
    sample = stream[0][0]
    image0, image1, H = resized(sample, 512)
    assert max(image0.shape[:2]) == 512 and max(image1.shape[:2]) == 512
    corner = np.array([320.0, 240.0, 1.0])  # image 0's far corner, native px -> resized px both sides
    native = sample.H @ corner
    scaled = H @ (corner * np.array([1.6, 1.6, 1.0]))
    np.testing.assert_allclose(scaled[:2] / scaled[2], native[:2] / native[2] * 2.0, rtol=1e-9)


def test_every_pair_searched_against_tracking(stream):
    methods = {"searched": None, "tracked": TrackingConfig()}
    searched, tracked = evaluate_streams(CrossModalPipeline(MatchingConfig()), stream, methods, side=320)
    assert (searched.method, tracked.method) == ("searched", "tracked")
    assert searched.pairs == tracked.pairs == 2 and searched.streams == 1
    assert searched.searched == 1.0 and tracked.searched == 0.5  # the first pair, then the track holds
    for report in (searched, tracked):
        assert 0 <= report.pck1 <= report.pck3 <= report.pck5 <= 100 and report.pck5 >= 90.0
        assert 0 < report.ms_median <= report.ms_max and report.ms_mean <= report.ms_max
    # the tail split by kind: every pair searched has no tracked pair; tracking has one of each
    assert np.isnan(searched.ms_p90_tracked) and searched.ms_p90_searched > 0
    assert 0 < tracked.ms_p90_tracked <= tracked.ms_max and 0 < tracked.ms_p90_searched <= tracked.ms_max
