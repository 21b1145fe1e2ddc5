"""Canvases of image 1 for the search: in-plane rotations (exact or interpolated, on a fitted or on
its own canvas) and the alignment of image 1 onto image 0 by a hypothesis (refinement).

Every canvas comes with `back`, the [3 x 3] map from canvas pixels to the resized image 1, so the
matches found on it are mapped back before fitting.
"""

from __future__ import annotations

import cv2
import numpy as np


def rot90_matrix(k: int, width: int, height: int) -> np.ndarray:
    """[3 x 3] mapping pixels of np.rot90(img, k) (img is height x width) back to pixels of img."""
    k %= 4
    if k == 0:
        return np.eye(3)
    if k == 1:  # new(x, y) = old(W-1-y, x)
        return np.array([[0, -1, width - 1], [1, 0, 0], [0, 0, 1.0]])
    if k == 2:
        return np.array([[-1, 0, width - 1], [0, -1, height - 1], [0, 0, 1.0]])
    return np.array([[0, 1, 0], [-1, 0, height - 1], [0, 0, 1.0]])


def _exact_quarter_turns(shape: tuple[int, int], deg: float, *, keep_size: bool) -> int | None:
    """k when turning an (h, w) image by deg is the exact pixel rotation np.rot90(img, k) on the canvas
    `rotate_canvas` makes (a same-size canvas of a non-square image only for half turns), else None."""
    h, w = shape
    if float(deg) % 90 == 0 and (not keep_size or h == w or round(deg / 90) % 2 == 0):
        return round(deg / 90) % 4
    return None


def rotate_canvas(gray: np.ndarray, deg: float, *, keep_size: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Rotate [h x w] counter-clockwise by deg -> (rotated image, [3 x 3] rotated px -> input px).

    Multiples of 90 deg are exact pixel rotations (np.rot90); other angles rotate about the centre
    onto the smallest canvas (sides rounded up to multiples of 16) that holds the whole image. With
    keep_size the canvas is the input's own h x w (corners cut): a rotation about the centre then
    leaves the content where it was in normalised coordinates, as the matcher's position prior expects,
    where a fitted canvas of another aspect ratio (a 16:9 image turned by 90 deg) moves it.
    """
    h, w = gray.shape
    k = _exact_quarter_turns(gray.shape, deg, keep_size=keep_size)
    if k is not None:
        return np.ascontiguousarray(np.rot90(gray, k)), rot90_matrix(k, w, h)
    c, s = np.abs(cv2.getRotationMatrix2D((0.0, 0.0), float(deg), 1.0)[0, :2])  # OpenCV's cos, sin
    size = (w, h) if keep_size else tuple(int(np.ceil(v / 16) * 16) for v in (w * c + h * s, w * s + h * c))
    return _rotated_onto(gray, deg, size)


def _rotated_onto(gray: np.ndarray, deg: float, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """[h x w] rotated counter-clockwise by deg about its centre onto a canvas of size (w', h'), centres
    aligned -> (rotated image, [3 x 3] rotated px -> input px)."""
    h, w = gray.shape
    fwd = cv2.getRotationMatrix2D((w / 2 - 0.5, h / 2 - 0.5), float(deg), 1.0)
    fwd[:, 2] += [size[0] / 2 - w / 2, size[1] / 2 - h / 2]
    rotated = cv2.warpAffine(gray, fwd, size, flags=cv2.INTER_LINEAR, borderValue=0)
    return rotated, np.linalg.inv(np.vstack([fwd, [0.0, 0.0, 1.0]]))


def same_canvas_back(shape: tuple[int, int], deg: float) -> np.ndarray:
    """The [3 x 3] rotated px -> input px map that `rotate_canvas(gray, deg, keep_size=True)` returns for
    an image of shape (h, w), without rotating any pixels."""
    h, w = shape
    k = _exact_quarter_turns(shape, deg, keep_size=True)
    if k is not None:
        return rot90_matrix(k, w, h)
    fwd = cv2.getRotationMatrix2D((w / 2 - 0.5, h / 2 - 0.5), float(deg), 1.0)
    return np.linalg.inv(np.vstack([fwd, [0.0, 0.0, 1.0]]))


def rotated_canvases(gray: np.ndarray, rotations, canvas: str) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(deg, rotated image, rotated px -> input px) per rotation and per canvas kind of `rotation_canvas`."""
    sizes = {"fit": (False,), "same": (True,), "both": (False, True)}[canvas]
    out = []
    for deg in rotations:
        for keep in sizes:
            image, back = rotate_canvas(gray, deg, keep_size=keep)
            if keep and len(sizes) > 1 and np.array_equal(back, out[-1][2]):
                continue  # an exact pixel rotation that is the same on both canvases
            out.append((float(deg), image, back))
    return out


def pixel_scaling(sx: float, sy: float) -> np.ndarray:
    """[3 x 3] input pixels -> resized pixels for the scales (sx, sy), pixel centres kept
    (resized = s * (input + 0.5) - 0.5, as `CrossModalPipeline` maps them back)."""
    return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])


def rotation_deg(H: np.ndarray) -> float:
    """In-plane rotation of a similarity-like [3 x 3] map, degrees in [0, 360) (the canvas angle that
    undoes it, as `rotate_canvas` counts it)."""
    return float(np.degrees(np.arctan2(H[1, 0], H[0, 0]))) % 360.0


def aligned_canvas(
    gray1: np.ndarray, shape0: tuple[int, int], H: np.ndarray, scale0, scale1
) -> tuple[np.ndarray, np.ndarray]:
    """Resized image 1 warped onto resized image 0's frame [h0 x w0] by a hypothesis H (input pixels
    of image 0 -> image 1) -> (canvas, [3 x 3] canvas px -> resized image-1 px).

    Why: the attention matcher's position prior expects the same content at the same normalised place
    in both images; under a right hypothesis the aligned canvas is exactly that (rotation, scale and
    shift undone), so matching it again recovers a precise fit where the search grid (15 deg, scale 1)
    left a coarse one. A wrong hypothesis gives other fits, ranked by the same dense score.
    """
    back = pixel_scaling(*scale1) @ np.asarray(H, np.float64) @ np.linalg.inv(pixel_scaling(*scale0))
    h0, w0 = shape0
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    return cv2.warpPerspective(gray1, back, (w0, h0), flags=flags, borderValue=0), back
