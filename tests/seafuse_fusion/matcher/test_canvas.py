"""Canvases of image 1: the aligned canvas undoes a hypothesis, pixel centres kept across resizing."""

import cv2
import numpy as np
import pytest

from seafuse_fusion.matcher.canvas import aligned_canvas, pixel_scaling, rotation_deg


def similarity(deg: float, scale: float, tx: float, ty: float) -> np.ndarray:
    c, s = scale * np.cos(np.radians(deg)), scale * np.sin(np.radians(deg))
    return np.array([[c, -s, tx], [s, c, ty], [0.0, 0.0, 1.0]])


def test_pixel_scaling_keeps_pixel_centres():
    m = pixel_scaling(0.5, 0.25)
    # The centre of input pixel 1 (x) / 3 (y) lies at resized 0.25 / 0.375: s * (v + 0.5) - 0.5.
    np.testing.assert_allclose(m @ [1.0, 3.0, 1.0], [0.5 * 1.5 - 0.5, 0.25 * 3.5 - 0.5, 1.0])


@pytest.mark.parametrize("deg", [0.0, 20.0, 170.0, 275.0])
def test_rotation_deg_reads_the_angle_of_a_similarity(deg):
    assert rotation_deg(similarity(deg, 1.7, 5.0, -3.0)) == pytest.approx(deg % 360, abs=1e-9)


@pytest.mark.parametrize(("scale0", "scale1"), [((1.0, 1.0), (1.0, 1.0)), ((0.8, 0.8), (0.5, 0.5))])
def test_aligned_canvas_undoes_the_hypothesis(scale0, scale1):
    """Image 1 = image 0 turned by 25 deg, scaled 1.4x and shifted; under that H (input pixels) the
    aligned canvas of the resized image 1 shows resized image 0 again, and `back` maps onto image 1."""
    rng = np.random.default_rng(0)
    image0 = cv2.GaussianBlur(rng.random((120, 160)).astype(np.float32), (0, 0), 3.0)
    H = similarity(25.0, 1.4, 40.0, -10.0)
    image1 = cv2.warpPerspective(image0, H, (240, 200), flags=cv2.INTER_LINEAR)  # image-0 px -> image-1 px
    resize = lambda img, s: cv2.resize(img, None, fx=s[0], fy=s[1], interpolation=cv2.INTER_LINEAR)  # noqa: E731
    g0, g1 = resize(image0, scale0), resize(image1, scale1)
    canvas, back = aligned_canvas(g1, g0.shape, H, scale0, scale1)
    assert canvas.shape == g0.shape and canvas.dtype == g1.dtype
    inner = (slice(g0.shape[0] // 4, -g0.shape[0] // 4), slice(g0.shape[1] // 4, -g0.shape[1] // 4))
    error = np.abs(canvas[inner] - g0[inner]).mean() / g0[inner].std()
    assert error < 0.15, error
    # back: canvas pixel (= resized image-0 pixel) -> resized image-1 pixel of the same scene point
    x0, y0 = 50.0, 30.0
    expected = pixel_scaling(*scale1) @ H @ np.linalg.inv(pixel_scaling(*scale0)) @ [x0, y0, 1.0]
    np.testing.assert_allclose(back @ [x0, y0, 1.0], expected)
