"""Inference: two images in, matches + robust fit out (`CrossModalPipeline.match`).

Images of any size are resized so that the longer side is `max_side` (coordinates mapped back to input pixels).
Hypotheses come from the dense correlation search (`search: dense`, dense_search.py) and/or the attention matcher
on every rotation of image 1 (`search: rotations`: each network, match source of `SOURCES` and motion model);
the dense verifier (verify.py) picks one, the polish (polish.py) refines it and adds guided matches, and the
8-DOF stage (homography.py) may replace the similarity with a full homography.
"""

from __future__ import annotations

import contextlib
import copy
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from typing import TypeVar

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from threadpoolctl import ThreadpoolController

from seafuse_common.config import require

from .canvas import aligned_canvas, pixel_scaling, rotated_canvases, rotation_deg
from .canvas_maps import CanvasMaps
from .data import normalize, resize_to_side, to_gray
from .dense_search import correlation_peaks, peak_to_canvas
from .geometry import FitStatus, HomographyResult, estimate_homography, estimate_similarity, warp_points
from .homography import HomographyCounts, refine_polished
from .matching_config import MatchingConfig
from .model import LocalFeatureNet, MatcherNet, SemanticNet, keypoint_set
from .polish import PolishConfig, polish_fit
from .pool import better, distinct_best, distinct_indices
from .precision import at_precision, resolve_precision
from .result import MatchResult
from .shift_geometry import ShiftGeometries
from .stages import StageClock
from .verify import DenseVerifier
from .weights import DEFAULT_CHECKPOINT, for_inference, load_local_net, load_net, load_search_net, resolve

T, R = TypeVar("T"), TypeVar("R")


class CrossModalPipeline:
    """Holds the networks the config runs (the local head alone without `runs_attention`); `match(image0, image1)`
    -> MatchResult. Its only state between calls is derived
    from the image size (the dense search's cell masks and overlap counts) and the last call's stage clock
    (timing only), so a call's result never depends on earlier ones."""

    def __init__(self, config: MatchingConfig | None = None, *, net: MatcherNet | None = None) -> None:
        self.config = config or MatchingConfig()
        self.config.validate()
        self.net, self.nets, local = self._load_nets(net)
        self._blas = ThreadpoolController()  # the BLAS libraries loaded by now (NumPy's, OpenCV's)
        # Dense scores and polishes are independent NumPy/OpenCV work that releases the GIL: one worker per thread.
        self._workers = ThreadPoolExecutor(self.config.threads) if self.config.threads > 1 else None
        # The dense search's local head: the primary network's, or a distilled narrower one (distill.py)
        search, dtype = self.config.dense.network, resolve_precision(self.config.dense.precision)
        self.dense_dtype = dtype  # `dense.precision` resolved on this machine
        self.dense_local = at_precision(local, dtype)  # the primary local head in a dense match
        self.search_local = (
            at_precision(for_inference(load_search_net(resolve(search))), dtype) if search else self.dense_local
        )
        self._canvases = CanvasMaps(self.search_local, self.config.dense)  # keeps cell masks
        self._geometries = ShiftGeometries()  # keeps the FFT search's overlap counts, keyed by those masks
        self._clock = StageClock()  # the current call's stage times (`MatchResult.stage_ms`), new per call
        self.homography_counts = HomographyCounts()  # the 8-DOF stage's outcomes (for /diagnostics; no fit uses it)
        self._plain = None
        if self.config.semantic == "plain_cnn" and self.net is not None:
            torch.manual_seed(self.config.seed)
            self._plain = SemanticNet(self.net.cfg.semantic_dim, self.net.cfg.width).eval()

    def _load_nets(self, net: MatcherNet | None) -> tuple[MatcherNet | None, list[MatcherNet], torch.nn.Module]:
        """(primary network, every network of the rotation search, primary local head), prepared for inference;
        without `runs_attention` only the primary local head (None, [], local head)."""
        path = self.config.checkpoint or DEFAULT_CHECKPOINT
        if not self.config.runs_attention:
            return None, [], for_inference(copy.deepcopy(net.local) if net is not None else load_local_net(path))
        primary = for_inference(copy.deepcopy(net or load_net(path)))
        extras = [for_inference(load_net(resolve(name))) for name in self.config.extra_checkpoints]
        return primary, [primary, *extras], primary.local

    def _prepare(self, image: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Image -> standardised grey [h x w] (multiples of 16, longer side <= max_side), x/y scales."""
        gray = to_gray(image)
        resized = resize_to_side(gray, self.config.max_side)
        return normalize(resized), resized.shape[1] / gray.shape[1], resized.shape[0] / gray.shape[0]

    @torch.inference_mode()
    def _keypoints(self, gray: np.ndarray, net: MatcherNet) -> dict[str, torch.Tensor]:
        image = torch.from_numpy(np.ascontiguousarray(gray))[None, None]
        feats = net.features(image)
        if self._plain is not None:
            feats["sem"] = self._plain(image)
        n = min(self.config.max_keypoints, feats["score"].numel())
        index = feats["score"].flatten(1).topk(n, dim=1).indices
        kp = keypoint_set(feats, (gray.shape[1], gray.shape[0]), index)
        if self.config.semantic == "none":
            kp["sem"] = kp["desc"]  # no semantic descriptors: candidates from the local descriptors
        return kp

    @torch.inference_mode()
    def _assign(self, k0, k1, net: MatcherNet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mutual-nearest matches above the threshold -> (idx0 [N], idx1 [N], prob [N])."""
        prob = net.matcher(k0, k1)[0].exp()
        best1, best0 = prob.argmax(1), prob.argmax(0)
        idx0 = torch.arange(prob.shape[0])
        keep = (best0[best1] == idx0) & (prob[idx0, best1] > self.config.match_threshold)
        return idx0[keep].numpy(), best1[keep].numpy(), prob[idx0, best1][keep].numpy()

    def _rotated_keypoints(self, k0, canvases: list, net: MatcherNet, *, preselect: bool = True) -> list:
        """(deg, keypoints, canvas px -> resized px) of image 1 per canvas (deg, image, back), the best
        `rotation_candidates` of them when preselect."""
        rotated = [(deg, self._keypoints(image, net), back) for deg, image, back in canvases]
        keep = self.config.rotation_candidates
        if not preselect or keep <= 0 or keep >= len(rotated):
            return rotated
        votes = [len(_mutual_nn(k0["desc"][0], k1["desc"][0])[0]) for _, k1, _ in rotated]
        order = np.argsort(votes)[::-1][:keep]
        return [rotated[i] for i in order]

    def _sources(self, k0, k1, net: MatcherNet) -> Iterator[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
        """(source name, idx0 [N], idx1 [N], confidence [N]) per configured match source."""
        if "attention" in self.config.sources:
            yield "attention", *self._assign(k0, k1, net)
        # The same matcher, candidate sets from the local descriptors; with semantic "none" the
        # attention source already uses them, and a second run would repeat its hypotheses exactly.
        if "attention_local" in self.config.sources and not (
            "attention" in self.config.sources and self.config.semantic == "none"
        ):
            yield "attention_local", *self._assign({**k0, "sem": k0["desc"]}, {**k1, "sem": k1["desc"]}, net)
        if "descriptor" in self.config.sources:
            i0, i1, cos = _mutual_nn(k0["desc"][0], k1["desc"][0])
            yield "descriptor", i0, i1, np.clip(cos, 0, 1)

    def _fits(self, p0: np.ndarray, p1: np.ndarray, size0: tuple[int, int], scale1: float) -> list[HomographyResult]:
        """One robust fit per configured motion model, matches [N x 2] in input pixels; scale1 =
        processing / input size of image 1 (the thresholds are set at the processing size)."""
        cfg = self.config.homography
        kwargs = {"size0": size0, "seed": self.config.seed, "min_matches": cfg.min_matches,
                  "min_inliers": cfg.min_inliers, "confidence": cfg.confidence, "max_iters": cfg.max_iters}  # fmt: skip
        fits = []
        if "homography" in self.config.models:
            fits.append(estimate_homography(p0, p1, threshold_px=cfg.threshold_px / scale1, **kwargs))
        if "similarity" in self.config.models:
            fits.append(estimate_similarity(p0, p1, threshold_px=cfg.similarity_threshold_px / scale1, **kwargs))
        return fits

    def match(self, image0: np.ndarray, image1: np.ndarray, *, prior_fits: Sequence[np.ndarray] = ()) -> MatchResult:
        """Match image 0 (camera / optical) to image 1 (LiDAR ambient / other modality). prior_fits: fits
        [3 x 3] (input px 0 -> 1) polished beside the search's own seeds (e.g. the previous pair's, tracking.py;
        used when the polish is on)."""
        return self._timed(self._match, image0, image1, [np.asarray(H, np.float64) / H[2, 2] for H in prior_fits])

    def match_near(
        self, image0: np.ndarray, image1: np.ndarray, fits: list[np.ndarray], *, polish: PolishConfig | None = None
    ) -> MatchResult:
        """`match` when fits close to the answer are known, without any search: the polish of each fit [3 x 3]
        (input px of image 0 -> image 1; e.g. the previous pair's fits on a rigid mount, tracking.py), the best
        by the full verifier, with guided matches; side by side on the `threads` workers. polish: its settings
        (default: `polish`, used even when it is off). Needs verify.enabled."""
        require(self.config.verify.enabled, "match_near needs verify.enabled")
        require(len(fits) >= 1, "match_near needs at least one fit")
        fits = [np.asarray(H, np.float64) / H[2, 2] for H in fits]
        return self._timed(self._match_near, image0, image1, fits, polish or self.config.polish)

    def _timed(self, function: Callable[..., MatchResult], *args) -> MatchResult:
        """function(*args) with the match's thread settings, its wall time in `ms`."""
        start = time.perf_counter()
        self._clock = StageClock()
        torch.set_num_threads(self.config.threads)
        # NumPy's BLAS calls here are small products that gain nothing from threads, and its idle threads spin
        # after each call, taking the cores from torch's threads.
        with self._blas.limit(limits=1, user_api="blas"), _opencv_threads(1):
            best = function(*args)
        best.ms = (time.perf_counter() - start) * 1e3
        best.stage_ms = dict(self._clock.ms)
        return best

    def _match_near(self, image0, image1, fits: list[np.ndarray], polish: PolishConfig) -> MatchResult:
        """`match_near` without the timing and thread settings."""
        with self._clock("prepare"):
            image0, image1 = to_gray(image0), to_gray(image1)
            g0, sx0, sy0 = self._prepare(image0)
            g1, sx1, sy1 = self._prepare(image1)
            verifiers = DenseVerifier(image0, image1, self.config.verify), self._polish_verifier(image0, image1, polish)
        full = self.config.full_homography.tracked  # the tracks may carry an 8-DOF fit already
        return self._polished(fits, image0, image1, g0, g1, (sx0, sy0), (sx1, sy1), verifiers, polish=polish, full=full)

    def _match(self, image0: np.ndarray, image1: np.ndarray, prior_fits: list[np.ndarray]) -> MatchResult:
        """`match` without the timing and thread settings."""
        polish, clock = self.config.polish, self._clock
        with clock("prepare"):
            # Grey once (a 512 px colour image takes ~7 ms): the resize and both verifiers start from it,
            # and to_gray of a grey [0, 1] image is that image.
            image0, image1 = to_gray(image0), to_gray(image1)
            g0, sx0, sy0 = self._prepare(image0)
            g1, sx1, sy1 = self._prepare(image1)
            verifier = DenseVerifier(image0, image1, self.config.verify) if self.config.verify.enabled else None
            coarse = self._polish_verifier(image0, image1, polish) if polish.enabled and verifier is not None else None
        size0 = (int(image0.shape[1]), int(image0.shape[0]))
        ranker = verifier
        pool, local0 = [], None
        if self.config.search != "rotations":
            with clock("backbone"):
                local0 = self._local_maps(g0, self.dense_local)  # the polish's guided matches reuse it
            pool += self._dense_scored(g0, local0, g1, (sx0, sy0), (sx1, sy1), ranker)
        if self.config.search != "dense":
            with clock("rotations"):
                canvases = rotated_canvases(g1, self.config.rotations, self.config.rotation_canvas)  # for every net
                pool += self._scored(g0, (sx0, sy0), canvases, (sx1, sy1), size0, ranker, preselect=True)
        if verifier is not None and self.config.refine_top > 0:
            with clock("refinement"):
                seeds = distinct_best(pool, self.config.refine_top, size0)
                fits = [r.homography.H for r in seeds]
                refined = self.refine_canvases(g1, g0.shape, fits, (sx0, sy0), (sx1, sy1))
                pool += self._scored(g0, (sx0, sy0), refined, (sx1, sy1), size0, ranker, preselect=False)
        best = pool[0]
        for result in pool[1:]:
            if better(result, best):
                best = result
        if coarse is not None and best.homography.status == FitStatus.OK:
            starts = [r.homography.H for r in distinct_best(pool, polish.seeds, size0)] or [best.homography.H]
            starts += prior_fits
            starts = [starts[i] for i in distinct_indices(starts, len(starts), size0)]
            scales = (sx0, sy0), (sx1, sy1)
            best = self._polished(
                starts, image0, image1, g0, g1, *scales, (verifier, coarse), polish=polish, local0=local0
            )
        return best

    def _map(self, function: Callable[[T], R], items: list[T]) -> list[R]:
        """[function(item) for item in items], on the worker threads when `threads` > 1 (same results: each
        call is independent and deterministic)."""
        if self._workers is None or len(items) < 2:
            return [function(item) for item in items]
        return list(self._workers.map(function, items))

    def _polish_verifier(self, image0: np.ndarray, image1: np.ndarray, cfg: PolishConfig) -> DenseVerifier:
        """The dense score at `cfg.side` (smoothing scaled with the side) that the polish climbs."""
        verify = self.config.verify
        return DenseVerifier(
            image0, image1, replace(verify, side=cfg.side, sigma_px=verify.sigma_px * cfg.side / verify.side)
        )

    def _polished(self, starts: list[np.ndarray], image0, image1, g0, g1, scale0, scale1, verifiers, *, polish,
                  local0=None, full: bool = True) -> MatchResult:  # fmt: skip
        """Fits [3 x 3] polished on the coarse dense score (polish.py); the best by the full verifier, with guided matches: mutual nearest local descriptors of image 0 and of image 1 aligned
        onto it by the polished fit; inliers are those within `homography.similarity_threshold_px` of it.
        verifiers: (full-size, coarse) DenseVerifier; polish: its settings; local0: `_local_maps(g0)` when run;
        full: run the 8-DOF stage (when enabled)."""
        with self._clock("polish"):
            polished, scores = self._polish_starts(starts, image0, image1, verifiers, polish)
        with self._clock("guided"):
            result = self._guided(polished, scores, g0, g1, scale0, scale1, local0)
        if self.config.full_homography.enabled and full:
            with self._clock("homography"):
                result = refine_polished(result, image0, image1, self.config, verifiers[0].score, max(scale1))
        self.homography_counts.add(result.homography_outcome)
        return result

    def _polish_starts(self, starts: list[np.ndarray], image0, image1, verifiers, cfg: PolishConfig):
        """(polished fits, their full-size scores) of `_polished`."""
        verifier, coarse = verifiers
        size0, size1 = (image0.shape[1], image0.shape[0]), (image1.shape[1], image1.shape[0])
        polished = [
            p.H for p in self._map(lambda H: polish_fit(H, coarse.score, size0=size0, size1=size1, config=cfg), starts)
        ]
        return polished, self._map(verifier.score, polished)

    def _guided(self, polished: list[np.ndarray], scores: list[float], g0, g1, scale0, scale1, local0) -> MatchResult:
        """The best polished fit by its score, with the guided matches of `_polished`."""
        H = polished[int(np.argmax(scores))]
        canvas, back = aligned_canvas(g1, g0.shape, H, scale0, scale1)
        xy0, desc0 = self._local_keypoints(local0 if local0 is not None else self._local_maps(g0, self.dense_local))
        xy1, desc1 = self._local_keypoints(self._local_maps(canvas, self.dense_local))
        i0, i1, cos = _mutual_nn(desc0, desc1)
        p0 = (xy0[i0] + 0.5) / np.asarray(scale0) - 0.5
        p1 = (warp_points(back, xy1[i1]) + 0.5) / np.asarray(scale1) - 0.5
        err = np.linalg.norm(warp_points(H, p0) - p1, axis=1)
        inliers = err < self.config.homography.similarity_threshold_px / max(scale1)
        rmse = float(np.sqrt(np.mean(err[inliers] ** 2))) if inliers.any() else float("nan")
        fit = HomographyResult(H, FitStatus.OK, inliers, reprojection_rmse_px=rmse)
        result = MatchResult(p0.astype(np.float32), p1.astype(np.float32), np.clip(cos, 0, 1).astype(np.float32),
                             fit, rotation_deg=rotation_deg(H), source="polish")  # fmt: skip
        result.verify_score = float(max(scores))
        result.alternatives = [polished[i] for i in np.argsort(scores, kind="stable")[::-1][1:]]
        if np.abs(H[2, :2]).max() > 0:  # a tracked pair's start carried an 8-DOF fit, which the polish keeps
            result.model = "homography"
        return result

    @staticmethod
    @torch.inference_mode()
    def _local_maps(gray: np.ndarray, local: torch.nn.Module) -> tuple[torch.Tensor, torch.Tensor]:
        """Local head of one grey image [h x w]: (descriptors [1 x D x h/8 x w/8], score logits [1 x 1 x h/8 x w/8])."""
        return local(torch.from_numpy(np.ascontiguousarray(gray))[None, None])

    @torch.inference_mode()
    def _local_keypoints(self, local: tuple[torch.Tensor, torch.Tensor]) -> tuple[np.ndarray, torch.Tensor]:
        """`_local_maps` output -> (xy_px [N x 2] cell centres, unit descriptors [N x D]) of the
        `max_keypoints` most reliable cells: `_keypoints` without the semantic map it does not need."""
        desc, score = local
        stride, width = LocalFeatureNet.stride, desc.shape[3]
        index = score.flatten().topk(min(self.config.max_keypoints, score.numel())).indices
        xy = torch.stack([index % width, index // width], dim=1).float() * stride + (stride - 1) / 2.0
        return xy.numpy(), F.normalize(desc, dim=1).flatten(2)[0].T[index]

    @torch.inference_mode()
    def _dense_scored(self, g0: np.ndarray, local0, g1: np.ndarray, scale0, scale1, verifier) -> list[MatchResult]:
        """The dense search's peaks (`dense_search.py`) as verified similarity fits without matches;
        local0: `_local_maps(g0)`, the resized image 0's."""
        angles = sorted(set(self.config.rotations))
        with self._clock("backbone"):
            canvases, desc1, valid = self._canvases.maps(g1, angles)
            map0 = self._search_map0(g0, local0)
        with self._clock("correlation"):
            peaks = self._peaks(map0, canvases, desc1, valid, scale0, scale1)
        results, empty = [], np.zeros((0, 2), np.float32)
        chosen = peaks[: self.config.dense.hypotheses]
        with self._clock("ranking"):
            scores = self._map(verifier.score, [H for _, _, H in chosen])
        for (_, deg, H), score in zip(chosen, scores, strict=True):
            fit = HomographyResult(H, FitStatus.OK, np.zeros(0, bool), reprojection_rmse_px=float("nan"))
            result = MatchResult(empty, empty, np.zeros(0, np.float32), fit, rotation_deg=deg, source="dense")
            result.verify_score = score
            results.append(result)
        return results

    def _search_map0(self, g0: np.ndarray, local0) -> torch.Tensor:
        """Image 0 described by the search network: unit descriptors [D x h x w]."""
        if self.search_local is self.dense_local:
            desc0 = local0[0]
        else:
            desc0 = self.search_local.describe(torch.from_numpy(np.ascontiguousarray(g0))[None, None])
        return F.normalize(desc0, dim=1)[0]

    def _peaks(self, map0, canvases, desc1, valid, scale0, scale1) -> list[tuple]:
        """(score, rotation deg, H input px 0 -> input px 1) of the correlation peaks, best first."""
        column = {deg: index for index, (deg, _) in enumerate(canvases)}
        columns = [column[float(deg)] for deg in self.config.rotations]  # the configured order breaks score ties
        found = correlation_peaks(map0, desc1[columns], valid[columns], self.config.dense, geometries=self._geometries)
        peaks = []
        for peak in found:
            deg, back = canvases[columns[peak.canvas]]
            to_canvas = peak_to_canvas(peak, LocalFeatureNet.stride)
            H = np.linalg.inv(pixel_scaling(*scale1)) @ back @ to_canvas @ pixel_scaling(*scale0)
            peaks.append((peak.score, deg, H / H[2, 2]))
        peaks.sort(key=lambda p: -p[0])  # stable: ties keep the search order
        return peaks

    def refine_canvases(self, g1: np.ndarray, shape0, fits: list[np.ndarray], scale0, scale1) -> list:
        """(deg, canvas, canvas px -> resized image-1 px) per fit H [3 x 3] and `refine_canvases` kind."""
        out = []
        for H in fits:
            deg = rotation_deg(H)
            if "rotation" in self.config.refine_canvases:
                out += rotated_canvases(g1, (deg,), "both")
            if "aligned" in self.config.refine_canvases:
                out.append((deg, *aligned_canvas(g1, shape0, H, scale0, scale1)))
        return out

    def _scored(self, g0, scale0, canvases: list, scale1, size0, verifier, *, preselect: bool) -> list[MatchResult]:
        """Every network's fits on the canvases, each OK one with its dense score (when verifying)."""
        results = []
        for net in self.nets:
            for result in self._hypotheses(net, g0, scale0, canvases, scale1, size0, preselect=preselect):
                if verifier is not None and result.homography.status == FitStatus.OK:
                    result.verify_score = verifier.score(result.homography.H)
                results.append(result)
        return results

    def _hypotheses(
        self, net: MatcherNet, g0: np.ndarray, scale0, canvases: list, scale1, size0, *, preselect: bool = True
    ) -> Iterator[MatchResult]:
        """Every (canvas, match source, motion model) fit of one network, in input pixels, unscored;
        preselect: apply `rotation_candidates` to the canvases."""
        k0 = self._keypoints(g0, net)
        p0 = (k0["xy_px"][0].numpy() + 0.5) / scale0 - 0.5  # resized -> input pixels of image 0
        for deg, k1, back in self._rotated_keypoints(k0, canvases, net, preselect=preselect):
            q = warp_points(back, k1["xy_px"][0].numpy())  # canvas -> resized image 1
            p1_all = (q + 0.5) / scale1 - 0.5
            for source, i0, i1, conf in self._sources(k0, k1, net):
                for fit in self._fits(p0[i0], p1_all[i1], size0, max(scale1)):
                    yield MatchResult(
                        p0[i0].astype(np.float32), p1_all[i1].astype(np.float32), conf.astype(np.float32), fit,
                        rotation_deg=deg, source=source,
                    )  # fmt: skip


@torch.inference_mode()
def _mutual_nn(d0: torch.Tensor, d1: torch.Tensor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mutual nearest neighbours of descriptor sets [N x D] / [M x D] -> (idx0, idx1, cosine)."""
    sim = d0 @ d1.T
    nn01, nn10 = sim.argmax(1), sim.argmax(0)
    idx0 = torch.arange(len(d0))
    keep = nn10[nn01] == idx0
    return idx0[keep].numpy(), nn01[keep].numpy(), sim[idx0, nn01][keep].numpy()


@contextlib.contextmanager
def _opencv_threads(count: int) -> Iterator[None]:
    """OpenCV's own thread pool set to `count` inside the block, restored after: the dense scores and polishes
    already run on one worker per core (OpenCV's row split does not change the values)."""
    previous = cv2.getNumThreads()
    cv2.setNumThreads(count)
    try:
        yield
    finally:
        cv2.setNumThreads(previous)
