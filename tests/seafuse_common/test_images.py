"""Compressed image decoding at the consumer's resolution: header size, scale choice, decoded shapes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from seafuse_common.images import decode_image, jpeg_size, reduction_for


def encoded(ext: str, shape=(618, 2048, 3), **params) -> np.ndarray:
    rng = np.random.default_rng(0)
    image = cv2.GaussianBlur(rng.integers(0, 255, shape, dtype=np.uint8), (9, 9), 3)
    flags = [cv2.IMWRITE_JPEG_PROGRESSIVE, 1] if params.get("progressive") else []
    return cv2.imencode(ext, image, flags)[1].ravel()


@pytest.mark.parametrize("progressive", [False, True])
def test_jpeg_size_reads_the_frame_header(progressive):
    assert jpeg_size(encoded(".jpg", progressive=progressive)) == (2048, 618)
    assert jpeg_size(encoded(".jpg", shape=(37, 53))) == (53, 37)


@pytest.mark.parametrize("data", [encoded(".png"), np.zeros(0, np.uint8), np.frombuffer(b"\xff\xd8\xff", np.uint8),
                                  np.frombuffer(b"\xff\xd8\xff\xe0\x00\x02" * 300, np.uint8)])  # fmt: skip
def test_jpeg_size_is_none_for_other_or_malformed_data(data):
    assert jpeg_size(data) is None


def test_reduction_keeps_both_sides_covered():
    assert reduction_for((2048, 618), (512, 152)) == 4  # 512 x 155
    assert reduction_for((2048, 618), (512, 160)) == 2  # 1/4 would give 155 rows
    assert reduction_for((2048, 618), (256, 64)) == 8
    assert reduction_for((640, 480), (1280, 960)) == 1


def test_decode_at_the_covering_scale():
    jpeg = encoded(".jpg")
    assert decode_image(jpeg).shape == (618, 2048, 3)
    assert decode_image(jpeg, min_size=(512, 152)).shape == (155, 512, 3)
    assert decode_image(jpeg, min_size=(4096, 4096)).shape == (618, 2048, 3)
    grey = encoded(".jpg", shape=(64, 96))
    assert decode_image(grey).shape == (64, 96)  # the stored channels
    assert decode_image(grey, min_size=(48, 32)).shape == (32, 48, 3)  # always colour at a requested size
    assert decode_image(encoded(".png", shape=(64, 96, 3)), min_size=(48, 32)).shape == (64, 96, 3)
    assert decode_image(np.frombuffer(b"not an image", np.uint8), min_size=(8, 8)) is None
