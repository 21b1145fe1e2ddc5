"""Arrays from rosbags-decoded messages: images with row padding and every supported encoding."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from seafuse_bags.decoded import image_array


def padded_image(pixels: np.ndarray, encoding: str, pad: int = 6) -> SimpleNamespace:
    """A decoded-Image-like message whose rows carry `pad` bytes of padding (step > width * bpp)."""
    h, w = pixels.shape[:2]
    rows = pixels.reshape(h, -1).view(np.uint8)
    data = np.concatenate([rows, np.full((h, pad), 0xAB, np.uint8)], axis=1)
    return SimpleNamespace(encoding=encoding, width=w, height=h, step=rows.shape[1] + pad, data=data.reshape(-1))


@pytest.mark.parametrize(
    "encoding, dtype, channels",
    [("rgb8", np.uint8, 3), ("mono8", np.uint8, 1), ("mono16", np.uint16, 1), ("32FC1", np.float32, 1)],
)
def test_image_array_honours_step_and_dtype(encoding, dtype, channels):
    rng = np.random.default_rng(1)
    shape = (5, 7, channels) if channels > 1 else (5, 7)
    pixels = (rng.random(shape) * 200).astype(dtype)
    out = image_array(padded_image(pixels, encoding))
    assert out.dtype == dtype and out.shape == shape
    np.testing.assert_array_equal(out, pixels)
    assert out.flags.writeable  # a copy: torch.from_numpy must not see the read-only buffer


def test_bgr_and_bgra_come_back_as_rgb():
    rgb = np.random.default_rng(2).integers(0, 255, (4, 3, 3), dtype=np.uint8)
    np.testing.assert_array_equal(image_array(padded_image(rgb[:, :, ::-1].copy(), "bgr8")), rgb)
    bgra = np.concatenate([rgb[:, :, ::-1], np.full((4, 3, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_array(padded_image(bgra, "bgra8")), rgb)
