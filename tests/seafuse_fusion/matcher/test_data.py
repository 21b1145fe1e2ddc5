"""Grey conversion and processing size of the matcher's inputs (data.to_gray, data.resize_to_side)."""

import numpy as np
import pytest

from seafuse_fusion.matcher.data import resize_to_side, to_gray


@pytest.mark.parametrize("channels", [3, 4])
def test_colour_to_gray_is_the_channel_mean_bit_for_bit(channels):
    """The three-term sum is the float32 mean over the first three channels exactly (alpha ignored)."""
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (37, 53, channels), dtype=np.uint8)
    expected = image[..., :3].astype(np.float32).mean(axis=2) / 255.0
    gray = to_gray(image)
    assert gray.dtype == np.float32 and gray.shape == (37, 53)
    np.testing.assert_array_equal(gray, expected)


def test_sixteen_bit_colour_is_stretched_between_its_percentiles():
    rng = np.random.default_rng(1)
    image = rng.integers(0, 65536, (40, 30, 3), dtype=np.uint16)
    gray = to_gray(image)
    mean = image.astype(np.float32).mean(axis=2)
    lo, hi = np.percentile(mean, [1, 99])
    np.testing.assert_allclose(gray, np.clip((mean - lo) / (hi - lo), 0, 1), atol=1e-6)
    assert gray.min() == 0.0 and gray.max() == 1.0


@pytest.mark.parametrize(
    ("shape", "expected"), [((512, 512), (256, 256)), ((288, 512), (144, 256)), ((100, 37), (256, 96))]
)
def test_resize_to_side_gives_the_processing_size_in_multiples_of_16(shape, expected):
    gray = np.random.default_rng(0).random(shape).astype(np.float32)
    assert resize_to_side(gray, 256).shape == expected
