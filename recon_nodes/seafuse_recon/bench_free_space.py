"""Harbor's exported cloud and mesh with and without carving the space the LiDAR found empty: one model trained
as the USV suite's trainer runs it (profile `budget`, navigation poses /camera/pose, LiDAR depth, the box
measured with frames.box_margin, a fixed step count), both exports scored against the scene mesh in that box.

    python -m seafuse_recon.bench_free_space [--steps 900] [--threads 1] [--out out/bench_recon_free_space.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
from scipy.spatial import cKDTree

from seafuse_recon.bench_modes import suite_trainer
from seafuse_recon.export import seen_by
from seafuse_recon.exporter import extract_mesh, surface_cloud, training_cameras
from seafuse_recon.metrics import sample_mesh
from seafuse_recon.trainer import Trainer

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "data" / "harbor"


def export_scores(trainer: Trainer, truth: np.ndarray, *, carve: bool) -> dict:
    """Cloud and mesh as exported (carve or not) against truth [N x 3]: how much of the cloud lies above the
    cameras (the sky's surface), and the mesh's accuracy (mesh -> truth), completeness (truth -> mesh) in metres."""
    cloud, _ = surface_cloud(trainer, carve=carve)
    verts, faces = extract_mesh(trainer, cloud=cloud, carve=carve)
    mesh = sample_mesh(verts, faces, 30000) if len(faces) else np.zeros((0, 3))
    camera_z = np.mean([c2w[2, 3] for _, c2w, _, _ in training_cameras(trainer)])
    accuracy = cKDTree(truth).query(mesh)[0] if len(mesh) else np.array([np.inf])
    completeness = cKDTree(mesh).query(truth)[0] if len(mesh) else np.array([np.inf])
    return {"carve": carve, "cloud_points": len(cloud), "cloud_above_cameras_pct": 100.0 * float(np.mean(cloud[:, 2] > camera_z)),
            "mesh_faces": len(faces), "accuracy_m": float(accuracy.mean()), "accuracy_within_0.5m_pct": 100.0 * float(np.mean(accuracy < 0.5)),
            "completeness_m": float(completeness.mean()), "chamfer_l1_m": float(0.5 * (accuracy.mean() + completeness.mean()))}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=900, help="training steps (the demo's harbor trainer: ~900)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the suites run 1)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_recon_free_space.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    trainer, train, test = suite_trainer("harbor", {})
    trainer.fit(seconds=1e9, max_steps=args.steps)
    held_out = trainer.evaluate(test)
    gt = o3d.io.read_triangle_mesh(str(BAG / "scene_mesh.ply"))
    truth = sample_mesh(np.asarray(gt.vertices), np.asarray(gt.triangles), 200000)
    box = trainer.model_aabb.double().numpy()
    truth = truth[seen_by(truth, training_cameras(trainer)) & ((truth >= box[0]) & (truth <= box[1])).all(axis=1)]
    rows = [export_scores(trainer, truth, carve=carve) for carve in (False, True)]
    report = {"steps": trainer.step_count, "heldout_psnr": held_out.psnr, "free_pixels_pct": 100.0 * float(
        np.mean([(f.free_range > 0).mean() for f in train if f.free_range is not None])), "rows": rows}  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=2, default=float))
    print(
        f"harbor, {report['steps']} steps, held-out PSNR {held_out.psnr:.2f} dB, free pixels {report['free_pixels_pct']:.1f} %"
    )
    print("export        cloud  above cams  faces  accuracy  within 0.5 m  completeness  Chamfer-L1")
    for r in rows:
        print(f"{'carved' if r['carve'] else 'not carved':12s} {r['cloud_points']:6d} {r['cloud_above_cameras_pct']:8.1f} % "
              f"{r['mesh_faces']:6d} {r['accuracy_m']:7.2f} m {r['accuracy_within_0.5m_pct']:10.1f} % "
              f"{r['completeness_m']:10.2f} m {r['chamfer_l1_m']:9.2f} m")  # fmt: skip
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
