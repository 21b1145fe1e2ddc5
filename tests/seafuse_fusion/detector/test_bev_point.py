"""BEV-Point encoder against hand-computed grids (paper 003 Sec. 3.2)."""

import numpy as np
import pytest

from seafuse_fusion.detector.bev_point import encode, gaussian_kernel, grid_indices, normalize, rasterize
from seafuse_fusion.detector.config import BevPointConfig

CFG = BevPointConfig(range_m=8.0, size=16)  # 1 m cells, centre cell index 8


def test_kernel_values():
    k = gaussian_kernel(5, 1.5)
    assert k.shape == (5, 5)
    assert k[2, 2] == 1.0
    assert k[2, 3] == pytest.approx(np.exp(-1 / 4.5))
    assert k[0, 0] == pytest.approx(np.exp(-8 / 4.5))


def test_grid_orientation_forward_up_left_left():
    rows, cols, inside = grid_indices(np.array([[0.5, 0.5], [3.2, 0.0], [0.0, -2.5], [9.0, 0.0]]), CFG)
    # row = floor(S/2 - x/r), col = floor(S/2 - y/r)
    assert rows.tolist()[:3] == [7, 4, 8]
    assert cols.tolist()[:3] == [7, 8, 10]
    assert inside.tolist() == [True, True, True, False]


def test_single_point_diffuses_a_gaussian():
    g = rasterize(np.array([[0.5, 0.5, 2.0, -3.0, 7.0]]), CFG)
    k = gaussian_kernel(5, 1.5)
    expected = np.zeros((16, 16))
    expected[5:10, 5:10] = k
    np.testing.assert_allclose(g[1], expected)  # density
    np.testing.assert_allclose(g[0], 2.0 * expected)  # height z
    np.testing.assert_allclose(g[2], 3.0 * expected)  # |doppler|


def test_two_points_accumulate_and_rcs_channel():
    pts = np.array([[0.5, 0.5, 1.0, 0.0, 4.0], [0.5, -0.5, 3.0, 0.0, 2.0]])  # cells (7, 7) and (7, 8)
    g = rasterize(pts, BevPointConfig(range_m=8.0, size=16, value_channel="rcs"))
    w1 = np.exp(-1 / 4.5)
    assert g[1, 7, 7] == pytest.approx(1 + w1)
    assert g[0, 7, 8] == pytest.approx(1.0 * w1 + 3.0)
    assert g[2, 7, 7] == pytest.approx(4.0 + 2.0 * w1)


def test_both_value_channels_stack_doppler_then_rcs():
    pts = np.array([[0.5, 0.5, 1.0, -2.0, 4.0], [3.5, -0.5, 3.0, 1.5, -9.0]])
    both = rasterize(pts, BevPointConfig(range_m=8.0, size=16, value_channel="both"))
    doppler = rasterize(pts, CFG)
    rcs = rasterize(pts, BevPointConfig(range_m=8.0, size=16, value_channel="rcs"))
    assert both.shape == (4, 16, 16) and BevPointConfig(value_channel="both").channels == 4
    np.testing.assert_array_equal(both[:3], doppler)
    np.testing.assert_array_equal(both[3], rcs[2])
    assert both[3, 7, 7] == pytest.approx(4.0) and both[3, 4, 8] == pytest.approx(-9.0)
    # An rcs that is not finite drops the point when the rcs is diffused, not otherwise.
    bad = np.vstack([pts, [[0.5, 0.5, 1.0, 0.0, np.nan]]])
    np.testing.assert_array_equal(rasterize(bad, BevPointConfig(range_m=8.0, size=16, value_channel="both")), both)
    assert rasterize(bad, CFG)[1, 7, 7] == pytest.approx(doppler[1, 7, 7] + 1.0)
    assert encode(pts, BevPointConfig(range_m=8.0, size=16, value_channel="both")).shape == (4, 16, 16)


def test_edge_points_lose_the_outside_part():
    g = rasterize(np.array([[7.9, 7.9, 1.0, 0.0, 0.0]]), CFG)  # cell (0, 0)
    assert g[1].sum() == pytest.approx(gaussian_kernel(5, 1.5)[2:, 2:].sum())


def test_percentile_clip_normalisation():
    grids = np.zeros((3, 16, 16))
    vals = np.arange(1, 101, dtype=float)  # 100 occupied cells, values 1..100
    for ch in range(3):
        grids[ch].flat[:100] = vals
    out = normalize(grids, CFG)
    lo, hi = np.percentile(vals, [2, 98])
    np.testing.assert_allclose(out[1].flat[:100], np.clip((vals - lo) / (hi - lo), 0, 1), rtol=1e-6)
    assert out[1].flat[0] == 0.0 and out[1].flat[99] == 1.0
    assert (out[:, 7:, :] == 0).all()  # empty cells stay 0


def test_empty_and_nan_inputs():
    assert not encode(np.zeros((0, 5)), CFG).any()
    with_nan = encode(np.array([[0.5, 0.5, 1.0, 1.0, 1.0], [np.nan, 0.0, 0.0, 0.0, 0.0]]), CFG)
    alone = encode(np.array([[0.5, 0.5, 1.0, 1.0, 1.0]]), CFG)
    np.testing.assert_array_equal(with_nan, alone)
    assert with_nan.shape == (3, 16, 16) and with_nan.max() <= 1.0 and with_nan.min() >= 0.0
