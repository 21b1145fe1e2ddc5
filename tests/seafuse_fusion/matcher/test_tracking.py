"""FitTracker and CrossModalPipeline.match_near on simulated tidal_flat streams (real networks, real renders)."""

from __future__ import annotations

import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher.geometry import pck
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.polish import PolishConfig
from seafuse_fusion.matcher.sim_pairs import tidal_flat_pairs, tidal_flat_streams
from seafuse_fusion.matcher.tracking import FitTracker, TrackingConfig


@pytest.fixture(scope="module")
def pipeline() -> CrossModalPipeline:
    return CrossModalPipeline(MatchingConfig())


@pytest.fixture(scope="module")
def stream():
    """Stream 0 of the bench's sim seeds: the camera and ambient views on one mount, 1/3 s apart."""
    return tidal_flat_streams(1, 3, seed=100)[0]


def _pck5(H, sample) -> float:
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    return pck(H, sample.H, size0=size0, size1=size1)["pck5"]


def test_streams_start_with_the_bench_pairs_and_keep_one_mount():
    streams = tidal_flat_streams(2, 3, seed=100)
    pairs = tidal_flat_pairs(2, seed=100)
    for stream, pair in zip(streams, pairs, strict=True):
        assert np.array_equal(stream[0].image0, pair.image0) and np.array_equal(stream[0].H, pair.H)
        assert not np.array_equal(stream[1].image0, stream[0].image0)  # the vehicle moved
        for later in stream[1:]:  # one rigid mount: the ground-plane homography barely changes
            assert pck(later.H, stream[0].H, size0=(320, 240), size1=(256, 192))["pck1"] == 100.0
    assert [s.index for s in streams[1]] == [3, 4, 5]


def test_tracker_searches_the_first_pair_then_tracks(pipeline, stream):
    tracker = FitTracker(pipeline, TrackingConfig())
    matches = [tracker.match(s.image0, s.image1) for s in stream]
    assert [m.searched for m in matches] == [True, False, False]
    assert [m.tracked for m in matches] == [False, True, True]
    assert [m.result.source for m in matches[1:]] == ["tracked", "tracked"]
    assert all(_pck5(m.result.homography.H, s) >= 90.0 for m, s in zip(matches, stream, strict=True))
    assert tracker.since_search == 2 and len(tracker.tracks) >= 1
    assert matches[1].result.kpts0.shape[0] > 0  # tracked fits carry guided matches for Correspondences
    # where the time went: the search's stages and the 8-DOF stage on the first pair, only the polish's on a
    # tracked one (full_homography.tracked is off)
    assert {"prepare", "backbone", "correlation", "ranking", "polish", "guided", "homography"} == set(
        matches[0].stage_ms
    )
    assert set(matches[1].stage_ms) == {"prepare", "polish", "guided"}
    for m in matches:  # the stages run one after another inside the timed call
        assert 0.5 * m.ms <= sum(m.stage_ms.values()) <= m.ms


def test_a_mount_change_fails_the_score_tests_and_searches_again(pipeline, stream):
    tracker = FitTracker(pipeline, TrackingConfig())
    for s in stream[:2]:
        tracker.match(s.image0, s.image1)
    other = tidal_flat_pairs(3, seed=100)[2]  # another scene, the ambient view rolled by 20 deg
    assert _pck5(tracker.tracks[0], other) < 10.0  # the tracked fit is wrong there
    match = tracker.match(other.image0, other.image1)
    assert match.searched and not match.tracked
    assert _pck5(match.result.homography.H, other) >= 90.0
    # the pair paid the failed tracked polish and the search: both in its stage times and its total
    assert match.stage_ms["polish"] > match.result.stage_ms["polish"] and "backbone" in match.stage_ms
    assert match.ms > match.result.ms and sum(match.stage_ms.values()) <= match.ms


def test_full_every_forces_a_search_and_replays_are_identical(pipeline, stream):
    def run():
        tracker = FitTracker(pipeline, TrackingConfig(full_every=2))
        return [tracker.match(s.image0, s.image1) for s in stream]

    first, second = run(), run()
    assert [m.searched for m in first] == [True, False, True]
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a.result.homography.H, b.result.homography.H)
        assert a.result.verify_score == b.result.verify_score


def test_other_image_sizes_reset_the_tracks(pipeline, stream):
    tracker = FitTracker(pipeline, TrackingConfig())
    tracker.match(stream[0].image0, stream[0].image1)
    smaller = stream[1].image1[:160, :224]
    match = tracker.match(stream[1].image0, smaller)
    assert match.searched and tracker.since_search == 0


def test_a_fit_below_the_score_floor_is_not_tracked(pipeline, stream):
    tracker = FitTracker(pipeline, TrackingConfig())
    noise = np.random.default_rng(0).integers(0, 65535, stream[0].image1.shape, dtype=np.uint16)
    first = tracker.match(stream[0].image0, noise)  # nothing to find: the search's best scores near 0
    assert first.searched and first.result.verify_score < TrackingConfig().min_score
    assert tracker.tracks == []  # so the next pair goes straight to the search, no tracked polish spent
    second = tracker.match(stream[1].image0, stream[1].image1)
    assert second.searched and second.ms == second.result.ms and len(tracker.tracks) >= 1


def test_disabled_tracking_searches_every_pair(pipeline, stream):
    tracker = FitTracker(pipeline, TrackingConfig(enabled=False))
    assert all(tracker.match(s.image0, s.image1).searched for s in stream[:2])


def test_match_near_polishes_each_fit_and_keeps_the_losers_best_first(pipeline, stream):
    sample = stream[0]
    wrong = np.array([[1.0, 0.0, 60.0], [0.0, 1.0, -40.0], [0.0, 0.0, 1.0]]) @ sample.H
    result = pipeline.match_near(sample.image0, sample.image1, [wrong, sample.H])
    assert result.source == "polish" and _pck5(result.homography.H, sample) == 100.0
    assert len(result.alternatives) == 1 and _pck5(result.alternatives[0], sample) < 50.0
    alone = pipeline.match_near(sample.image0, sample.image1, [sample.H])
    assert np.array_equal(alone.homography.H, result.homography.H) and alone.alternatives == []


def test_prior_fits_join_the_search_polish(pipeline, stream):
    sample = stream[0]
    searched = pipeline.match(sample.image0, sample.image1)
    wrong = np.array([[1.0, 0.0, 60.0], [0.0, 1.0, -40.0], [0.0, 0.0, 1.0]]) @ sample.H
    with_wrong = pipeline.match(sample.image0, sample.image1, prior_fits=[wrong])
    assert len(with_wrong.alternatives) == len(searched.alternatives) + 1  # polished beside the seeds, and lost
    assert np.array_equal(with_wrong.homography.H, searched.homography.H)
    with_truth = pipeline.match(sample.image0, sample.image1, prior_fits=[sample.H])
    assert with_truth.verify_score >= searched.verify_score and _pck5(with_truth.homography.H, sample) == 100.0


def test_config_is_validated(pipeline):
    with pytest.raises(ConfigError, match="min_score_ratio"):
        TrackingConfig(min_score_ratio=0.0).validate()
    with pytest.raises(ConfigError, match="full_every"):
        TrackingConfig(full_every=-1).validate()
    with pytest.raises(ConfigError, match="tracking.polish_rounds"):
        TrackingConfig(polish_rounds=0).validate()
    with pytest.raises(ConfigError, match="shift_step"):
        TrackingConfig(shift_step=0.0).validate()
    with pytest.raises(ConfigError, match="tracking.polish_method"):
        TrackingConfig(polish_method="newton").validate()
    assert TrackingConfig().track_polish(PolishConfig(side=96, method="quadratic")) == PolishConfig(
        method="coordinate", side=96, rounds=2, max_evals=20, rotation_step_deg=1.0, scale_step=0.01, shift_step=0.005
    )  # the tracks keep the coordinate search their steps were chosen with
    unpolished = CrossModalPipeline(MatchingConfig(polish=PolishConfig(enabled=False)))
    with pytest.raises(ConfigError, match="polish.enabled"):
        FitTracker(unpolished, TrackingConfig())
