"""`make bench-recon`: held-out PSNR/SSIM vs training time, rays/s, depth error, mesh Chamfer-L1,
ablation (density / +SDF / +LiDAR / full), pose recovery from injected noise, peak RSS; baseline:
vanilla PE NeRF (8 x 256, coarse + fine) in the same harness and budget. Scenes: the tidal_flat and
underwater bags, a synthetic transforms.json folder, and the real fox photos (at 120 and 600 s);
on tidal_flat and the fox the rays/s of the step's implementations side by side (ENCODINGS).

    python -m seafuse_recon.bench [--budgets 30,120,600] [--ablation-budget 30] [--pose-budgets 120,300]
                                  [--mesh-budgets 120,300] [--eval-frames 2] [--scenes S,..]
                                  [--throughput-seconds 30] [--quick] [--out F]

The hash model is also evaluated at the finer `EARLY` times, which resolve when it first reaches the
issue's 25 dB; the vanilla baseline (whose held-out renders take minutes each) only at the budgets.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from seafuse_common.config import from_flat
from seafuse_common.paths import real_data_dir
from seafuse_recon.cameras import relative_pose_error, se3_exp
from seafuse_recon.config import PRESETS, ReconConfig
from seafuse_recon.data import Frame, declared_box
from seafuse_recon.metrics import chamfer_l1, sample_mesh
from seafuse_recon.trainer import Trainer

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / "bags" / "data"
MAIN = {"field.mode": "density", "loss.depth_weight": 0.1, "field.ambient_head": False}
EARLY = (5.0, 10.0, 15.0, 20.0, 25.0)
"""Extra evaluation times of the hash model, seconds (time to 25 dB)."""
TARGET_PSNR = (25.0, 28.0)


def config(values: dict, threads: int) -> ReconConfig:
    return from_flat(ReconConfig, {**values, "threads": threads})


def load_scene(name: str, tmp: Path):
    if name == "fox":  # real photos (instant-ngp's fox), every 8th view held out, at the downscale 8
        from seafuse_recon.data import load_transforms

        train, test = load_transforms(real_data_dir() / "instant_ngp_fox", downscale=8, min_frames=3)
        return train, test, None
    if name == "synthetic":
        from seafuse_recon.data import load_transforms
        from seafuse_recon.synthetic import write_dataset

        folder = write_dataset(tmp / "synthetic", num_frames=32, width=160, height=120)
        train, test = load_transforms(folder)
        return train, test, folder / "scene_mesh.ply"
    from seafuse_recon.ros.bag_data import load_bag

    train, test = load_bag(BAGS / name, ambient=name == "tidal_flat")
    return train, test, BAGS / name / "scene_mesh.ply"


def run(
    train, test, values, *, budgets, threads, model="hash", eval_frames=2, mesh_path=None, aabb=None
) -> tuple[Trainer, list[dict]]:
    """Train for max(budgets) seconds (in `aabb`, default the measured box), evaluating held-out views (and with
    mesh_path the mesh Chamfer, `mesh_chamfer`) as each budget passes."""
    trainer = Trainer.from_frames(config(values, threads), train, model=model, aabb=aabb)
    rows = []

    def evaluate(t):
        ev = trainer.evaluate(test, max_frames=eval_frames)
        rows.append({"budget_s": t, "psnr": ev.psnr, "ssim": ev.ssim, "depth_error_m": ev.depth_error_m,
                     "steps": trainer.step_count, "rays_per_second": trainer.rays_per_second})  # fmt: skip
        if mesh_path is not None:
            rows[-1].update(mesh_chamfer(trainer, mesh_path))
        print(f"    {model:7s} t={t:5.0f}s steps={trainer.step_count:5d} PSNR={ev.psnr:6.2f} SSIM={ev.ssim:.3f} "
              f"depth={ev.depth_error_m:6.2f} m rays/s={trainer.rays_per_second:7.0f}", flush=True)  # fmt: skip

    trainer.fit(seconds=max(budgets), checkpoints=budgets, on_checkpoint=evaluate)
    return trainer, rows


ENCODINGS = {
    "pytorch fp32": {"fused": False, "field.mixed_precision": False},
    "fused fp32": {"fused": True, "field.mixed_precision": False},
    "fused + bf16 MLPs (default)": {"fused": True},
}
"""Implementations of the same step timed by `throughput`: the hash encoding in PyTorch or fused (hash_kernel.cpp),
the MLPs in float32 or bfloat16 (field.mixed_precision, where the CPU has native bf16)."""


def throughput(train, values: dict, *, seconds: float, threads: int, slices: int = 6) -> dict:
    """Rays/s of each ENCODINGS variant trained `seconds` on the same frames, in `slices` round-robin turns (a
    slower stretch of a shared machine then slows every variant alike)."""
    trainers = {}
    for name, variant in ENCODINGS.items():
        opts = {k: v for k, v in variant.items() if k != "fused"}
        trainers[name] = Trainer.from_frames(config({**values, **opts}, threads), train)
        trainers[name].model.field.encoding.use_fused = variant["fused"]
    for turn in range(1, slices + 1):
        for trainer in trainers.values():
            trainer.fit(seconds=seconds * turn / slices)
    rows = {}
    for name, trainer in trainers.items():
        rows[name] = {"rays_per_second": trainer.rays_per_second, "steps": trainer.step_count}
        print(f"    {name:28s} {trainer.rays_per_second:7.0f} rays/s ({trainer.step_count} steps)", flush=True)
    base = rows["pytorch fp32"]["rays_per_second"]
    for row in rows.values():
        row["ratio"] = row["rays_per_second"] / base
    return rows


def time_to_psnr(rows: list[dict], target: float) -> float | None:
    """First evaluated training time whose held-out PSNR reaches target (an upper bound on the
    true time, to the evaluation spacing); None when no evaluation did."""
    hits = [r["budget_s"] for r in sorted(rows, key=lambda r: r["budget_s"]) if r["psnr"] >= target]
    return hits[0] if hits else None


def mesh_chamfer(trainer, mesh_path: Path) -> dict:
    """Chamfer-L1 of the extracted mesh vs the GT mesh, both restricted to space the cameras see;
    the mesh as exported (visibility-culled when config.mesh_visibility_cull) and without the culling."""
    import open3d as o3d

    from seafuse_recon.export import seen_by, visible_faces
    from seafuse_recon.exporter import extract_mesh, training_cameras

    gt = o3d.io.read_triangle_mesh(str(mesh_path))
    gt_pts = sample_mesh(np.asarray(gt.vertices), np.asarray(gt.triangles), 60000)
    gt_pts = gt_pts[seen_by(gt_pts, training_cameras(trainer))]
    box = trainer.model_aabb.double().numpy()
    gt_pts = gt_pts[((gt_pts >= box[0]) & (gt_pts <= box[1])).all(axis=1)]
    extent = float(np.ptp(gt_pts, axis=0).max()) if len(gt_pts) else float("nan")
    verts, unculled = extract_mesh(trainer, cull=False)  # one marching pass; the culling is a face mask on it
    exported = unculled
    if len(unculled) and trainer.config.mesh_visibility_cull:
        exported = unculled[visible_faces(verts, unculled, training_cameras(trainer))]
    out: dict = {"extent_m": extent}
    for suffix, faces in (("", exported), ("_unculled", unculled)):
        pred = sample_mesh(verts, faces, 30000) if len(faces) else np.zeros((0, 3))
        cd = chamfer_l1(pred, gt_pts)
        out.update({f"chamfer_l1_m{suffix}": cd, f"chamfer_pct_extent{suffix}": 100 * cd / extent})
        out[f"faces{suffix}"] = len(faces)
    return out


def perturb(frames: list[Frame], *, rot_deg: float, trans_frac: float, seed: int) -> list[Frame]:
    """Copy of the frames with poses perturbed by rot_deg (random axis) and trans_frac of the
    mean viewing distance; the clean pose stays in gt_c2w."""
    rng = np.random.default_rng(seed)
    depths = [float(np.median(f.depth[f.depth > 0])) for f in frames if f.depth is not None and (f.depth > 0).any()]
    scale = trans_frac * (np.mean(depths) if depths else 1.0)
    out = []
    for f in frames:
        if f.modality != "rgb":
            continue
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        t = rng.normal(size=3)
        t = t / np.linalg.norm(t) * scale
        xi = torch.tensor(np.r_[t, axis * np.radians(rot_deg)][None])
        noisy = f.c2w @ se3_exp(xi)[0].numpy()
        out.append(
            Frame(image=f.image, intrinsics=f.intrinsics, c2w=noisy, depth=f.depth, gt_c2w=f.c2w, stamp_ns=f.stamp_ns)
        )
    return out


POSE_RECIPES = {
    "default": {},
    "no_chamfer_constant_lr": {"loss.chamfer_weight": 0.0, "pose.decay_steps": 0},
}
"""Pose refinement configurations of the bench (on top of MAIN + pose.refine): the shipped defaults,
and the recipe before the measured-cloud Chamfer and the learning-rate decay, as the baseline."""


def pose_recovery(train, *, budgets: list[float], threads: int, recipe: str = "default") -> dict:
    """RPE of the refined poses after each training budget (seconds), from 1 deg / 2 % noise."""
    noisy = perturb(train, rot_deg=1.0, trans_frac=0.02, seed=0)
    gt = np.stack([f.gt_c2w for f in noisy])
    before = relative_pose_error(np.stack([f.c2w for f in noisy]), gt)
    values = {**MAIN, "pose.refine": True, **POSE_RECIPES[recipe]}
    trainer = Trainer.from_frames(config(values, threads), noisy)
    rows = []

    def record(t: float) -> None:
        rot, trans = relative_pose_error(np.stack([trainer.frame_pose(s) for s in sorted(trainer.frames)]), gt)
        rows.append({"budget_s": t, "steps": trainer.step_count, "rpe_rot_deg_after": rot, "rpe_trans_m_after": trans})

    trainer.fit(seconds=max(budgets), checkpoints=budgets, on_checkpoint=record)
    return {"recipe": recipe, "rpe_rot_deg_before": before[0], "rpe_trans_m_before": before[1], "rows": rows}


def keyframe_memory(train) -> dict:
    """Bytes of 200 keyframes of this scene's size in the pixel store (measured, not estimated)."""
    from seafuse_recon.data import PixelStore

    rgb = [f for f in train if f.modality == "rgb"]
    frames = [rgb[i % len(rgb)] for i in range(200)]
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    store = PixelStore(frames)
    return {"keyframes": 200, "buffer_bytes": store.nbytes, "peak_rss_growth_bytes": 1024 * max(
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0, 0)}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budgets", default="30,120,600", help="comma-separated training budgets, seconds")
    parser.add_argument("--ablation-budget", type=float, default=30.0)
    parser.add_argument("--pose-budgets", default="120,300", help="comma-separated training times of the pose recovery")
    parser.add_argument(
        "--mesh-budgets", default="120,300", help="comma-separated training times of the meshed SDF model"
    )
    parser.add_argument("--eval-frames", type=int, default=2, help="held-out views rendered per evaluation")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--scenes", default="tidal_flat,underwater,synthetic,fox")
    parser.add_argument("--throughput-seconds", type=float, default=30.0,
                        help="training time of each encoding variant in the rays/s comparison (0 = skip)")  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="tiny budgets (smoke run of the harness)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_recon.json"))
    args = parser.parse_args(argv)
    budgets = [5.0] if args.quick else [float(b) for b in args.budgets.split(",")]
    ab_budget = 5.0 if args.quick else args.ablation_budget
    pose_budgets = [5.0] if args.quick else [float(b) for b in args.pose_budgets.split(",")]
    mesh_budgets = [5.0] if args.quick else [float(b) for b in args.mesh_budgets.split(",")]
    torch.set_num_threads(args.threads)
    report: dict = {"threads": args.threads, "budgets_s": budgets, "device": "cpu", "scenes": {}}
    t_start = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes.split(","):
            train, test, mesh = load_scene(scene, Path(tmp))
            h, w = test[0].size
            print(f"== {scene}: {len([f for f in train if f.modality == 'rgb'])} train / {len(test)} test views "
                  f"at {w} x {h}", flush=True)  # fmt: skip
            entry: dict = {"resolution": f"{w}x{h}", "train_views": len(train), "test_views": len(test)}
            main_values = {**MAIN, "field.water": scene == "underwater"}
            scene_budgets = budgets if scene == "tidal_flat" else [min(budgets)]
            if scene == "fox":  # the protocol: 120 and 600 s
                scene_budgets = [b for b in budgets if b >= 120] or budgets
            hash_budgets = sorted({*scene_budgets, *(t for t in EARLY if t < max(scene_budgets))})
            if scene != "tidal_flat" or args.quick:
                hash_budgets = scene_budgets
            # The fox protocol scores every held-out view; the bags' views take longer to render.
            common = {"threads": args.threads, "eval_frames": len(test) if scene == "fox" else args.eval_frames}
            if scene in ("tidal_flat", "fox") and args.throughput_seconds > 0:
                print(f"  rays/s: {args.throughput_seconds:.0f} s per encoding", flush=True)
                secs = 5.0 if args.quick else args.throughput_seconds
                entry["throughput"] = throughput(train, main_values, seconds=secs, threads=args.threads)
            _, entry["hash"] = run(train, test, main_values, budgets=hash_budgets, **common)
            if scene == "fox":  # what `seafuse recon fit` runs: the bounded profile in the box the capture declares
                print("  bounded profile in the declared box", flush=True)
                box = declared_box(real_data_dir() / "instant_ngp_fox", train)
                _, entry["hash bounded"] = run(
                    train, test, {**main_values, **PRESETS["bounded"]}, budgets=hash_budgets, aabb=box, **common
                )
            if scene == "tidal_flat":
                _, entry["vanilla"] = run(train, test, {}, budgets=scene_budgets, model="vanilla", **common)
                entry["time_to_psnr_s"] = {
                    f"{db:.0f}dB": {m: time_to_psnr(entry[m], db) for m in ("hash", "vanilla")} for db in TARGET_PSNR
                }
                entry["ablation"] = {}
                for name in ("density", "sdf", "sdf_lidar", "full"):
                    print(f"  ablation {name}", flush=True)
                    values = {**PRESETS[name]}
                    abl, rows = run(train, test, values, budgets=[ab_budget], **common)
                    entry["ablation"][name] = rows[-1]
                    if name == "sdf_lidar":
                        entry["mesh_ablation"] = mesh_chamfer(abl, mesh)
                        print(f"    mesh {entry['mesh_ablation']}", flush=True)
                print(f"  mesh: sdf_lidar for {', '.join(f'{b:.0f}' for b in mesh_budgets)} s", flush=True)
                _, rows = run(train, test, dict(PRESETS["sdf_lidar"]), budgets=mesh_budgets, mesh_path=mesh, **common)
                entry["mesh"] = rows
                print(f"    mesh {entry['mesh']}", flush=True)
                entry["pose"] = {}
                for recipe, budgets_s in (("default", pose_budgets), ("no_chamfer_constant_lr", pose_budgets[:1])):
                    print(f"  pose recovery: {recipe}", flush=True)
                    entry["pose"][recipe] = pose_recovery(train, budgets=budgets_s, threads=args.threads, recipe=recipe)
                    print(f"    {entry['pose'][recipe]}", flush=True)
                entry["memory_200_keyframes"] = keyframe_memory(train)
            report["scenes"][scene] = entry
    report["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    report["wall_s"] = time.time() - t_start
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=2, default=float))
    print_table(report)
    print(f"wrote {args.out}")
    return 0


def print_table(report: dict) -> None:
    print("\nscene        model        budget  PSNR   SSIM   depth_err  rays/s   (ratio PSNR vs vanilla)")
    for scene, e in report["scenes"].items():
        van = {r["budget_s"]: r for r in e.get("vanilla", [])}
        for model in ("hash", "hash bounded", "vanilla"):
            for r in e.get(model, []):
                ratio = r["psnr"] / van[r["budget_s"]]["psnr"] if r["budget_s"] in van else float("nan")
                print(f"{scene:12s} {model:12s} {r['budget_s']:6.0f} {r['psnr']:6.2f} {r['ssim']:6.3f} "
                      f"{r['depth_error_m']:9.2f} {r['rays_per_second']:8.0f}   {ratio:.2f}")  # fmt: skip
        for name, r in e.get("ablation", {}).items():
            print(
                f"{scene:12s} abl:{name:9s} {r['budget_s']:3.0f} {r['psnr']:6.2f} {r['ssim']:6.3f} {r['depth_error_m']:9.2f}"
            )
        for name, r in e.get("throughput", {}).items():
            print(f"{scene:12s} rays/s {name:28s} {r['rays_per_second']:7.0f}   {r['ratio']:.2f}x")
        for db, t in e.get("time_to_psnr_s", {}).items():
            van_max = max((r["budget_s"] for r in e.get("vanilla", [])), default=float("nan"))
            hash_t = "never" if t["hash"] is None else f"<= {t['hash']:.0f} s"
            van_t = f"> {van_max:.0f} s" if t["vanilla"] is None else f"<= {t['vanilla']:.0f} s"
            ratio = ""
            if t["hash"] is not None:
                ratio = f"  (vanilla / hash {'>' if t['vanilla'] is None else '~'} "
                ratio += f"{(t['vanilla'] or van_max) / t['hash']:.0f}x)"
            print(f"{scene:12s} time to {db}: hash {hash_t}, vanilla {van_t}{ratio}")
        for recipe, p in e.get("pose", {}).items():
            for r in p["rows"]:
                print(f"{scene:12s} pose RPE ({recipe}, {r['budget_s']:.0f} s, {r['steps']} steps) "
                      f"{p['rpe_rot_deg_before']:.2f} -> {r['rpe_rot_deg_after']:.3f} deg, "
                      f"{p['rpe_trans_m_before']:.2f} -> {r['rpe_trans_m_after']:.3f} m")  # fmt: skip
        for m in e.get("mesh", []):
            print(f"{scene:12s} mesh Chamfer-L1 ({m['budget_s']:.0f} s, {m['steps']} steps) {m['chamfer_l1_m']:.2f} m = "
                  f"{m['chamfer_pct_extent']:.2f} % of {m['extent_m']:.0f} m (without visibility culling "
                  f"{m['chamfer_pct_extent_unculled']:.2f} %)")  # fmt: skip
    print(f"peak RSS {report['peak_rss_bytes'] / 2**20:.0f} MiB")


if __name__ == "__main__":
    raise SystemExit(main())
