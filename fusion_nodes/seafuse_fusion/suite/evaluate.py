"""End-to-end metrics of recorded node outputs against a bag's ground truth (no ROS runtime).

Each function takes decoded messages (see outputs.read_topics) and returns a flat dict of
numbers plus the arrays the figures need. The metric definitions are the packages' own
(detector BevEvaluator, matcher PCK and per-correspondence precision), so the demo and the benchmarks agree.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seafuse_fusion.detector.bagdata import boxes_from_msg
from seafuse_fusion.detector.config import CLASSES, GridConfig
from seafuse_fusion.detector.metrics import BevEvaluator
from seafuse_fusion.matcher.bag_eval import PAIR_TOPICS, pairs_from_messages, score_correspondences, truth_of
from seafuse_fusion.matcher.correspondence_metrics import correspondence_errors, summarize
from seafuse_fusion.matcher.geometry import pck
from seafuse_fusion.matcher.ground_truth import load_rig
from seafuse_fusion.suite.outputs import by_stamp, pose_matrix, stamp_ns


def detector_metrics(pred_msgs: list, gt_msgs: list, cfg=None) -> dict:
    """mAP_BEV@0.5 / mIoU_BEV of the node's boxes against /gt/boxes, frames paired by stamp; `cfg`: the
    network's DetectorConfig (classes, grid, FOV), default the simulator's."""
    classes, grid = (CLASSES, GridConfig()) if cfg is None else (cfg.classes, cfg.grid)
    hfov = 70.0 if cfg is None else cfg.model.nominal_hfov_deg
    evaluator = BevEvaluator(classes=classes, grid=grid, hfov_deg=hfov)
    gt = by_stamp(gt_msgs)
    best = (None, None, -1)
    for msg in pred_msgs:
        gt_msg = gt.get(stamp_ns(msg))
        if gt_msg is None:
            continue
        p, g = boxes_from_msg(msg, classes), boxes_from_msg(gt_msg, classes)
        evaluator.add(p, g)
        if len(g) > best[2]:
            best = (p, g, len(g))
    res = evaluator.result()
    return {
        "map_bev50": res["map_bev50"],
        "miou_bev": res["miou_bev"],
        "frames": res["frames"],
        "camera_only_frames": int(sum(bool(m.camera_only) for m in pred_msgs)),
        "example": (best[0], best[1]),
    }


def _relative_positions(poses: list[np.ndarray]) -> np.ndarray:
    first_inv = np.linalg.inv(poses[0])
    return np.array([(first_inv @ p)[:3, 3] for p in poses])


def trajectory_metrics(odom_msgs: list, gt_msgs: list) -> dict:
    """ATE RMSE and end-point drift (% of path length) of /icp/odom vs /gt/odom, both expressed
    relative to their first pose (the odometry starts at its own origin)."""
    gt = by_stamp(gt_msgs)
    pairs = [(pose_matrix(m.pose.pose), pose_matrix(gt[stamp_ns(m)].pose.pose)) for m in odom_msgs if stamp_ns(m) in gt]
    if len(pairs) < 2:
        return {"frames": len(pairs), "ate_rmse_m": float("nan"), "drift_pct": float("nan"), "path_m": 0.0}
    est = _relative_positions([p for p, _ in pairs])
    ref = _relative_positions([g for _, g in pairs])
    err = np.linalg.norm(est - ref, axis=1)
    path = float(np.sum(np.linalg.norm(np.diff(ref, axis=0), axis=1)))
    return {
        "frames": len(pairs),
        "ate_rmse_m": float(np.sqrt(np.mean(err**2))),
        "final_error_m": float(err[-1]),
        "path_m": path,
        "drift_pct": float(100.0 * err[-1] / path) if path > 0 else float("nan"),
        "est_xy": est[:, :2],
        "ref_xy": ref[:, :2],
    }


def matcher_metrics(hom_msgs: list, gt_msgs: list, *, size0: tuple[int, int], size1: tuple[int, int]) -> dict:
    """Mean PCK@1/3/5 % of /matcher/homography vs /gt/homography (failed fits score 0)."""
    gt = by_stamp(gt_msgs)
    scores, ok = [], 0
    for msg in hom_msgs:
        gt_msg = gt.get(stamp_ns(msg))
        if gt_msg is None:
            continue
        h_gt = np.asarray(gt_msg.h, np.float64).reshape(3, 3)
        h_pred = np.asarray(msg.h, np.float64).reshape(3, 3) if msg.status == 0 else None
        ok += msg.status == 0
        scores.append(pck(h_pred, h_gt, size0=size0, size1=size1))
    if not scores:
        return {"pairs": 0, "pck1": 0.0, "pck3": 0.0, "pck5": 0.0, "ok_ratio": 0.0}
    out = {k: float(np.mean([s[k] for s in scores])) for k in ("pck1", "pck3", "pck5")}
    out.update(pairs=len(scores), ok_ratio=ok / len(scores))
    return out


CORRESPONDENCE_KEYS = ("precision1", "precision3", "precision5", "inlier_precision3", "correct_per_pair",
                       "min_correct", "matches", "scorable", "no_depth", "outside")  # fmt: skip
"""The per-correspondence figures of the report (correspondence_metrics.summarize)."""


def correspondence_metrics(corr_msgs: list, inp: dict, sensors_file: str | Path) -> dict:
    """Precision at 1 / 3 / 5 px of the ambient image (% of the scorable published correspondences), correct
    (<= 3 px) correspondences per pair and the counts, of recorded /matcher/correspondences against the ground
    truth of the input bag (its camera depth, sensors.yaml and /gt/odom: matcher/ground_truth.py), pairs by the
    camera stamp; "example": the pair with the most scorable correspondences (pair, kpts0, kpts1, errors [N] px,
    NaN unscorable) for the figure, None without one."""
    rig = load_rig(sensors_file)
    pairs = pairs_from_messages(rig, {topic: by_stamp(inp.get(topic, [])) for topic in PAIR_TOPICS})
    by_camera = {p.stamp_ns: p for p in pairs}
    scores, example = [], None
    for msg in corr_msgs:
        pair = by_camera.get(stamp_ns(msg))
        if pair is None:
            continue
        kpts0 = np.asarray(msg.keypoints_0, np.float64).reshape(-1, 2)
        kpts1 = np.asarray(msg.keypoints_1, np.float64).reshape(-1, 2)
        score = score_correspondences(rig, pair, kpts0, kpts1, np.asarray(msg.inliers, bool))
        scores.append(score)
        if example is None or score.scorable > example[0]:
            example = (score.scorable, pair, kpts0, kpts1)
    out = {k: v for k, v in summarize(scores).items() if k in CORRESPONDENCE_KEYS}
    out["scored_pairs"] = len(scores)
    out["example"] = None
    if example is not None:
        _, pair, kpts0, kpts1 = example
        wrap = rig.ambient.width if rig.ambient.panoramic else None
        truth = truth_of(rig, pair, kpts0)
        errors = correspondence_errors(kpts1=kpts1, truth=truth, wrap_width=wrap)
        out["example"] = {"pair": pair, "kpts0": kpts0, "kpts1": kpts1, "truth": truth.uv, "errors": errors,
                          "panoramic": rig.ambient.panoramic, "aspect": _pixel_aspect(rig.ambient)}  # fmt: skip
    return out


def _pixel_aspect(ambient) -> float:
    """Height / width of an ambient pixel in angle (a panorama's rows are several columns tall), 1 for a pinhole."""
    if not ambient.panoramic:
        return 1.0
    row = (ambient.elevations[0] - ambient.elevations[-1]) / max(ambient.height - 1, 1)
    column = (ambient.azimuths[0] - ambient.azimuths[-1]) / max(ambient.width - 1, 1)
    return float(row / column)


def recon_metrics(status_msgs: list) -> dict:
    """PSNR curve and final numbers from /recon/status."""
    if not status_msgs:
        return {"reports": 0, "heldout_psnr": float("nan")}
    t0 = stamp_ns(status_msgs[0])
    curve = np.array([[(stamp_ns(m) - t0) / 1e9, m.iteration, m.heldout_psnr] for m in status_msgs], np.float64)
    finite = curve[np.isfinite(curve[:, 2])]
    last = status_msgs[-1]
    return {
        "reports": len(status_msgs),
        "iterations": int(last.iteration),
        "keyframes": int(last.num_keyframes),
        "heldout_psnr": float(finite[-1, 2]) if len(finite) else float("nan"),
        "best_psnr": float(finite[:, 2].max()) if len(finite) else float("nan"),
        "rss_mb": float(last.rss_bytes) / 2**20,
        "curve": curve,
    }


def mesh_metrics(triangles: np.ndarray, bag_dir: str | Path, *, samples: int = 30000) -> dict:
    """Chamfer-L1 of the trainer's mesh (triangles [T x 3 x 3], map frame) against the bag's scene_mesh.ply
    where the rig measured it: ground truth inside some camera's view and within that frame's LiDAR range;
    coverage: the fraction of that ground truth within 2 % of its extent of the mesh."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    from seafuse_recon.export import seen_by
    from seafuse_recon.metrics import chamfer_l1, sample_mesh
    from seafuse_recon.ros.bag_data import load_bag

    gt_mesh = o3d.io.read_triangle_mesh(str(Path(bag_dir) / "scene_mesh.ply"))
    gt = sample_mesh(np.asarray(gt_mesh.vertices), np.asarray(gt_mesh.triangles), 4 * samples)
    train, test = load_bag(bag_dir, ambient=False)
    ranged = [f for f in train + test if f.depth is not None and (f.depth > 0).any()]
    cameras = [(f.intrinsics, f.c2w, f.size[1], f.size[0]) for f in ranged]
    gt = gt[seen_by(gt, cameras, max_depths=[float(f.depth.max()) for f in ranged])]
    extent = float(np.ptp(gt, axis=0).max()) if len(gt) else float("nan")
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    faces = np.arange(3 * len(tri)).reshape(-1, 3)
    pred = sample_mesh(tri.reshape(-1, 3), faces, samples) if len(tri) else np.zeros((0, 3))
    chamfer = chamfer_l1(pred, gt)
    covered = float((cKDTree(pred).query(gt)[0] <= 0.02 * extent).mean()) if len(pred) and len(gt) else 0.0
    return {"mesh_chamfer_m": chamfer, "mesh_chamfer_pct_extent": 100.0 * chamfer / extent,
            "mesh_coverage_pct": 100.0 * covered, "seen_extent_m": extent}  # fmt: skip


def cloud_registration_metrics(reg_msgs: list) -> dict:
    """Paper 002's check of the trainer's surface cloud against the LiDAR map (the ICP node's /icp/registration of
    /recon/cloud, source and target both map): the last one's inlier RMSE, fitness and pose correction."""
    from scipy.spatial.transform import Rotation

    if not reg_msgs:
        return {"nerf_registrations": 0}
    last = reg_msgs[-1]
    t = np.asarray(last.transform, dtype=np.float64).reshape(4, 4)
    return {
        "nerf_registrations": len(reg_msgs),
        "nerf_rmse_m": float(last.inlier_rmse),
        "nerf_fitness_pct": 100.0 * float(last.fitness),
        "nerf_correction_m": float(np.linalg.norm(t[:3, 3])),
        "nerf_correction_deg": float(np.degrees(Rotation.from_matrix(t[:3, :3]).magnitude())),
    }
