"""Data: the SRIF pairs layout, grey-image preprocessing, random homographies and cross-modal
appearance augmentation for self-supervised training pairs with exact ground truth."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .geometry import to_homography

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")


@dataclass
class PairSample:
    """One image pair with its ground-truth homography image0 -> image1."""

    index: int
    image0: np.ndarray
    image1: np.ndarray
    H: np.ndarray


def to_gray(image: np.ndarray) -> np.ndarray:
    """Any [H x W] / [H x W x C] uint8/uint16/float image -> float32 [H x W] in [0, 1]."""
    img = np.asarray(image)
    if img.ndim == 3:
        if img.shape[2] >= 3:  # the channel mean as mean(axis=2) sums it, without its slow 3-long reduction
            rgb = img[..., :3].astype(np.float32)
            img = (rgb[..., 0] + rgb[..., 1] + rgb[..., 2]) / np.float32(3)
        else:
            img = img[..., 0]
    img = img.astype(np.float32)
    if image.dtype == np.uint16 or img.max(initial=0) > 255:
        lo, hi = np.percentile(img, [1, 99]) if img.size else (0, 1)
        return np.clip((img - lo) / max(hi - lo, 1e-6), 0, 1).astype(np.float32)  # 16-bit ambient: robust stretch
    return img / 255.0 if image.dtype == np.uint8 or img.max(initial=0) > 1.0 else img


def resize_to_side(gray: np.ndarray, side: int) -> np.ndarray:
    """Grey image [h x w] resized so that its longer side is about `side`, both sides multiples of 16 (area
    interpolation when shrinking): the matcher's processing size."""
    h, w = gray.shape
    s = side / max(h, w)
    size = (max(16, round(w * s / 16) * 16), max(16, round(h * s / 16) * 16))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def normalize(gray: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Zero-mean unit-std standardisation (over `valid` pixels): removes global gain/offset
    differences between modalities. Invalid pixels become 0."""
    vals = gray[valid] if valid is not None else gray
    if vals.size == 0:
        return np.zeros_like(gray, dtype=np.float32)
    out = (gray - vals.mean()) / (vals.std() + 1e-6)
    return (out * valid if valid is not None else out).astype(np.float32)


def _find(folder: Path, stem: str) -> Path | None:
    for suffix in IMAGE_SUFFIXES:
        path = folder / f"{stem}{suffix}"
        if path.exists():
            return path
    return None


def pair_indices(folder: str | Path) -> list[int]:
    """Indices i with pair{i}_1.*, pair{i}_2.* and gt_{i}.txt present, sorted."""
    folder = Path(folder)
    found = {int(m.group(1)) for p in folder.glob("gt_*.txt") if (m := re.fullmatch(r"gt_(\d+)\.txt", p.name))}
    return sorted(i for i in found if _find(folder, f"pair{i}_1") and _find(folder, f"pair{i}_2"))


def load_pair(folder: str | Path, index: int) -> PairSample:
    """Read pair{i}_1 / pair{i}_2 (as stored, colour in RGB order) and gt_{i}.txt (2x3 or 3x3)."""
    folder = Path(folder)
    imgs = []
    for k in (1, 2):
        path = _find(folder, f"pair{index}_{k}")
        if path is None:
            raise FileNotFoundError(f"{folder}/pair{index}_{k}.*")
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise OSError(f"cannot decode {path}")
        imgs.append(img[..., ::-1].copy() if img.ndim == 3 else img)
    values = np.loadtxt(folder / f"gt_{index}.txt", dtype=np.float64).reshape(-1)
    H = to_homography(values.reshape(2, 3) if values.size == 6 else values.reshape(3, 3))
    return PairSample(index, imgs[0], imgs[1], H)


# -- augmentation --------------------------------------------------------------------------------
def random_homography(
    rng: np.random.Generator,
    size: tuple[int, int],
    *,
    max_rot_deg: float,
    scale_range: tuple[float, float],
    perspective: float = 0.0008,
    max_shift: float = 0.15,
) -> np.ndarray:
    """A homography about the centre of a (w, h) image: rotation, isotropic scale, shift, perspective."""
    w, h = size
    c = np.array([[1, 0, -w / 2], [0, 1, -h / 2], [0, 0, 1.0]])
    ang = np.deg2rad(rng.uniform(-max_rot_deg, max_rot_deg))
    s = np.exp(rng.uniform(np.log(scale_range[0]), np.log(scale_range[1])))
    rot = np.array([[s * np.cos(ang), -s * np.sin(ang), 0], [s * np.sin(ang), s * np.cos(ang), 0], [0, 0, 1.0]])
    rot[2, :2] = rng.uniform(-perspective, perspective, 2) * 256.0 / max(w, h)
    t = np.array([[1, 0, w / 2 + rng.uniform(-max_shift, max_shift) * w], [0, 1, h / 2 + rng.uniform(-max_shift, max_shift) * h], [0, 0, 1.0]])  # fmt: skip
    return t @ rot @ c


def appearance(rng: np.random.Generator, gray: np.ndarray, *, strong: bool) -> np.ndarray:
    """Photometric / cross-modal appearance change of a [0, 1] grey image: gamma, contrast inversion,
    non-monotonic intensity remapping, blur, noise. `strong` also remaps intensities like a new modality."""
    img = (np.clip(gray, 0, 1) ** np.exp(rng.uniform(-0.7, 0.7))).astype(np.float32)
    if strong:
        if rng.random() < 0.4:
            img = 1.0 - img
        if rng.random() < 0.4:  # a random smooth, possibly non-monotonic, transfer curve
            knots = rng.uniform(0, 1, 5)
            img = np.interp(img, np.linspace(0, 1, 5), knots).astype(np.float32)
        if rng.random() < 0.3:  # gradient-magnitude-like "depth edge" modality
            gx, gy = cv2.Sobel(img, cv2.CV_32F, 1, 0), cv2.Sobel(img, cv2.CV_32F, 0, 1)
            img = np.sqrt(gx**2 + gy**2)
            img = img / (img.max() + 1e-6)
    if rng.random() < 0.5:
        k = int(rng.choice([3, 5, 7]))
        img = cv2.GaussianBlur(img.astype(np.float32), (k, k), 0)
    img = img + rng.normal(0, rng.uniform(0, 0.05), img.shape)
    return np.clip(img, 0, 1).astype(np.float32)


def color_to_gray(rng: np.random.Generator, rgb: np.ndarray) -> np.ndarray:
    """Random channel mixing of a colour image (a new spectral response) -> [0, 1] grey."""
    if rgb.ndim == 2:
        return to_gray(rgb)
    wts = rng.dirichlet(np.ones(3)) if rng.random() < 0.5 else np.ones(3) / 3
    return (rgb[..., :3].astype(np.float32) @ wts.astype(np.float32)) / 255.0


def warp_crop(gray: np.ndarray, H: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Warp a grey image into a size x size crop; returns (crop, validity mask) [size x size]."""
    crop = cv2.warpPerspective(gray, H, (size, size), flags=cv2.INTER_LINEAR, borderValue=0)
    valid = cv2.warpPerspective(np.ones_like(gray), H, (size, size), flags=cv2.INTER_NEAREST, borderValue=0)
    return crop, valid > 0.5


@dataclass
class TrainPair:
    image0: np.ndarray
    """[S x S] standardised grey crop."""
    image1: np.ndarray
    valid0: np.ndarray
    """[S x S] bool, pixels that came from the source image."""
    valid1: np.ndarray
    H: np.ndarray
    """[3 x 3] crop0 -> crop1."""


def make_training_pair(
    rng: np.random.Generator,
    sample: PairSample,
    *,
    size: int,
    max_rot_deg: float = 45.0,
    scale_range: tuple[float, float] = (0.6, 1.6),
    same_modality_prob: float = 0.25,
    max_shift: float = 0.15,
) -> TrainPair:
    """Random crops of a registered pair with exact GT: crop0 = H0(image0), crop1 = H1(image1),
    H1 = H_rel H0 A^-1 so that crop0 -> crop1 is the random relative homography H_rel.

    With probability `same_modality_prob` image1 is replaced by an appearance-augmented copy of
    image0 (classic homographic adaptation); cross-modal appearance augmentation is always on.
    """
    h0, w0 = sample.image0.shape[:2]
    A = sample.H
    g0 = color_to_gray(rng, sample.image0)
    if rng.random() < same_modality_prob:
        g1, A = appearance(rng, g0, strong=True), np.eye(3)
    else:
        g1 = appearance(rng, to_gray(sample.image1), strong=False)
    g0 = appearance(rng, g0, strong=rng.random() < 0.3)
    # H0: a random view of image 0 (any orientation; ~crop-sized region around a random centre).
    base = np.array([[size / max(h0, w0) * 1.4, 0, 0], [0, size / max(h0, w0) * 1.4, 0], [0, 0, 1.0]])
    centre = np.array([[1, 0, size / 2], [0, 1, size / 2], [0, 0, 1.0]])
    shift = np.array([[1, 0, -w0 / 2 - rng.uniform(-0.2, 0.2) * w0], [0, 1, -h0 / 2 - rng.uniform(-0.2, 0.2) * h0], [0, 0, 1.0]])  # fmt: skip
    spin = random_homography(
        rng, (size, size), max_rot_deg=180.0, scale_range=(0.8, 1.5), perspective=0.0, max_shift=0.0
    )
    H0 = spin @ centre @ base @ shift
    H_rel = random_homography(rng, (size, size), max_rot_deg=max_rot_deg, scale_range=scale_range, max_shift=max_shift)
    H1 = H_rel @ H0 @ np.linalg.inv(A)
    c0, v0 = warp_crop(g0, H0, size)
    c1, v1 = warp_crop(g1, H1, size)
    return TrainPair(normalize(c0, v0), normalize(c1, v1), v0, v1, H_rel)
