"""The matcher as the node runs it on a simulated bag's camera / ambient pairs (the panorama cropped to the camera
sector, correspondences back in panorama columns), each published correspondence scored against its ground
truth (`ground_truth.py`: camera depth, true extrinsics, the ambient projection model): precision at 1 / 3 / 5 px,
correct correspondences per pair, and the latency per pair (median, p90, max). Decodes bags without a ROS runtime
(the rosbags typestore)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.decoded import cloud_fields, image_array, stamp_ns

from .correspondence_metrics import PairScore, score_pair, summarize
from .geometry import pck
from .ground_truth import GroundTruth, Rig, ground_truth_positions, load_rig, sweep_motion
from .matching_config import MatchingConfig
from .panorama import PanoramaConfig
from .pipeline import CrossModalPipeline
from .publish import Published, match_for_publication
from .tracking import FitTracker, TrackingConfig

PAIR_TOPICS = ("/camera/image_raw", "/lidar/ambient", "/gt/depth", "/gt/odom", "/gt/homography", "/lidar/points")
"""What a bag pair needs: the two images, the camera depth, the true twist (the sweep), where the bag has one the
plane-induced homography (tidal_flat), and the LiDAR scan (a panorama's range)."""


@dataclass
class BagPair:
    """One camera / ambient pair of a simulated bag with its ground truth inputs."""

    stamp_ns: int
    image0: np.ndarray
    """[H x W x 3] camera image (rgb8)."""
    image1: np.ndarray
    """The ambient image as recorded (a panorama uncropped)."""
    depth: np.ndarray
    """[H x W] camera z-depth, metres (0 = no hit)."""
    sweep: np.ndarray | None
    """[4 x 4] ambient sensor pose at the panorama sweep's end in its frame at the stamp (`sweep_motion`)."""
    homography: np.ndarray | None
    """[3 x 3] true camera -> ambient homography (/gt/homography), None where the bag has none."""
    lidar_points: np.ndarray | None
    """[M x 3] the LiDAR scan of the stamp (/lidar/points, LiDAR frame, m), None where the bag has none."""


def _twist(odom) -> tuple[np.ndarray, np.ndarray]:
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    return np.array([lin.x, lin.y, lin.z]), np.array([ang.x, ang.y, ang.z])


def read_messages(bag_dir: str | Path, topics: tuple[str, ...]) -> dict[str, dict[int, object]]:
    """{topic: {header stamp: decoded message}} of the topics present in a bag."""
    store, out = typestore(), {t: {} for t in topics}
    with BagReader(bag_dir) as reader:
        for m in reader.messages([t for t in topics if t in reader.topics]):
            msg = store.deserialize_cdr(m.data, m.msgtype)
            out[m.topic][stamp_ns(msg)] = msg
    return out


def pairs_from_messages(rig: Rig, msgs: dict[str, dict[int, object]], *, limit: int | None = None) -> list[BagPair]:
    """Bag pairs (camera stamp order) from decoded messages: the stamps with a camera image, an ambient image and
    a depth image; the first `limit` of them (all when None)."""
    stamps = sorted(set(msgs["/camera/image_raw"]) & set(msgs["/lidar/ambient"]) & set(msgs["/gt/depth"]))
    pairs = []
    for stamp in stamps[:limit]:
        odom, hom = msgs.get("/gt/odom", {}).get(stamp), msgs.get("/gt/homography", {}).get(stamp)
        cloud = msgs.get("/lidar/points", {}).get(stamp)
        sweep = None
        if rig.ambient.panoramic and odom is not None:
            velocity, angular = _twist(odom)
            sweep = sweep_motion(rig=rig, velocity=velocity, angular_velocity=angular)
        pairs.append(BagPair(stamp, image_array(msgs["/camera/image_raw"][stamp]), image_array(msgs["/lidar/ambient"][stamp]),
                             image_array(msgs["/gt/depth"][stamp]), sweep,
                             None if hom is None else np.asarray(hom.h, np.float64).reshape(3, 3),
                             None if cloud is None else cloud_fields(cloud, ("x", "y", "z")).astype(np.float64)))  # fmt: skip
    return pairs


def load_bag_pairs(bag_dir: str | Path, *, limit: int | None = None) -> tuple[Rig, list[BagPair]]:
    """The rig (the bag's sensors.yaml) and the first `limit` pairs of a simulated bag (all when None).

    Raises:
        ConfigError: the bag has no usable sensors.yaml (`ground_truth.load_rig`).
    """
    rig = load_rig(Path(bag_dir) / "sensors.yaml")
    return rig, pairs_from_messages(rig, read_messages(bag_dir, PAIR_TOPICS), limit=limit)


def truth_of(rig: Rig, pair: BagPair, kpts0: np.ndarray) -> GroundTruth:
    """Ground truth of camera points `kpts0` [N x 2] of a pair."""
    return ground_truth_positions(points=np.asarray(kpts0, np.float64).reshape(-1, 2), depth=pair.depth, rig=rig,
                                  sweep=pair.sweep)  # fmt: skip


def score_correspondences(rig: Rig, pair: BagPair, kpts0: np.ndarray, kpts1: np.ndarray,
                          inliers: np.ndarray | None = None) -> PairScore:  # fmt: skip
    """A pair's published correspondences (camera px, ambient px as published, inlier flags) against ground truth."""
    wrap = rig.ambient.width if rig.ambient.panoramic else None
    return score_pair(kpts1=kpts1, truth=truth_of(rig, pair, kpts0), inliers=inliers, wrap_width=wrap)


def match_as_node(matcher, pair: BagPair, panorama: PanoramaConfig) -> Published:
    """Match one pair as the node does (`publish.match_for_publication`, with the pair's LiDAR scan): `matcher` a
    FitTracker (tracking) or a CrossModalPipeline (every pair on its own)."""
    return match_for_publication(matcher, pair.image0, pair.image1, panorama, lidar_points=pair.lidar_points)


def latency(ms: list[float]) -> dict:
    """Median, p90 and max of per-pair wall times, milliseconds."""
    values = np.asarray(ms, np.float64)
    if not len(values):
        return {"ms_median": float("nan"), "ms_p90": float("nan"), "ms_max": float("nan")}
    return {"ms_median": float(np.median(values)), "ms_p90": float(np.percentile(values, 90)),
            "ms_max": float(values.max())}  # fmt: skip


def evaluate_bag(
    rig: Rig,
    pairs: list[BagPair],
    *,
    matching: MatchingConfig | None = None,
    tracking: TrackingConfig | None = None,
    panorama: PanoramaConfig | None = None,
    net=None,
) -> dict:
    """Precision at 1 / 3 / 5 px (%), correct correspondences per pair and latency (ms) of the node's configuration
    over a bag's pairs in stamp order; `tracking` None or disabled searches every pair; PCK@1/3/5 % too where the bag
    has a ground-truth homography."""
    pipeline = CrossModalPipeline(matching or MatchingConfig(), net=net)
    tracking = tracking or TrackingConfig(enabled=False)
    matcher = FitTracker(pipeline, tracking) if tracking.enabled else pipeline
    panorama = panorama or PanoramaConfig()
    scores, times, searched, pcks = [], [], 0, []
    for pair in pairs:
        out = match_as_node(matcher, pair, panorama)
        scores.append(score_correspondences(rig, pair, out.kpts0, out.kpts1, out.inliers))
        times.append(out.ms)
        searched += out.searched
        if pair.homography is not None:
            size0, size1 = pair.image0.shape[1::-1], pair.image1.shape[1::-1]
            pcks.append(pck(out.H, pair.homography, size0=size0, size1=size1))
    report = summarize(scores)
    report.update(latency(times), searched=searched)
    if pcks:
        report.update({k: float(np.mean([p[k] for p in pcks])) for k in ("pck1", "pck3", "pck5")})
    return report
