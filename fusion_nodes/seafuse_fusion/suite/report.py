"""Evaluate one replayed scene (recorded outputs vs the input bag's ground truth), draw its
figures and write the HTML report. No ROS runtime: bags are decoded with the rosbags typestore."""

from __future__ import annotations

import functools
import html
import json
import math
from pathlib import Path

import numpy as np

from seafuse_fusion.suite import evaluate, figures
from seafuse_fusion.suite.outputs import by_stamp, cloud_xyz, image_array, read_topics, stamp_ns

OUTPUT_TOPICS = [
    "/recon/status", "/recon/preview/image", "/recon/preview/depth", "/recon/mesh", "/recon/cloud",
    "/matcher/homography", "/matcher/correspondences", "/matcher/overlay", "/detector/boxes", "/icp/odom",
    "/icp/local_map", "/icp/registered_scan", "/icp/registration",
]  # fmt: skip
GT_TOPICS = ["/gt/boxes", "/gt/odom", "/gt/homography", "/gt/depth", "/camera/image_raw", "/lidar/ambient"]


def _last(msgs: dict, topic: str):
    return msgs[topic][-1] if msgs.get(topic) else None


def _recon_section(out: dict, inp: dict, fig_dir: Path, scene: str, *, bag_dir: Path | None = None) -> dict:
    """Held-out PSNR from /recon/status, the last preview beside its camera image, and the last mesh, scored
    against the bag's scene_mesh.ply where the rig measured it (when `bag_dir` has one)."""
    metrics = evaluate.recon_metrics(out.get("/recon/status", []))
    figs = []
    if metrics.get("reports"):
        figs.append(
            figures.psnr_curve(metrics.pop("curve"), fig_dir / f"{scene}_recon_psnr.png", f"{scene}: held-out PSNR")
        )
    preview = _last(out, "/recon/preview/image")
    if preview is not None:
        gt = by_stamp(inp.get("/camera/image_raw", [])).get(stamp_ns(preview))
        images, titles = [image_array(preview)], ["NeRF render (held-out view)"]
        if gt is not None:
            images.insert(0, image_array(gt))
            titles.insert(0, "camera (ground truth)")
        depths, depth_titles = [], []
        depth = _last(out, "/recon/preview/depth")
        if depth is not None:
            depths.append(image_array(depth))
            depth_titles.append("rendered depth")
            truth = by_stamp(inp.get("/gt/depth", [])).get(stamp_ns(depth))
            if truth is not None:  # the simulator's depth: the rendered geometry, not only its colour, checked
                depths.append(image_array(truth))
                depth_titles.append("true depth")
        path = fig_dir / f"{scene}_recon_render.png"
        figs.append(figures.render_view(images, titles, depths, depth_titles, path) if depths
                    else figures.side_by_side(images, titles, path))  # fmt: skip
    mesh = _last(out, "/recon/mesh")
    if mesh is not None and len(mesh.points):
        verts = np.array([[p.x, p.y, p.z] for p in mesh.points])
        figs.append(figures.mesh_view(verts, fig_dir / f"{scene}_recon_mesh.png", f"{scene}: reconstructed mesh"))
        metrics["mesh_triangles"] = len(verts) // 3
        if bag_dir is not None and (bag_dir / "scene_mesh.ply").is_file():
            metrics.update(evaluate.mesh_metrics(verts, bag_dir))
    cloud = _last(out, "/recon/cloud")
    metrics["cloud_points"] = len(cloud_xyz(cloud)) if cloud is not None else 0
    return {"metrics": metrics, "figures": figs}


def _matcher_section(out: dict, inp: dict, fig_dir: Path, scene: str, *, sensors_file: Path | None = None) -> dict:
    """PCK of /matcher/homography where the bag has /gt/homography; with the bag's sensors.yaml and /gt/depth,
    precision at 1 / 3 / 5 px of /matcher/correspondences against the depth-based ground truth and its figure."""
    cams, ambs = inp.get("/camera/image_raw", []), inp.get("/lidar/ambient", [])
    if not (cams and ambs and inp.get("/gt/homography")):
        metrics = {"pairs": len(out.get("/matcher/homography", [])), "note": "no ground-truth homography in this bag"}
    else:
        size0, size1 = (cams[0].width, cams[0].height), (ambs[0].width, ambs[0].height)
        metrics = evaluate.matcher_metrics(
            out.get("/matcher/homography", []), inp["/gt/homography"], size0=size0, size1=size1
        )
    figs = []
    corr = out.get("/matcher/correspondences", [])
    if corr and inp.get("/gt/depth") and sensors_file is not None and Path(sensors_file).is_file():
        accuracy = evaluate.correspondence_metrics(corr, inp, sensors_file)
        example = accuracy.pop("example")
        metrics.update(accuracy)
        if example is not None:
            title = (f"{scene}: correspondences vs ground truth (green <= 3 px, red wrong, grey unscorable)\n"
                     f"precision@1/3/5 px {accuracy['precision1']:.1f} / {accuracy['precision3']:.1f} / "
                     f"{accuracy['precision5']:.1f} %, {accuracy['correct_per_pair']:.0f} correct a pair")  # fmt: skip
            figs.append(figures.correspondences(example, fig_dir / f"{scene}_matcher_truth.png", title))
    overlay = _last(out, "/matcher/overlay")
    if overlay is not None:
        title = f"matches (PCK@5% {metrics['pck5']:.1f})" if "pck5" in metrics else "matches"
        figs.append(figures.side_by_side([image_array(overlay)], [title], fig_dir / f"{scene}_matcher_overlay.png"))
    return {"metrics": metrics, "figures": figs}


def _detector_section(out: dict, inp: dict, fig_dir: Path, scene: str) -> dict:
    if not inp.get("/gt/boxes"):
        return {
            "metrics": {"frames": len(out.get("/detector/boxes", [])), "note": "no ground-truth boxes"},
            "figures": [],
        }
    metrics = evaluate.detector_metrics(out.get("/detector/boxes", []), inp["/gt/boxes"])
    pred, gt = metrics.pop("example")
    title = f"{scene}: BEV boxes (mAP@0.5 {metrics['map_bev50']:.1f})"
    return {"metrics": metrics, "figures": [figures.bev_boxes(pred, gt, fig_dir / f"{scene}_detector_bev.png", title)]}


def evaluate_real_detector(scene: str, input_bag: Path, output_bag: Path, fig_dir: Path, cfg) -> dict:
    """{"detector": {"metrics", "figures"}} of the detector node replayed on an imported real-data bag
    (Astyx): AP_BEV@0.5 of its boxes for the network's classes, and one BEV figure with the radar returns."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    out = read_topics(output_bag, ["/detector/boxes"])
    inp = read_topics(input_bag, ["/gt/boxes", "/radar/points"])
    metrics = evaluate.detector_metrics(out.get("/detector/boxes", []), inp.get("/gt/boxes", []), cfg)
    pred, gt = metrics.pop("example")
    metrics["ap_bev50_" + cfg.classes[0]] = metrics.pop("map_bev50")
    stamp = next(
        (
            stamp_ns(m)
            for m in inp.get("/gt/boxes", [])
            if len(evaluate.boxes_from_msg(m, cfg.classes)) == len(gt or [])
        ),
        None,
    )
    radar = by_stamp(inp.get("/radar/points", [])).get(stamp)
    title = f"{scene}: real radar, {cfg.classes[0]} AP_BEV@0.5 {metrics['ap_bev50_' + cfg.classes[0]]:.1f} %"
    figure = figures.bev_boxes(pred, gt, fig_dir / f"{scene}_detector_bev.png", title, extent=(cfg.grid.x_max, cfg.grid.y_half),
                               points=None if radar is None else cloud_xyz(radar))  # fmt: skip
    return {"detector": {"metrics": metrics, "figures": [figure]}}


def _icp_section(out: dict, inp: dict, fig_dir: Path, scene: str) -> dict:
    metrics = evaluate.trajectory_metrics(out.get("/icp/odom", []), inp.get("/gt/odom", []))
    figs = []
    if "est_xy" in metrics:
        title = f"{scene}: odometry (drift {metrics['drift_pct']:.2f} %)"
        figs.append(
            figures.trajectory(metrics.pop("est_xy"), metrics.pop("ref_xy"), fig_dir / f"{scene}_icp_traj.png", title)
        )
    local_map, scan = _last(out, "/icp/local_map"), _last(out, "/icp/registered_scan")
    if local_map is not None and scan is not None:
        figs.append(
            figures.registration_overlay(
                cloud_xyz(local_map), cloud_xyz(scan), fig_dir / f"{scene}_icp_overlay.png", f"{scene}: scan on map"
            )
        )
    regs = out.get("/icp/registration", [])
    scans = [r for r in regs if r.source_frame != r.target_frame]
    if scans:
        metrics["degenerate_frames"] = int(sum(bool(r.degenerate) for r in scans))
    metrics.update(evaluate.cloud_registration_metrics([r for r in regs if r.source_frame == r.target_frame]))
    return {"metrics": metrics, "figures": figs}


SECTIONS = {"recon": _recon_section, "matcher": _matcher_section, "detector": _detector_section, "icp": _icp_section}


def evaluate_scene(scene: str, input_bag: Path, output_bag: Path, fig_dir: Path) -> dict:
    """{node: {"metrics": {...}, "figures": [png names]}} for one replayed scene."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    out = read_topics(output_bag, OUTPUT_TOPICS)
    inp = read_topics(input_bag, GT_TOPICS)
    sections = dict(SECTIONS, matcher=functools.partial(_matcher_section, sensors_file=input_bag / "sensors.yaml"),
                    recon=functools.partial(_recon_section, bag_dir=input_bag))  # fmt: skip
    return {node: section(out, inp, fig_dir, scene) for node, section in sections.items()}


def _fmt(value) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def write_html(results: dict, out_dir: Path, header: dict) -> Path:
    """results: {scene: {node: {"metrics", "figures"}}} -> out_dir/report.html (+ report.json)."""
    parts = [
        "<html><head><meta charset='utf-8'><title>SeaFuse demo report</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}img{max-width:48%;margin:4px}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}</style></head><body>",
        "<h1>SeaFuse demo report</h1>",
        "<p>" + html.escape(", ".join(f"{k}: {v}" for k, v in header.items())) + "</p>",
    ]
    for scene, nodes in results.items():
        parts.append(f"<h2>{html.escape(scene)}</h2>")
        for node, section in nodes.items():
            rows = "".join(
                f"<tr><td>{html.escape(k)}</td><td>{html.escape(_fmt(v))}</td></tr>"
                for k, v in section["metrics"].items()
            )
            parts.append(f"<h3>{node}</h3><table>{rows}</table>")
            parts.extend(f"<img src='{html.escape(f)}'>" for f in section["figures"])
    parts.append("</body></html>")
    path = out_dir / "report.html"
    path.write_text("\n".join(parts))
    plain = {s: {n: sec["metrics"] for n, sec in nodes.items()} for s, nodes in results.items()}
    (out_dir / "report.json").write_text(json.dumps({"header": header, "results": plain}, indent=2, default=float))
    return path
