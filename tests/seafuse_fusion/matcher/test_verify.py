"""Dense CFOG verification: the right hypothesis outscores wrong ones across a modality change."""

import cv2
import numpy as np
import pytest

from seafuse_bags.config import ConfigError
from seafuse_fusion.matcher.canvas import rotate_canvas
from seafuse_fusion.matcher.geometry import to_homography
from seafuse_fusion.matcher.verify import DenseVerifier, VerifyConfig, cfog


def _scene(seed: int = 0, size: int = 192) -> np.ndarray:
    """Blocky random texture (edges in every direction), uint8 [size x size]."""
    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.uniform(0, 255, (12, 12)).astype(np.float32), (size, size), interpolation=cv2.INTER_NEAREST)
    for _ in range(12):
        centre = tuple(int(v) for v in rng.integers(20, size - 20, 2))
        cv2.circle(img, centre, int(rng.integers(6, 25)), float(rng.uniform(0, 255)), -1)
    return img.astype(np.uint8)


def _other_modality(image: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Image warped by the 2x3 affine A, contrast inverted and gamma-remapped (a new modality)."""
    warped = cv2.warpAffine(image, A, image.shape[::-1], flags=cv2.INTER_LINEAR, borderValue=0)
    return (255 * (1 - warped / 255.0) ** 2.2).astype(np.uint8)


def test_cfog_is_sign_free_and_unit_norm():
    gray = _scene().astype(np.float32) / 255
    a, b = cfog(gray, sigma_px=1.5, bins=9), cfog(1 - gray, sigma_px=1.5, bins=9)
    assert a.shape == (9, *gray.shape)
    np.testing.assert_allclose(a, b, atol=1e-5)  # contrast inversion: same channels
    norms = np.linalg.norm(a, axis=0)
    assert norms.max() < 1.0 + 1e-5 and np.median(norms) > 0.9


def test_true_hypothesis_outscores_wrong_ones_across_modalities():
    image0 = _scene(1)
    A = cv2.getRotationMatrix2D((96, 96), -35.0, 1.0)
    A[:, 2] += [6.0, -4.0]
    image1 = _other_modality(image0, A)
    verifier = DenseVerifier(image0, image1, VerifyConfig(side=96))
    true = verifier.score(to_homography(A))
    assert true > 0.5
    wrong = [to_homography(cv2.getRotationMatrix2D((96, 96), -35.0 + d, 1.0)) for d in (-30, -15, 15, 30, 180)]
    shifted = to_homography(A) @ np.array([[1, 0, 12.0], [0, 1, 0], [0, 0, 1]])
    scores = [verifier.score(H) for H in [*wrong, shifted]]
    assert max(scores) < true - 0.2, (true, scores)
    far = np.array([[1, 0, 180.0], [0, 1, 0], [0, 0, 1]])  # 6 % of image 0 overlaps image 1
    assert verifier.score(far) == -1.0
    with pytest.raises(ConfigError):
        VerifyConfig(min_overlap=0.0).validate()


@pytest.mark.parametrize("keep_size", [False, True])
@pytest.mark.parametrize("deg", [30.0, 90.0, 200.0])
def test_rotate_canvas_maps_rotated_pixels_back(deg, keep_size):
    img = np.zeros((48, 80), np.float32)
    img[20, 50] = 1.0
    rotated, back = rotate_canvas(img, deg, keep_size=keep_size)
    if keep_size:  # the input's own canvas, corners cut: the centre stays the centre
        assert rotated.shape == img.shape
        np.testing.assert_allclose(back @ [39.5, 23.5, 1.0], [39.5, 23.5, 1.0], atol=1e-6)
    else:
        assert rotated.shape[0] % 16 == 0 or deg % 90 == 0
    y, x = np.unravel_index(np.argmax(rotated), rotated.shape)
    src = back @ [x, y, 1.0]
    assert np.hypot(src[0] - 50, src[1] - 20) < 1.0
