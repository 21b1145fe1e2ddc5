"""Dense CFOG verification: the right hypothesis outscores wrong ones across a modality change."""

import cv2
import numpy as np
import pytest

from seafuse_common.config import ConfigError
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


def test_cfog_in_pixel_blocks_equals_the_channels_of_the_whole_image():
    """The orientation products run in blocks of CFOG_BLOCK pixels (cache): the same channels as the
    formula on the whole image, here with a last block that is not full (191 x 173 px = 4 blocks + 286)."""
    from seafuse_fusion.matcher.verify import CFOG_BLOCK

    gray = cv2.resize(_scene(4), (173, 191)).astype(np.float32) / 255
    assert gray.size % CFOG_BLOCK and gray.size > 4 * CFOG_BLOCK
    grad = np.stack([cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)])
    theta = np.arange(9) * np.pi / 9
    raw = np.abs(np.einsum("kd,dhw->khw", np.stack([np.cos(theta), np.sin(theta)], 1), grad))
    mixed = 0.5 * raw + 0.25 * np.roll(raw, 1, axis=0) + 0.25 * np.roll(raw, -1, axis=0)
    blurred = np.stack([cv2.GaussianBlur(plane.astype(np.float32), (0, 0), 2.0) for plane in mixed])
    expected = blurred / (np.linalg.norm(blurred, axis=0) + 1e-3)
    np.testing.assert_allclose(cfog(gray, sigma_px=2.0, bins=9), expected, atol=1e-5)


def test_true_hypothesis_outscores_wrong_ones_across_modalities():
    image0 = _scene(1)
    A = cv2.getRotationMatrix2D((96, 96), -35.0, 1.0)
    A[:, 2] += [6.0, -4.0]
    image1 = _other_modality(image0, A)
    verifier = DenseVerifier(image0, image1, VerifyConfig(side=96, harmonics=0))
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


def _reference_cfog(gray: np.ndarray, sigma_px: float, bins: int) -> np.ndarray:
    """CFOG written out channel by channel (the definition the verifier's matrix form must equal)."""
    gx, gy = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    theta = np.arange(bins) * np.pi / bins
    channels = np.stack([cv2.GaussianBlur(np.abs(gx * np.cos(t) + gy * np.sin(t)), (0, 0), sigma_px) for t in theta])
    channels = 0.25 * np.roll(channels, 1, 0) + 0.5 * channels + 0.25 * np.roll(channels, -1, 0)
    return channels / (np.linalg.norm(channels, axis=0, keepdims=True) + 1e-3)


def test_score_equals_the_explicit_masked_zncc():
    image0 = _scene(2)
    A = cv2.getRotationMatrix2D((96, 96), 20.0, 1.1)
    image1 = _other_modality(image0, A)
    config = VerifyConfig(side=96, sigma_px=1.5, harmonics=0)
    verifier = DenseVerifier(image0, image1, config)
    small0 = cv2.resize(image0.astype(np.float32) / 255, (96, 96), interpolation=cv2.INTER_AREA)
    np.testing.assert_allclose(cfog(small0, sigma_px=1.5, bins=9), _reference_cfog(small0, 1.5, 9), atol=1e-5)
    scale = np.diag([2.0, 2.0, 1.0])  # 96 px score image -> 192 px image 0
    for H in (to_homography(A), to_homography(A) @ np.array([[1, 0, 9.0], [0, 1, -5.0], [0, 0, 1]])):
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        warped = cv2.warpPerspective(image1.astype(np.float32) / 255, H @ scale, (96, 96), flags=flags)
        nearest = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
        mask = cv2.warpPerspective(np.ones((192, 192), np.float32), H @ scale, (96, 96), flags=nearest)
        mask = cv2.erode(mask, np.ones((5, 5), np.uint8))
        a, b = _reference_cfog(small0, 1.5, 9) * mask, _reference_cfog(warped, 1.5, 9) * mask
        a, b = (
            a - a.sum((1, 2), keepdims=True) / mask.sum() * mask,
            b - b.sum((1, 2), keepdims=True) / mask.sum() * mask,
        )
        expected = (a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum())
        assert abs(verifier.score(H) - expected) < 1e-5, (verifier.score(H), expected)


def test_all_harmonics_are_an_orthonormal_change_of_the_channel_basis():
    """harmonics = (bins - 1) / 2 keeps every Fourier component: per-pixel dot products and norms of the
    9 channels are unchanged, so the score is too (up to float rounding)."""
    gray = _scene(5).astype(np.float32) / 255
    channels = cfog(gray, sigma_px=1.5, bins=9)
    fourier = cfog(gray, sigma_px=1.5, bins=9, harmonics=4)
    assert fourier.shape == channels.shape
    shifted = np.roll(gray, 3, axis=1)
    dots = np.einsum("khw,khw->hw", channels, cfog(shifted, sigma_px=1.5, bins=9))
    np.testing.assert_allclose(np.einsum("khw,khw->hw", fourier, cfog(shifted, sigma_px=1.5, bins=9, harmonics=4)),
                               dots, atol=1e-5)  # fmt: skip
    assert not np.allclose(fourier, channels, atol=1e-3)  # another basis, not the same planes


@pytest.mark.parametrize("harmonics, tolerance", [(4, 1e-5), (2, 2e-4)])
def test_score_on_fewer_harmonics_stays_the_channel_score(harmonics, tolerance):
    """2 harmonics (5 planes, the node default) move the score by far less than a wrong fit's drop; 1 more
    than that: the truncation error grows with each harmonic dropped."""
    image0 = _scene(6)
    A = cv2.getRotationMatrix2D((96, 96), 25.0, 0.95)
    image1 = _other_modality(image0, A)
    full = DenseVerifier(image0, image1, VerifyConfig(side=96, sigma_px=1.5, harmonics=0))
    fewer = DenseVerifier(image0, image1, VerifyConfig(side=96, sigma_px=1.5, harmonics=harmonics))
    one = DenseVerifier(image0, image1, VerifyConfig(side=96, sigma_px=1.5, harmonics=1))
    fits = [to_homography(A) @ np.array([[1, 0, dx], [0, 1, dy], [0, 0, 1.0]]) for dx, dy in ((0, 0), (2, -1), (7, 4))]
    errors = [abs(fewer.score(H) - full.score(H)) for H in fits]
    assert max(errors) < tolerance, errors
    assert max(abs(one.score(H) - full.score(H)) for H in fits) > max(errors)
    assert full.score(fits[0]) > full.score(fits[2]) + 0.05 and fewer.score(fits[0]) > fewer.score(fits[2]) + 0.05


def test_harmonics_must_fit_the_bins():
    VerifyConfig(bins=9, harmonics=4).validate()
    for harmonics in (-1, 5):
        with pytest.raises(ConfigError, match="harmonics"):
            VerifyConfig(bins=9, harmonics=harmonics).validate()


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
