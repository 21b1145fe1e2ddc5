"""Dense correlation search: the FFT peak recovers a known shift and scale, the cell -> pixel map is
exact, turned-canvas corners are masked, and the fast pipeline finds a real rotated fit."""

import dataclasses

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher.canvas import rotated_canvases
from seafuse_fusion.matcher.data import load_pair
from seafuse_fusion.matcher.dense_search import (
    DenseSearchConfig,
    ShiftPeak,
    correlation_peaks,
    peak_to_canvas,
    valid_cells,
)
from seafuse_fusion.matcher.geometry import FitStatus, pck
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.shift_geometry import ShiftGeometries, fft_length, fft_size, resize_matrix
from tests.helpers import data_path, requires_data

INFRARED = data_path("srif/Optical-Infrared")
PAIR = 46  # development split; GT rotation -69 deg


def _smooth_random_map(channels: int, h: int, w: int, seed: int) -> torch.Tensor:
    """[C x h x w] unit-norm random field, smooth enough that bilinear resampling keeps it recognisable."""
    g = torch.Generator().manual_seed(seed)
    coarse = torch.randn(1, channels, h // 4, w // 4, generator=g)
    return F.normalize(F.interpolate(coarse, size=(h, w), mode="bicubic", align_corners=False)[0], dim=0)


def test_correlation_peak_recovers_the_shift_of_a_cropped_map():
    full = _smooth_random_map(32, 48, 64, seed=0)
    desc0 = full[:, 10:34, 7:47]  # image 0 = a window of image 1: cell (i, j) of 0 is (i + 10, j + 7) of 1
    decoy = _smooth_random_map(32, 48, 64, seed=1)
    desc1 = torch.stack([decoy, full])
    valid = torch.ones(2, 48, 64)
    peaks = correlation_peaks(
        desc0, desc1, valid, DenseSearchConfig(scales=(1.0,), components=0, hypotheses=2, min_overlap=0.25)
    )
    assert peaks[0].canvas == 1 and peaks[0].shift_cells == (7, 10)
    assert peaks[0].score > 0.9 > peaks[1].score  # the true shift: every overlapping cell agrees
    # PCA onto 16 of 32 axes keeps the peak
    (projected,) = correlation_peaks(
        desc0, desc1, valid, DenseSearchConfig(scales=(1.0,), components=16, hypotheses=1, min_overlap=0.25)
    )
    assert projected.canvas == 1 and projected.shift_cells == (7, 10)


def test_correlation_peak_picks_the_scale_of_a_rescaled_map():
    base = _smooth_random_map(16, 40, 40, seed=2)
    desc0 = base[:, 8:32, 8:32]
    small = F.interpolate(base[None], size=(32, 32), mode="bilinear", align_corners=False)  # canvas at 0.8x
    cfg = DenseSearchConfig(scales=(0.8, 1.0, 1.25), components=0, hypotheses=3, min_overlap=0.25)
    peaks = correlation_peaks(desc0, small, torch.ones(1, 32, 32), cfg)
    assert peaks[0].scale == 1.25  # resampling the 0.8x map by 1.25 restores image 0's scale
    assert peaks[0].shift_cells == (8, 8)


def test_overlap_below_min_overlap_is_never_a_peak():
    desc0 = _smooth_random_map(8, 16, 16, seed=3)
    desc1 = torch.zeros(1, 8, 16, 16)
    desc1[0, :, :4, :4] = desc0[:, 12:, 12:]  # only a 4 x 4 corner (1/16 of the cells) agrees
    cfg = DenseSearchConfig(scales=(1.0,), components=0, hypotheses=1, min_overlap=0.25)
    (peak,) = correlation_peaks(desc0, desc1, torch.ones(1, 16, 16), cfg)
    dx, dy = peak.shift_cells
    overlap = (16 - abs(dx)) * (16 - abs(dy))
    assert overlap >= 0.25 * 256 and peak.shift_cells != (-12, -12)


def _peak_keys(peaks: list[ShiftPeak]) -> list[tuple]:
    return [(p.score, p.canvas, p.scale, p.shift_cells) for p in peaks]


def test_kept_shift_geometries_give_the_peaks_of_a_fresh_search_bit_for_bit():
    """The overlap counts and skipped shifts kept between calls are keyed by the masks' content: equal masks
    in another tensor reuse them, other masks get their own, and every call returns the fresh search's peaks."""
    g = torch.Generator().manual_seed(7)
    desc0 = F.normalize(torch.randn(16, 12, 12, generator=g), dim=0)
    desc1 = F.normalize(torch.randn(4, 16, 14, 14, generator=g), dim=1)
    valid = (torch.rand(4, 14, 14, generator=g) > 0.3).float()
    cfg = DenseSearchConfig(scales=(0.8, 1.0, 1.25), components=8, hypotheses=12, min_overlap=0.25)
    geometries = ShiftGeometries(keep=4)
    fresh = _peak_keys(correlation_peaks(desc0, desc1, valid, cfg))
    assert _peak_keys(correlation_peaks(desc0, desc1, valid, cfg, geometries=geometries)) == fresh
    assert len(geometries._held) == 3  # one per scale
    again = correlation_peaks(desc0, desc1 * 1.0, valid.clone(), cfg, geometries=geometries)
    assert _peak_keys(again) == fresh and len(geometries._held) == 3  # same masks: reused
    other = torch.ones_like(valid)
    expected = _peak_keys(correlation_peaks(desc0, desc1, other, cfg))
    assert _peak_keys(correlation_peaks(desc0, desc1, other, cfg, geometries=geometries)) == expected
    assert expected != fresh and len(geometries._held) == 4  # the oldest two dropped for the new three
    assert _peak_keys(correlation_peaks(desc0, desc1, valid, cfg, geometries=geometries)) == fresh


def _brute_force_best_shift(desc0: torch.Tensor, desc1: torch.Tensor, valid1: torch.Tensor, min_overlap: float):
    """Best (score, (dx, dy)) of the linear correlation by explicit loops over every shift (components=0,
    scale 1: image 0's map centred, image 1's centred over its valid cells and masked)."""
    a = (desc0 - desc0.mean((1, 2), keepdim=True)).double().numpy()
    v = valid1.double().numpy()
    m = (desc1.double().numpy() - (desc1.double().numpy() * v).sum((1, 2), keepdims=True) / v.sum()) * v
    (_, h0, w0), (_, h1, w1) = a.shape, m.shape
    best = (-np.inf, None)
    for dy in range(-(h0 - 1), h1):
        for dx in range(-(w0 - 1), w1):
            r0, r1, c0, c1 = max(0, -dy), min(h0, h1 - dy), max(0, -dx), min(w0, w1 - dx)
            count = v[r0 + dy : r1 + dy, c0 + dx : c1 + dx].sum()
            if count < min_overlap * h0 * w0:
                continue
            num = (a[:, r0:r1, c0:c1] * m[:, r0 + dy : r1 + dy, c0 + dx : c1 + dx]).sum()
            best = max(best, (num / count, (dx, dy)), key=lambda b: b[0])
    return best


@pytest.mark.parametrize(
    ("shape0", "shape1", "seed"), [((16, 16), (12, 16), 0), ((9, 16), (20, 14), 1), ((16, 10), (11, 23), 2)]
)
def test_reduced_fft_size_gives_the_linear_correlation_at_every_admissible_shift(shape0, shape1, seed):
    """The circular correlation at `fft_size` (smaller than the full linear size) must not let an aliased
    shift win: random maps put their best shift near the low-overlap edge, where aliasing would show."""
    g = torch.Generator().manual_seed(seed)
    desc0 = F.normalize(torch.randn(6, *shape0, generator=g), dim=0)
    desc1 = F.normalize(torch.randn(1, 6, *shape1, generator=g), dim=1)
    valid1 = (torch.rand(1, *shape1, generator=g) > 0.2).float()
    cfg = DenseSearchConfig(scales=(1.0,), components=0, hypotheses=1, min_overlap=0.25)
    linear = [fft_length(n0 + n1 - 1) for n0, n1 in zip(shape0, shape1, strict=True)]
    assert list(fft_size(shape0, shape1, 0.25)) != linear  # the reduced size is what runs here
    (peak,) = correlation_peaks(desc0, desc1, valid1, cfg)
    score, shift = _brute_force_best_shift(desc0, desc1[0], valid1[0], cfg.min_overlap)
    assert peak.shift_cells == shift
    assert peak.score == pytest.approx(score, abs=1e-5)


def test_an_aliased_index_at_exactly_the_overlap_threshold_is_never_a_peak():
    """At fft_size 24 rows (image 0: 16 rows, image 1: 12) index 9 sums the linear shifts 9 (3 rows overlap)
    and -15 (1 row): 4 rows x 16 columns = the 64-cell threshold exactly. Both partial overlaps agree
    perfectly here, so only the admissible-shift mask keeps that sum from winning."""
    g = torch.Generator().manual_seed(5)
    desc0 = F.normalize(torch.randn(6, 16, 16, generator=g), dim=0)
    desc1 = F.normalize(torch.randn(1, 6, 12, 16, generator=g), dim=1)
    desc1[0, :, 9:12] = desc0[:, 0:3]  # shift +9: image-0 rows 0-2 on image-1 rows 9-11
    desc1[0, :, 0] = desc0[:, 15]  # shift -15: image-0 row 15 on image-1 row 0
    valid1 = torch.ones(1, 12, 16)
    assert fft_size((16, 16), (12, 16), 0.25)[0] == 24
    cfg = DenseSearchConfig(scales=(1.0,), components=0, hypotheses=1, min_overlap=0.25)
    (peak,) = correlation_peaks(desc0, desc1, valid1, cfg)
    score, shift = _brute_force_best_shift(desc0, desc1[0], valid1[0], cfg.min_overlap)
    assert peak.shift_cells == shift != (0, 9)
    assert peak.score == pytest.approx(score, abs=1e-5)


def test_fft_size_is_below_the_full_linear_size_for_the_node_maps():
    assert fft_size((32, 32), (40, 40), 0.25) == (64, 64)  # full linear size: 71 -> 72
    assert fft_size((32, 32), (26, 26), 0.25) == (54, 54)  # 57 -> 64 (3-smooth sizes)


@pytest.mark.parametrize(("size", "new_size"), [(32, 40), (32, 26), (18, 23), (29, 29), (7, 3)])
def test_resize_matrix_is_bilinear_interpolation(size, new_size):
    maps = torch.randn(5, 3, size, size + 3, generator=torch.Generator().manual_seed(size))
    expected = F.interpolate(maps, size=(new_size, new_size + 2), mode="bilinear", align_corners=False)
    resized = resize_matrix(size, new_size) @ maps @ resize_matrix(size + 3, new_size + 2).T
    assert torch.allclose(resized, expected, atol=1e-5)
    assert torch.allclose(resize_matrix(size, new_size).sum(1), torch.ones(new_size))  # weights sum to one


@pytest.mark.parametrize("scale", [0.8, 1.0, 1.25])
def test_peak_to_canvas_maps_cell_centres(scale):
    stride = 8
    peak = ShiftPeak(score=1.0, canvas=0, scale=scale, shift_cells=(3, -2))
    H = peak_to_canvas(peak, stride)
    for i, j in [(0, 0), (5, 7), (11, 2)]:
        centre0 = np.array([stride * j + (stride - 1) / 2, stride * i + (stride - 1) / 2, 1.0])
        # cell (i + dy, j + dx) of the rescaled map: its centre in rescaled-map px, then in canvas px
        u, v = j + 3, i - 2
        rescaled_px = np.array([stride * u + (stride - 1) / 2, stride * v + (stride - 1) / 2])
        canvas_px = (rescaled_px + 0.5) / scale - 0.5
        np.testing.assert_allclose((H @ centre0)[:2], canvas_px, atol=1e-9)


def test_valid_cells_mask_the_corners_a_turn_leaves_empty():
    image = np.zeros((64, 64), np.float32)
    canvases = rotated_canvases(image, (0.0, 45.0), "same")
    valid = valid_cells([back for _, _, back in canvases], (64, 64), 8)
    assert valid.shape == (2, 8, 8)
    assert bool(valid[0].all())  # 0 deg: every cell has content
    assert valid[1, 0, 0] == 0 and valid[1, 4, 4] == 1  # 45 deg: corner empty, centre full
    assert 0.4 < float(valid[1].mean()) < 0.75


class _ConstantScore:
    def score(self, H: np.ndarray) -> float:
        return 0.0


def test_dense_search_config_is_validated():
    for bad in (dict(scales=()), dict(scales=(8.0,)), dict(hypotheses=0), dict(min_overlap=0.0)):
        with pytest.raises(ConfigError):
            DenseSearchConfig(**bad).validate()
    with pytest.raises(ConfigError, match="search"):
        MatchingConfig(search="bogus").validate()
    with pytest.raises(ConfigError, match="verify"):
        cfg = MatchingConfig(search="dense")
        dataclasses.replace(cfg, verify=dataclasses.replace(cfg.verify, enabled=False)).validate()


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_fast_dense_search_finds_a_turned_real_pair():
    """The node default (dense search over every 10 deg, then the polish) on a real
    optical/infrared pair turned by -69 deg: without a right rotation hypothesis no fit lands."""
    sample = load_pair(INFRARED, PAIR)
    result = CrossModalPipeline(MatchingConfig()).match(sample.image0, sample.image1)
    assert result.homography.status == FitStatus.OK
    assert abs(((result.rotation_deg + 69.0 + 180.0) % 360.0) - 180.0) <= 15.0
    score = pck(result.homography.H, sample.H, size0=sample.image0.shape[1::-1], size1=sample.image1.shape[1::-1])
    assert (
        score["pck5"] > 90.0
    )  # measured 100 (71.25 with the attention refinement instead of the polish); a wrong rotation or scale scores about 0


@requires_data(f"srif/Optical-Infrared/gt_{PAIR}.txt")
def test_cell_masks_kept_between_calls_follow_the_image_size():
    """The dense search keeps the last image size's cell masks: after a pair of another size the result
    is that of a fresh pipeline, and the masks held are those of the new size."""
    sample = load_pair(INFRARED, PAIR)
    config = {"rotations": (0.0, 45.0, 300.0), "polish": dataclasses.replace(MatchingConfig().polish, max_evals=8)}
    fresh = CrossModalPipeline(MatchingConfig(**config)).match(sample.image0, sample.image1)
    pipe = CrossModalPipeline(MatchingConfig(**config))
    wide = cv2.resize(sample.image1, (sample.image1.shape[1], sample.image1.shape[0] // 2))
    pipe.match(sample.image0, wide)
    ((shape, angles),) = pipe._canvases._valid_cells
    assert angles == (0.0, 45.0, 300.0) and shape[0] < shape[1]
    again = pipe.match(sample.image0, sample.image1)
    ((shape, _),) = pipe._canvases._valid_cells
    assert shape[0] == shape[1]  # the square pair's masks replaced the wide ones
    np.testing.assert_array_equal(again.homography.H, fresh.homography.H)


@pytest.mark.parametrize("shape", [(64, 64), (48, 80)])
@pytest.mark.parametrize("deg", [0.0, 30.0, 90.0, 180.0, 270.0, 345.0])
def test_same_canvas_back_is_the_map_rotate_canvas_returns(shape, deg):
    from seafuse_fusion.matcher.canvas import rotate_canvas, same_canvas_back

    image = np.zeros(shape, np.float32)
    _, back = rotate_canvas(image, deg, keep_size=True)
    np.testing.assert_array_equal(same_canvas_back(shape, deg), back)
