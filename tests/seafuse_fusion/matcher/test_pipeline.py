"""The verified pipeline on a real cross-modal pair: the dense score picks the right rotation where
counting inliers picks the attention matcher's position prior (docs/history/matcher.md). The rotation-search
tests run paper 000's profile (`paper`), the rest the node default."""

import contextlib

import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher.canvas import rotated_canvases
from seafuse_fusion.matcher.data import load_pair, to_gray
from seafuse_fusion.matcher.dense_search import DenseSearchConfig
from seafuse_fusion.matcher.geometry import FitStatus, pck
from seafuse_fusion.matcher.matching_config import MatchingConfig, load_profile
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.verify import VerifyConfig
from tests.helpers import data_path, requires_data

INFRARED = data_path("srif/Optical-Infrared")
DEPTH = data_path("srif/Optical-Depth")


def paper(**fields) -> MatchingConfig:
    """Paper 000's verified rotation search (profiles/paper000.yaml) with `fields` replaced."""
    return load_profile("paper000", **fields)


PAIR = 46  # an example from the test split (nothing is chosen on it); GT rotation -69 deg, near the 300 deg candidate
ROTATED_PAIR = 7  # training split; GT rotation 276 deg, near the 270 deg candidate


@requires_data(f"srif/Optical-Infrared/gt_{ROTATED_PAIR}.txt")
def test_dense_verification_picks_the_rotation_inlier_counting_misses():
    sample = load_pair(INFRARED, ROTATED_PAIR)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    results = {}
    for verify in (True, False):
        # On the fitted canvas (on the image's own canvas the right fit also has the most inliers).
        verify_cfg = VerifyConfig(enabled=verify, harmonics=0)
        cfg = paper(rotations=(0.0, 270.0), verify=verify_cfg, extra_checkpoints=(), rotation_canvas="fit")
        results[verify] = CrossModalPipeline(cfg).match(sample.image0, sample.image1)
    verified, counted = results[True], results[False]
    # the refinement (refine_top) turns the 270 deg fit by a few degrees towards the GT
    assert verified.homography.status == FitStatus.OK and abs(verified.rotation_deg - 270.0) < 15.0
    assert pck(verified.homography.H, sample.H, size0=size0, size1=size1)["pck5"] > 90.0
    assert -1.0 <= verified.verify_score <= 1.0
    # most inliers: the 0 deg fit of "same place" matches wins and misses the GT
    assert counted.rotation_deg == 0.0
    assert pck(counted.homography.H, sample.H, size0=size0, size1=size1)["pck5"] < 10.0


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_two_shipped_networks_share_one_verified_pool():
    pipe = CrossModalPipeline(paper(rotations=(0.0, 300.0)))
    assert len(pipe.nets) == 2
    assert [net.cfg.positions for net in pipe.nets] == ["absolute", "rotary"]
    sample = load_pair(INFRARED, PAIR)
    result = pipe.match(sample.image0, sample.image1)
    assert result.homography.status == FitStatus.OK
    score = pck(result.homography.H, sample.H, size0=sample.image0.shape[1::-1], size1=sample.image1.shape[1::-1])
    assert score["pck5"] > 90.0


@requires_data("srif/Optical-Depth/gt_25.txt")
def test_local_descriptor_candidates_find_the_fit_semantic_candidates_miss():
    """SRIF depth pair 25 at 285 deg (GT 282): the attention matcher restricted to semantic candidates and
    the raw mutual nearest neighbours give wrong fits; the same matcher with candidate sets from the local
    descriptors gives the right one, and the dense score prefers it."""
    sample = load_pair(DEPTH, 25)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    scores, chosen = {}, {}
    for sources in (("attention", "descriptor"), ("attention", "attention_local", "descriptor")):
        # Without the refinement, which could lift the 2-source fit too: this is about the sources.
        cfg = paper(rotations=(285.0,), extra_checkpoints=(), sources=sources, refine_top=0)
        result = CrossModalPipeline(cfg).match(sample.image0, sample.image1)
        assert result.homography.status == FitStatus.OK
        scores[len(sources)] = pck(result.homography.H, sample.H, size0=size0, size1=size1)["pck5"]
        chosen[len(sources)] = result.source
    assert scores[2] < 10.0 and chosen[2] in ("attention", "descriptor")
    assert scores[3] > 90.0 and chosen[3] == "attention_local"


def test_unknown_match_source_is_refused():
    with pytest.raises(ValueError, match="sources"):
        MatchingConfig(sources=("attention", "sift")).validate()


@requires_data("srif/Optical-Depth/gt_2.txt")
def test_same_size_canvas_finds_the_fit_the_fitted_canvas_misses():
    """SRIF depth pair 2 (16:9) under the 300 deg rotation: on the canvas that holds all of the rotated
    image (another aspect ratio, so the content moves in normalised coordinates) the attention matcher
    with local candidates is wrong; on the image's own canvas it is right, and 'both' keeps that fit."""
    sample = load_pair(DEPTH, 2)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    scores = {}
    for canvas in ("fit", "same", "both"):
        # The canvases alone: no refinement.
        cfg = paper(rotations=(300.0,), extra_checkpoints=(), sources=("attention_local",),
                    rotation_canvas=canvas, refine_top=0)  # fmt: skip
        result = CrossModalPipeline(cfg).match(sample.image0, sample.image1)
        ok = result.homography.status == FitStatus.OK
        scores[canvas] = pck(result.homography.H, sample.H, size0=size0, size1=size1)["pck5"] if ok else 0.0
    assert scores["fit"] < 10.0 and scores["same"] > 90.0 and scores["both"] > 90.0


def test_both_canvases_run_an_exact_pixel_rotation_once():
    wide, square = np.zeros((48, 80), np.float32), np.zeros((64, 64), np.float32)
    assert [d for d, *_ in rotated_canvases(wide, (0.0, 90.0, 180.0, 30.0), "both")] == [
        0.0,
        90.0,
        90.0,
        180.0,
        30.0,
        30.0,
    ]
    assert [d for d, *_ in rotated_canvases(square, (0.0, 90.0, 30.0), "both")] == [0.0, 90.0, 30.0, 30.0]
    shapes = [img.shape for _, img, _ in rotated_canvases(wide, (90.0,), "both")]
    assert shapes == [(80, 48), (48, 80)]
    with pytest.raises(ValueError, match="rotation_canvas"):
        MatchingConfig(rotation_canvas="crop").validate()


@requires_data("srif/Optical-Infrared/gt_29.txt")
def test_refinement_on_the_aligned_canvases_recovers_the_fit_the_grid_leaves_coarse():
    """SRIF infrared pair 29 (training split), 315 deg only (GT 316), primary network: the search's best fit
    is coarse (PCK@5 36 %); matching again on image 1 turned by that fit's own angle and warped onto
    image 0 by it gives a fit within 5 % everywhere, and the dense score prefers it."""
    sample = load_pair(INFRARED, 29)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    results = {}
    for refine_top in (0, 1):
        cfg = paper(rotations=(315.0,), extra_checkpoints=(), refine_top=refine_top)
        results[refine_top] = CrossModalPipeline(cfg).match(sample.image0, sample.image1)
    coarse, refined = results[0], results[1]
    assert coarse.rotation_deg == 315.0
    assert pck(coarse.homography.H, sample.H, size0=size0, size1=size1)["pck5"] < 70.0
    assert refined.homography.status == FitStatus.OK and refined.rotation_deg != 315.0
    assert pck(refined.homography.H, sample.H, size0=size0, size1=size1)["pck5"] > 95.0
    assert refined.verify_score > coarse.verify_score


def test_refine_canvases_are_validated():
    with pytest.raises(ConfigError):
        MatchingConfig(refine_canvases=("rotation", "bogus")).validate()


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_match_starts_from_grey_images_it_would_make_itself():
    """`match` converts both images to grey once: to_gray of its own output is that output (uint8 colour,
    uint16 ambient), so every stage sees the same pixels as when it converted the raw image itself."""
    sample = load_pair(INFRARED, PAIR)
    ambient = (sample.image1[..., 0].astype(np.uint16) * 200 + 7).astype(np.uint16)
    for image in (sample.image0, sample.image1, ambient):
        gray = to_gray(image)
        assert gray.dtype == np.float32 and gray.shape == image.shape[:2]
        np.testing.assert_array_equal(to_gray(gray), gray)


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_local_keypoints_are_the_full_keypoints_without_the_semantic_map():
    """The polish's guided matches use the local head only: the same cells, positions and descriptors as
    the full keypoint set (which also samples the semantic map)."""
    pipe = CrossModalPipeline(paper(extra_checkpoints=(), max_keypoints=300))
    gray, *_ = pipe._prepare(load_pair(INFRARED, PAIR).image0)
    full = pipe._keypoints(gray, pipe.net)
    xy, desc = pipe._local_keypoints(pipe._local_maps(gray, pipe.net.local))
    assert xy.shape == (300, 2) and desc.shape == (300, pipe.net.cfg.dim)
    np.testing.assert_array_equal(xy, full["xy_px"][0].numpy())
    np.testing.assert_array_equal(desc.numpy(), full["desc"][0].numpy())


def test_inference_copy_has_channels_last_weights_and_the_same_outputs():
    """The pipeline's networks run channels-last (oneDNN's NHWC kernels) with BN folded in: the dense
    search's descriptors of a batch of images equal those of the checkpoint as trained."""
    import torch

    from seafuse_fusion.matcher.weights import load_net

    pipe = CrossModalPipeline(MatchingConfig(dense=DenseSearchConfig(precision="float32")))
    trained = load_net()
    conv = next(m for m in pipe.dense_local.modules() if isinstance(m, torch.nn.Conv2d) and m.in_channels > 1)
    assert conv.weight.is_contiguous(memory_format=torch.channels_last) and not conv.weight.is_contiguous()
    images = torch.rand(3, 1, 64, 96, generator=torch.Generator().manual_seed(0))
    with torch.inference_mode():
        fast, reference = pipe.dense_local.describe(images), trained.local.describe(images)
    assert fast.shape == reference.shape == (3, trained.cfg.dim, 8, 12)
    torch.testing.assert_close(fast, reference, atol=1e-4, rtol=1e-4)


def test_the_node_default_loads_the_local_head_only():
    """Without a rotation search or refinement nothing runs the semantic net or the attention matcher: the
    node default's pipeline holds neither, and its local head has the weights the full network's copy has."""
    import torch

    from seafuse_fusion.matcher.model import CrossModalMatcher, MatcherNet, SemanticNet
    from seafuse_fusion.matcher.weights import for_inference, load_net

    node = CrossModalPipeline(MatchingConfig())
    held = [m for v in vars(node).values() if isinstance(v, torch.nn.Module) for m in v.modules()]
    assert node.net is None and node.nets == [] and not MatchingConfig().runs_attention
    assert not any(isinstance(m, (MatcherNet, SemanticNet, CrossModalMatcher)) for m in held)
    full = for_inference(load_net()).local.state_dict()
    local = CrossModalPipeline(MatchingConfig(dense=DenseSearchConfig(precision="float32"))).dense_local.state_dict()
    assert list(local) == list(full) and all(torch.equal(local[k], full[k]) for k in full)
    assert paper().runs_attention and MatchingConfig(refine_top=1).runs_attention


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_worker_threads_give_the_fit_of_the_sequential_run():
    """With `threads` > 1 the dense scores and the polishes run on worker threads: the same fit, score and
    matches as one after the other."""
    sample = load_pair(INFRARED, PAIR)
    parallel = CrossModalPipeline(MatchingConfig(threads=2))
    sequential = CrossModalPipeline(MatchingConfig(threads=2))
    sequential._workers = None  # the same torch threads, scores in the calling thread
    assert parallel._workers is not None
    a, b = parallel.match(sample.image0, sample.image1), sequential.match(sample.image0, sample.image1)
    assert a.source == b.source == "polish" and a.verify_score == b.verify_score
    np.testing.assert_array_equal(a.homography.H, b.homography.H)
    np.testing.assert_array_equal(a.kpts0, b.kpts0)
    sizes = {"size0": sample.image0.shape[1::-1], "size1": sample.image1.shape[1::-1]}
    assert pck(a.homography.H, sample.H, **sizes)["pck5"] > 90.0


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_a_match_runs_opencv_on_one_thread_and_gives_its_pool_back():
    """Inside a match OpenCV's own pool is one thread (the workers already take the cores), outside it keeps the
    caller's setting (also when the block raises); and the fit is the one OpenCV's full pool gives."""
    import cv2

    from seafuse_fusion.matcher import pipeline

    sample = load_pair(INFRARED, PAIR)
    pipe = CrossModalPipeline(MatchingConfig(threads=2))
    seen = []
    make_verifier = pipe._polish_verifier  # called once per match, inside the thread settings

    def spy(*args):
        seen.append(cv2.getNumThreads())
        return make_verifier(*args)

    previous = cv2.getNumThreads()
    try:
        cv2.setNumThreads(2)
        pipe._polish_verifier = spy
        result = pipe.match(sample.image0, sample.image1)
        assert seen == [1] and cv2.getNumThreads() == 2
        with pytest.raises(RuntimeError), pipeline._opencv_threads(1):
            assert cv2.getNumThreads() == 1
            raise RuntimeError
        assert cv2.getNumThreads() == 2
        with_pool = CrossModalPipeline(MatchingConfig(threads=2))
        pipeline_threads, pipeline._opencv_threads = pipeline._opencv_threads, lambda count: contextlib.nullcontext()
        try:
            full = with_pool.match(sample.image0, sample.image1)
        finally:
            pipeline._opencv_threads = pipeline_threads
        np.testing.assert_array_equal(result.homography.H, full.homography.H)
    finally:
        cv2.setNumThreads(previous)
