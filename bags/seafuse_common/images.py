"""Compressed image decoding at the resolution a consumer needs (ROS-free: nodes, bag tools, benchmarks).

A JPEG decoded straight to 1/2, 1/4 or 1/8 of its size (libjpeg's scaled inverse DCT) costs a
fraction of a full decode followed by a resize; a network that reads 512 px wide images from a
2048 px camera needs no more.
"""

from __future__ import annotations

import cv2
import numpy as np

_REDUCED_COLOR = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
                  8: cv2.IMREAD_REDUCED_COLOR_8}  # fmt: skip
# Start-of-frame markers (baseline, extended, progressive, lossless...): they carry the image size.
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
_MAX_SEGMENTS = 256  # a JPEG header holds a few tens of segments; more means a malformed stream


def jpeg_size(data: np.ndarray) -> tuple[int, int] | None:
    """(width, height) read from a JPEG's start-of-frame header, or None when data is not a JPEG
    or the header is malformed. data: the file's bytes as a uint8 array."""
    if data.size < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return None
    pos = 2
    for _ in range(_MAX_SEGMENTS):
        if pos + 9 > data.size or data[pos] != 0xFF:
            return None
        marker = int(data[pos + 1])
        if marker in _SOF_MARKERS:
            height = int(data[pos + 5]) << 8 | int(data[pos + 6])
            width = int(data[pos + 7]) << 8 | int(data[pos + 8])
            return (width, height) if width and height else None
        pos += 2 + (int(data[pos + 2]) << 8 | int(data[pos + 3]))
    return None


def reduction_for(size: tuple[int, int], min_size: tuple[int, int]) -> int:
    """The largest JPEG scale-down factor (1, 2, 4 or 8) that keeps both sides of size (w, h) at or
    above min_size (w, h)."""
    factor = 1
    for candidate in (2, 4, 8):
        if -(-size[0] // candidate) >= min_size[0] and -(-size[1] // candidate) >= min_size[1]:
            factor = candidate
    return factor


def decode_image(data: np.ndarray, *, min_size: tuple[int, int] | None = None) -> np.ndarray | None:
    """Encoded image bytes (uint8 array) -> ndarray as OpenCV decodes it (BGR order for colour), or
    None when OpenCV cannot decode them.

    Args:
        data: the file's bytes (JPEG, PNG or any format OpenCV reads).
        min_size: (width, height) the consumer needs; a JPEG is then decoded at the smallest 1/2^k
            scale whose sides are at least these (full size when the image is smaller), always as
            3-channel BGR. None: full size, the stored channels (IMREAD_UNCHANGED).
    """
    if min_size is None:
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    size = jpeg_size(data)
    factor = 1 if size is None else reduction_for(size, min_size)
    return cv2.imdecode(data, _REDUCED_COLOR[factor])
