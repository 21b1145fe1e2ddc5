"""Full-homography (8-DOF) stage after the similarity polish: the published fit becomes a real homography.

The polish (polish.py) searches rotation, scale and shift only, so a tilted camera over a plane or an affine
ground truth keeps a residual the similarity cannot express. This stage refines all 8 parameters of the
polished fit by inverse-compositional Gauss-Newton on the CFOG channels the verifier scores (verify.py): ECC
steps on their masked ZNCC, coarse to fine over `sides`. The refined fit replaces the similarity only when the full verifier's score
improves, it keeps enough of the similarity's guided inliers, and it is not degenerate (non-finite, mirrored or
non-convex corners, an extreme area ratio or overlap shift against the similarity); each call's outcome is in
`MatchResult.homography_outcome` and counted in `HomographyCounts`.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np

from seafuse_common.config import require

from .geometry import FitStatus, HomographyResult, grid_points, is_degenerate, warp_points
from .result import MatchResult
from .verify import VerifyConfig, cfog

OUTCOMES = ("off", "kept", "not_better", "fewer_inliers", "degenerate")
"""`MatchResult.homography_outcome` values: stage off (or no OK fit), 8-DOF fit published, similarity kept
(no score gain; fewer guided inliers than `min_inlier_ratio` allows), similarity kept because every 8-DOF
candidate was degenerate."""


@dataclass
class FullHomographyConfig:
    """8-DOF refinement of the polished similarity (`matching.full_homography`)."""

    enabled: bool = True
    """Refine the polished fit to 8 DOF (after a polish only), published when the verifier's score improves."""
    tracked: bool = False
    """Also refine the tracked pairs' fits (`match_near`; their tracks carry the last 8-DOF fit either way)."""
    sides: tuple[int, ...] = (256,)
    """Longer side of image 0 per Gauss-Newton level, coarse to fine, px, each >= 32."""
    iterations: int = 6
    """Gauss-Newton iterations per level, >= 1."""
    min_gain: float = 0.0
    """Score gain over the similarity needed to publish the 8-DOF fit, ZNCC units, >= 0."""
    min_inlier_ratio: float = 1.0
    """Guided-match inliers the 8-DOF fit needs, fraction of the similarity's, >= 0 (0 = no check)."""
    max_area_ratio: float = 2.0
    """Largest area ratio of image 0's warped corners against the similarity's (either way), > 1."""
    max_shift: float = 0.15
    """Largest displacement from the similarity of a point in the overlap, fraction of image 1's longer side, > 0."""

    def validate(self) -> None:
        require(len(self.sides) >= 1 and all(s >= 32 for s in self.sides), "full_homography.sides must be >= 32")
        require(self.iterations >= 1, "full_homography.iterations must be >= 1")
        require(self.min_gain >= 0, "full_homography.min_gain must be >= 0")
        require(self.min_inlier_ratio >= 0, "full_homography.min_inlier_ratio must be >= 0")
        require(self.max_area_ratio > 1, "full_homography.max_area_ratio must be > 1")
        require(self.max_shift > 0, "full_homography.max_shift must be > 0")


@dataclass
class HomographyCounts:
    """Outcomes of the 8-DOF stage since start (for /diagnostics): one count per `OUTCOMES` name."""

    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))

    def add(self, outcome: str) -> None:
        self.counts[outcome] += 1

    @property
    def degenerate(self) -> int:
        """Calls whose 8-DOF fits were all degenerate (the similarity was published)."""
        return self.counts["degenerate"]


def _normaliser(shape: tuple[int, int]) -> np.ndarray:
    """[3 x 3] pixels of a [h x w] image -> coordinates centred on it, half its longer side = 1."""
    h, w = shape
    n = max(h, w) / 2.0
    return np.array([[1 / n, 0.0, -(w - 1) / 2 / n], [0.0, 1 / n, -(h - 1) / 2 / n], [0.0, 0.0, 1.0]])


def _increment(p: np.ndarray) -> np.ndarray:
    """[3 x 3] warp of the 8 parameters about the identity (Baker-Matthews order)."""
    return np.array([[1 + p[0], p[2], p[4]], [p[1], 1 + p[3], p[5]], [p[6], p[7], 1.0]])


MONOMIALS = tuple((a, d - a) for d in range(5) for a in range(d, -1, -1))
"""(power of u, power of v) of the 15 monomials of degree <= 4 (degree <= 2 first): the Gauss-Newton normal
matrix of an 8-DOF warp is a sum of pixel moments of these."""
_WARP_X = ((1, 1, 0), (0, 0, 0), (1, 0, 1), (0, 0, 0), (1, 0, 0), (0, 0, 0), (-1, 2, 0), (-1, 1, 1))
_WARP_Y = ((0, 0, 0), (1, 1, 0), (0, 0, 0), (1, 0, 1), (0, 0, 0), (1, 0, 0), (-1, 1, 1), (-1, 0, 2))
"""dWx/dp and dWy/dp at p = 0 per parameter as (coefficient, power of u, power of v): each is one monomial."""


@functools.cache
def _normal_assembly() -> np.ndarray:
    """[64 x 45] (8 x 8 normal matrix) from the moments [15 x 3] of (gx gx, gx gy, gy gy) over the monomials."""
    index = {m: i for i, m in enumerate(MONOMIALS)}
    out = np.zeros((8, 8, len(MONOMIALS), 3))
    for i, j in itertools.product(range(8), range(8)):
        for (ci, ai, bi), (cj, aj, bj), g in (
            (_WARP_X[i], _WARP_X[j], 0), (_WARP_X[i], _WARP_Y[j], 1), (_WARP_Y[i], _WARP_X[j], 1), (_WARP_Y[i], _WARP_Y[j], 2)
        ):  # fmt: skip
            if ci and cj:
                out[i, j, index[(ai + aj, bi + bj)], g] += ci * cj
    return out.reshape(64, -1)


@functools.cache
def _gradient_assembly() -> np.ndarray:
    """[8 x 12] Gauss-Newton gradient from the moments [6 x 2] of (gx . e, gy . e) over the degree <= 2 monomials."""
    index = {m: i for i, m in enumerate(MONOMIALS)}
    out = np.zeros((8, 6, 2))
    for j in range(8):
        for g, (c, a, b) in enumerate((_WARP_X[j], _WARP_Y[j])):
            if c:
                out[j, index[(a, b)], g] += c
    return out.reshape(8, -1)


@functools.lru_cache(maxsize=8)
def _monomial_images(shape: tuple[int, int]) -> np.ndarray:
    """[15 x P] the `MONOMIALS` of the normalised pixel coordinates (u, v) of a [h x w] image, read-only (cached
    per size: a stream's images share it). Powers by products: float32 `**` is a libm pow per element."""
    h, w = shape
    n = max(h, w) / 2.0
    ys, xs = np.mgrid[:h, :w].astype(np.float32)
    u = (xs.reshape(-1) - (w - 1) / 2) / n
    v = (ys.reshape(-1) - (h - 1) / 2) / n
    powers_u, powers_v = [np.ones_like(u)], [np.ones_like(v)]
    for _ in range(4):
        powers_u.append(powers_u[-1] * u)
        powers_v.append(powers_v[-1] * v)
    out = np.stack([powers_u[a] * powers_v[b] for a, b in MONOMIALS])
    out.flags.writeable = False
    return out


class CfogLevel:
    """One Gauss-Newton level: image 0's CFOG channels at `side`, their steepest-descent images and the
    per-pixel Gauss-Newton products (precomputed, inverse compositional); `step(H)` -> the updated H."""

    def __init__(self, gray0: np.ndarray, gray1: np.ndarray, side: int, verify: VerifyConfig) -> None:
        self.scale = side / max(gray0.shape)
        small = cv2.resize(gray0, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA)
        self.shape = small.shape
        self._g1 = np.asarray(gray1, np.float32)
        sigma = verify.sigma_px * side / verify.side
        self._cfog = lambda image: cfog(image, sigma_px=sigma, bins=verify.bins, harmonics=verify.harmonics)
        self._t = self._cfog(small).reshape(-1, small.size)  # [K x P]
        self._norm = _normaliser(self.shape)
        n = max(self.shape) / 2.0
        template = self._t.reshape(-1, *self.shape)
        gx = np.stack([cv2.Sobel(c, cv2.CV_32F, 1, 0, ksize=3) / 8 for c in template]).reshape(len(template), -1) * n
        gy = np.stack([cv2.Sobel(c, cv2.CV_32F, 0, 1, ksize=3) / 8 for c in template]).reshape(len(template), -1) * n
        self._monomials = _monomial_images(self.shape)  # [15 x P]
        self._gx, self._gy = gx, gy
        self._gxy = np.concatenate([gx, gy])  # [2K x P]
        self._gt = [(np.einsum("kp,kp->p", g, self._t), g) for g in (gx, gy)]  # sum_k g_k t_k [P], and g
        self._t2 = np.einsum("kp,kp->p", self._t, self._t)  # [P]
        self._gradient_products = np.stack([np.einsum("kp,kp->p", a, b) for a, b in ((gx, gx), (gx, gy), (gy, gy))])

    def step(self, H: np.ndarray) -> tuple[np.ndarray, float, float] | None:
        """(updated H image-0 px -> image-1 px, largest corner move in px at this level, masked ZNCC of the channels
        at H), or None when the overlap is lost or the normal equations are singular."""
        h, w = self.shape
        to_small = np.diag([self.scale, self.scale, 1.0])
        small_to_1 = H @ np.linalg.inv(to_small)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        try:  # outside image 1 reads -1: the overlap mask without a second warp
            warped = cv2.warpPerspective(self._g1, small_to_1, (w, h), flags=flags, borderValue=-1.0)
        except cv2.error:
            return None
        mask = cv2.erode((warped >= 0).view(np.uint8), np.ones((5, 5), np.uint8))  # the edge is a false gradient
        inside = mask.reshape(-1) > 0
        if inside.sum() < 64:
            return None
        channels = self._cfog(np.maximum(warped, 0.0)).reshape(len(self._t), -1)
        delta, score = self._delta_ecc(channels, inside)
        if delta is None:
            return None
        update = np.linalg.inv(self._norm) @ np.linalg.inv(_increment(delta)) @ self._norm
        corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float64)
        moved = float(np.abs(warp_points(update, corners) - corners).max())
        out = small_to_1 @ update @ to_small
        return out / out[2, 2], moved, score

    def _normal(self, weight: np.ndarray) -> np.ndarray:
        """[8 x 8] sum over pixels of weight x (steepest-descent products)."""
        moments = self._monomials @ (self._gradient_products * weight).T  # [15 x 3]
        return (_normal_assembly() @ moments.reshape(-1)).reshape(8, 8)

    @staticmethod
    def _gradient_of(x_moments: np.ndarray, y_moments: np.ndarray) -> np.ndarray:
        """[8] Gauss-Newton gradient from the degree <= 2 moments [6] of the x and of the y image-gradient terms."""
        return _gradient_assembly() @ np.stack([x_moments, y_moments], 1).reshape(-1)

    def _delta_ecc(self, channels: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray | None, float]:
        """(step of the enhanced correlation coefficient (Evangelidis and Psarakis 2008), inverse compositional: the
        closed-form maximiser of the linearised masked ZNCC, the score the verifier takes; that ZNCC)."""
        weight = inside.astype(np.float32)
        count = float(weight.sum())
        mt, mi = self._t @ weight / count, channels @ weight / count  # [K] channel means over the overlap
        # Zero-mean Jacobian: the normal matrix less the per-channel mean of the steepest-descent images.
        first = (self._monomials[:6] * weight) @ self._gxy.T  # [6 x 2K]
        k = len(self._t)
        means = np.stack([self._gradient_of(first[:, c], first[:, k + c]) for c in range(k)])
        normal = self._normal(weight) - means.T @ means / count
        # Projections of the zero-mean template and warped channels: sum_k g_k (x_k - m_k) = sum_k g_k x_k - m . g
        gt = self._gradient_of(*(self._monomials[:6] @ np.stack([(a - mt @ g) * weight for a, g in self._gt]).T).T)
        pi = [(np.einsum("kp,kp->p", g, channels) - mi @ g) * weight for g in (self._gx, self._gy)]
        gi = self._gradient_of(*(self._monomials[:6] @ np.stack(pi).T).T)
        try:
            inv = np.linalg.inv(normal + 1e-6 * np.trace(normal) / 8 * np.eye(8))
        except np.linalg.LinAlgError:
            return None, -np.inf
        tt = float(self._t2 @ weight) - count * float(mt @ mt)
        it = float(np.einsum("kp,kp->p", self._t, channels) @ weight) - count * float(mt @ mi)
        ii = float(np.einsum("kp,kp->p", channels, channels) @ weight) - count * float(mi @ mi)
        denominator = it - gi @ inv @ gt
        scale = (tt - gt @ inv @ gt) / denominator if denominator > 0 else np.sqrt(tt / max(ii, 1e-12))
        return inv @ (scale * gi - gt), it / np.sqrt(max(tt * ii, 1e-24))


class FullHomographyRefiner:
    """The levels of one image pair; `refine(H)` -> the 8-DOF fit started from H (None if it failed)."""

    def __init__(self, gray0: np.ndarray, gray1: np.ndarray, config: FullHomographyConfig, verify: VerifyConfig):
        self.config = config
        self.levels = [CfogLevel(gray0, gray1, side, verify) for side in config.sides]

    def refine(self, H: np.ndarray) -> np.ndarray | None:
        """Each level in turn from H: steps while the level's masked ZNCC rises (the fit of the best one is kept),
        at most `iterations`, stopping once the corners move < 0.01 px; None when the first step fails."""
        H = np.asarray(H, np.float64) / H[2, 2]
        for level in self.levels:
            best, best_score = None, -np.inf
            for iteration in range(self.config.iterations + 1):
                stepped = level.step(H)
                if stepped is None or stepped[2] <= best_score:
                    break  # lost the overlap, or the last step lowered the score
                best, best_score = H, stepped[2]
                if stepped[1] < 0.01 or iteration == self.config.iterations or not np.all(np.isfinite(stepped[0])):
                    break
                H = stepped[0]
            if best is None:
                return None
            H = best
        return H


def degenerate_against(H: np.ndarray, similarity: np.ndarray, size0, size1, config: FullHomographyConfig) -> bool:
    """True for an 8-DOF fit to refuse: `is_degenerate` (non-finite, mirrored, non-convex, beyond 8x scale), an
    area ratio of image 0's warped corners beyond `max_area_ratio` against the similarity's, or a point of the
    overlap (a 10 x 10 grid of image 0 that the similarity maps into image 1) moved further than
    `max_shift` of image 1's longer side from where the similarity maps it."""
    if not np.all(np.isfinite(H)) or is_degenerate(H, size0):
        return True
    w, h = size0
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float64)
    ratio = _area(warp_points(H, corners)) / max(_area(warp_points(similarity, corners)), 1e-12)
    if not 1 / config.max_area_ratio <= ratio <= config.max_area_ratio:
        return True
    grid = grid_points(w, h, 10)
    ref = warp_points(similarity, grid)
    inside = np.all((ref >= 0) & (ref <= np.asarray(size1, np.float64)), axis=1)
    if not inside.any():
        return True
    moved = np.linalg.norm(warp_points(H, grid[inside]) - ref[inside], axis=1)
    return float(moved.max()) > config.max_shift * max(size1)


def _area(quad: np.ndarray) -> float:
    """Area of a polygon [N x 2] (shoelace)."""
    return 0.5 * abs(float(np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1])))


def inlier_fit(H: np.ndarray, p0: np.ndarray, p1: np.ndarray, threshold_px: float) -> HomographyResult:
    """HomographyResult of H with the matches p0 -> p1 [N x 2] within threshold_px (image 1) as inliers and
    their RMS transfer error."""
    err = np.linalg.norm(warp_points(H, p0) - p1, axis=1)
    inliers = err < threshold_px
    rmse = float(np.sqrt(np.mean(err[inliers] ** 2))) if inliers.any() else float("nan")
    return HomographyResult(H, FitStatus.OK, inliers, reprojection_rmse_px=rmse)


def refine_result(
    result: MatchResult, refiner: FullHomographyRefiner, score, *, size0, size1, threshold_px: float
) -> MatchResult:
    """The polished result with its fit replaced by the 8-DOF refinement when that is not degenerate, keeps
    `min_inlier_ratio` of the similarity's guided inliers and beats `result.verify_score` by more than
    `min_gain` (score: the full verifier, H -> float); inliers (matches within threshold_px of image 1) and RMS
    error of the published fit; `homography_outcome` set either way (a failed refinement counts as degenerate)."""
    similarity = result.homography.H
    H = refiner.refine(similarity)
    if H is None or degenerate_against(H, similarity, size0, size1, refiner.config):
        result.homography_outcome = "degenerate"
        return result
    fit = inlier_fit(H, result.kpts0, result.kpts1, threshold_px)
    if fit.num_inliers < refiner.config.min_inlier_ratio * result.homography.num_inliers:
        result.homography_outcome = "fewer_inliers"
        return result
    refined_score = float(score(H))
    if not refined_score > result.verify_score + refiner.config.min_gain:
        result.homography_outcome = "not_better"
        return result
    result.homography, result.verify_score, result.model, result.homography_outcome = (
        fit,
        refined_score,
        "homography",
        "kept",
    )
    return result


def refine_polished(result: MatchResult, gray0, gray1, config, score, scale1: float) -> MatchResult:
    """`refine_result` of a polished result as the pipeline runs it: grey images [h x w] as received, config the
    MatchingConfig (its full_homography, verify and homography), score the full verifier, scale1 =
    processing / input size of image 1 (the guided matches' inlier threshold is set at the processing size)."""
    refiner = FullHomographyRefiner(gray0, gray1, config.full_homography, config.verify)
    threshold = config.homography.similarity_threshold_px / scale1
    return refine_result(
        result, refiner, score, size0=gray0.shape[::-1], size1=gray1.shape[::-1], threshold_px=threshold
    )
