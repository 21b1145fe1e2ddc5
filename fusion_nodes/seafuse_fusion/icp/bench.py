"""`make bench-icp`: registration and odometry benchmark (2 CPU threads).

Real: small_gicp pair from 100 seeded perturbations per band, ours vs Open3D point-to-plane in the
same run; ours with global initialisation and no prior; the Ouster OS-1-128 scans against the
SDK's map and its odometry runtime. Simulated: paper 002 Table 3 (objects) and Table 4 (noise);
odometry drift on the harbor and tidal_flat bags with and without degeneracy handling.

    python -m seafuse_fusion.icp.bench [--trials 100] [--quick] [--out out/bench_icp.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from seafuse_common.paths import real_data_dir

ROOT = Path(__file__).resolve().parents[3] if (Path(__file__).resolve().parents[3] / "bags").is_dir() else Path.cwd()
REAL = real_data_dir()
BANDS = {"small (<=10deg/0.5m)": ((0.0, 10.0), (0.0, 0.5)), "medium (10-30deg/1-2m)": ((10.0, 30.0), (1.0, 2.0)),
         "large (30-60deg/2-4m)": ((30.0, 60.0), (2.0, 4.0))}  # fmt: skip


def _threads(n: int) -> None:
    import open3d as o3d
    import torch

    torch.set_num_threads(n)
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
    if hasattr(o3d.utility, "set_num_threads"):
        o3d.utility.set_num_threads(n)


def open3d_point_to_plane(source_xyz, target_pcd, init, *, voxel: float, max_dist: float):
    """Baseline: Open3D 0.20 point-to-plane ICP (source voxelised per call, target prepared once)."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source_xyz)).voxel_down_sample(voxel)
    result = reg.registration_icp(src, target_pcd, max_dist, init, reg.TransformationEstimationPointToPlane(),
                                  reg.ICPConvergenceCriteria(1e-6, 1e-6, 30))  # fmt: skip
    return np.asarray(result.transformation)


def bench_small_gicp(trials: int, seed: int = 0) -> dict:
    """Success / median / p95 runtime per band: ours (prior = perturbed reference) vs Open3D."""
    import open3d as o3d

    from seafuse_fusion.icp import se3
    from seafuse_fusion.icp.registration import CloudRegistrar, read_cloud

    folder = REAL / "small_gicp"
    source, target = read_cloud(folder / "source.ply"), read_cloud(folder / "target.ply")
    reference = np.loadtxt(folder / "T_target_source.txt")
    registrar = CloudRegistrar()
    cfg = registrar.config
    t0 = time.perf_counter()
    # The target is a map: its normals, KD-tree, features and lookup grid are built once.
    prepared = registrar.prepare(target)
    prepared.coarse(registrar)
    prepared.lookup(registrar)
    target_prepare_s = time.perf_counter() - t0
    o3d_target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(prepared.points))
    o3d_target.normals = o3d.utility.Vector3dVector(prepared.normals)
    out = {}
    for b, (name, (angles, dists)) in enumerate(BANDS.items()):
        rng = np.random.default_rng([seed, b])
        inits = [reference @ se3.random_perturbation(rng, angle_deg=angles, dist_m=dists) for _ in range(trials)]
        rows = {"ours": [], "open3d_p2plane": []}
        for init in inits:
            t0 = time.perf_counter()
            res = registrar.register(source, prepared, init=init)
            rows["ours"].append((time.perf_counter() - t0, res.transformation, res.initialisation))
            t0 = time.perf_counter()
            est = open3d_point_to_plane(source, o3d_target, init, voxel=cfg.preprocess.voxel_size,
                                        max_dist=cfg.refine.max_correspondence_distance)  # fmt: skip
            rows["open3d_p2plane"].append((time.perf_counter() - t0, est, "prior"))
        out[name] = {method: _stats(r, reference) for method, r in rows.items()}
    # Global initialisation, no prior at all (the source in its own frame).
    rng = np.random.default_rng([seed, 99])
    rows = []
    for _ in range(max(10, trials // 5)):
        offset = se3.random_perturbation(rng, angle_deg=(0.0, 180.0), dist_m=(0.0, 10.0))
        moved = source @ offset[:3, :3].T + offset[:3, 3]  # truth: reference @ inv(offset)
        t0 = time.perf_counter()
        res = registrar.register(moved, prepared)
        rows.append((time.perf_counter() - t0, res.transformation @ offset, res.initialisation))
    out["no prior (global init, any rotation)"] = {"ours": _stats(rows, reference)}
    out["target_prepare_s"] = target_prepare_s  # one-off, not in the per-registration times
    return out


def _stats(rows, reference) -> dict:
    from seafuse_fusion.icp import se3

    times = np.array([r[0] for r in rows])
    errors = [se3.pose_error(r[1], reference) for r in rows]
    ok = [d <= 0.2 and a <= 2.5 for d, a in errors]
    return {
        "trials": len(rows),
        "success_rate": float(np.mean(ok)),
        "median_ms": float(1000 * np.median(times)),
        "p95_ms": float(1000 * np.percentile(times, 95)),
        "median_error_m": float(np.median([e[0] for e in errors])),
        "median_error_deg": float(np.median([e[1] for e in errors])),
        "global_fraction": float(np.mean([r[2] == "global" for r in rows])),
    }


def bench_ouster(trials: int) -> dict:
    """Each real OS-1-128 scan registered to the SDK map from its KITTI pose perturbed by the small band."""
    import open3d as o3d

    from seafuse_fusion.icp import se3
    from seafuse_fusion.icp.bench_odometry import OUSTER, ouster_odometry, ouster_scans
    from seafuse_fusion.icp.config import OdometryConfig
    from seafuse_fusion.icp.registration import CloudRegistrar

    folder = REAL / "ouster_os1_128"
    scans, poses = ouster_scans(folder)
    mesh_map = np.asarray(o3d.io.read_point_cloud(str(folder / f"{OUSTER}_map-000.ply")).points)
    registrar = CloudRegistrar()
    target = registrar.prepare(mesh_map)
    target.lookup(registrar)  # one-off for the fixed map
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(max(1, trials // 10)):
        for (xyz, _ts), pose in zip(scans, poses):
            init = pose @ se3.random_perturbation(rng, angle_deg=(0.0, 10.0), dist_m=(0.0, 0.5))
            t0 = time.perf_counter()
            res = registrar.register(xyz, target, init=init)
            rows.append((time.perf_counter() - t0, res.transformation, pose, res.fitness))
    errors = [se3.pose_error(r[1], r[2]) for r in rows]
    return {
        "scan_to_map": {
            "trials": len(rows),
            "success_rate": float(np.mean([d <= 0.2 and a <= 2.5 for d, a in errors])),
            "median_ms": float(1000 * np.median([r[0] for r in rows])),
            "median_error_m": float(np.median([e[0] for e in errors])),
            "median_error_deg": float(np.median([e[1] for e in errors])),
            "median_fitness": float(np.median([r[3] for r in rows])),
            "map_points": len(mesh_map),
        },
        "odometry_128x1024": ouster_odometry(folder, OdometryConfig()),
    }


def bench_odometry_sim() -> dict:
    from seafuse_fusion.icp.bench_odometry import load_bag, odometry_variants
    from seafuse_fusion.icp.config import OdometryConfig

    out = {}
    for scene in ("harbor", "tidal_flat"):
        bag = ROOT / "bags" / "data" / scene
        if not (bag / "metadata.yaml").is_file():
            out[scene] = {"skipped": f"{bag} missing"}
            continue
        records, extrinsic = load_bag(bag)
        out[scene] = odometry_variants(records, extrinsic, OdometryConfig())
    # Denser and faster than the shipped bags: the simulator API at its default LiDAR, 10 Hz.
    from seafuse_fusion.icp.bench_odometry import load_scene

    # 6 s as the shipped bags, and 60 s: drift per distance needs a path much longer than the
    # prior's absolute error (0.5-0.6 m RMSE here), which bounds the error of the fused estimate.
    for scene, seconds in (("harbor", 6.0), ("tidal_flat", 6.0), ("harbor", 60.0)):
        name = f"{scene} (sim API)" if seconds == 6.0 else f"{scene} (sim API, {seconds:.0f} s)"
        try:
            records, extrinsic = load_scene(scene, seconds=seconds, rate_hz=10.0)
        except (ImportError, KeyError, ValueError) as exc:
            out[name] = {"skipped": str(exc)}
            continue
        out[name] = odometry_variants(records, extrinsic, OdometryConfig())
    return out


def print_tables(report: dict) -> None:
    print("\n== small_gicp (real), success <= 0.2 m & 2.5 deg; ratio = ours / Open3D in this run ==")
    print(f"{'band':<38}{'method':<16}{'success':>8}{'median ms':>11}{'p95 ms':>9}{'global':>8}")
    for band, methods in report["small_gicp"].items():
        if not isinstance(methods, dict):
            continue
        for method, s in methods.items():
            print(f"{band:<38}{method:<16}{s['success_rate']:>8.0%}{s['median_ms']:>11.1f}{s['p95_ms']:>9.1f}"
                  f"{s['global_fraction']:>8.0%}")  # fmt: skip
        if "open3d_p2plane" in methods:
            o, b = methods["ours"], methods["open3d_p2plane"]
            print(f"{'':<38}{'ratio':<16}{o['success_rate'] / max(b['success_rate'], 1e-9):>8.2f}"
                  f"{o['median_ms'] / b['median_ms']:>11.2f}{o['p95_ms'] / b['p95_ms']:>9.2f}")  # fmt: skip
    if "target_prepare_s" in report["small_gicp"]:
        print(f"(target prepared once: {report['small_gicp']['target_prepare_s']:.1f} s incl. the lookup grid)")
    if "ouster" in report:
        s = report["ouster"]["scan_to_map"]
        print(f"\n== Ouster OS-1-128 (real) scan -> SDK map: success {s['success_rate']:.0%}, median {s['median_ms']:.0f} ms, "
              f"error {s['median_error_m']:.3f} m / {s['median_error_deg']:.2f} deg, fitness {s['median_fitness']:.2f}")  # fmt: skip
        for k, v in report["ouster"]["odometry_128x1024"].items():
            print(f"   odometry {k:<10} median {v['median_ms']:.0f} ms p95 {v['p95_ms']:.0f} ms per 128x1024 scan, "
                  f"final error {v['final_error_m']:.3f} m over {v['path_m']:.2f} m")  # fmt: skip
    for title, key in (("objects (paper 002 Table 3, medium noise)", "objects"), ("noise levels (Table 4)", "noise")):
        if key not in report:
            continue
        print(f"\n== simulated {title} ==")
        print(
            f"{'case':<10}{'RMSE m':>8}{'fitness':>9}{'iters':>7}{'time s':>8}{'err m':>8}{'err deg':>9}{'C2C m':>8}{'success':>9}{'degen':>7}"
        )
        for name, s in report[key].items():
            print(f"{name:<10}{s['rmse_m']:>8.3f}{s['fitness']:>9.3f}{s['iterations']:>7.1f}{s['runtime_s']:>8.2f}"
                  f"{s['error_m']:>8.3f}{s['error_deg']:>9.2f}{s['c2c_mean_m']:>8.3f}{s['success_rate']:>9.0%}{s['degenerate_rate']:>7.0%}")  # fmt: skip
    if "odometry" in report:
        print("\n== odometry drift (shipped sim bags); ATE in the map frame, prior = /nav/odom ==")
        print("   drift % = final error / path (anchored at the first prior); start-aligned = error of the")
        print("   first-to-last motion / path (KITTI-style, leaves out the prior's error at the start)")
        print(f"{'scene':<26}{'variant':<17}{'drift %':>8}{'aligned %':>10}{'path m':>8}{'ATE m':>8}{'max m':>8}"
              f"{'prior m':>9}{'degen':>7}{'ms':>7}")  # fmt: skip
        for scene, variants in report["odometry"].items():
            for variant, s in variants.items():
                if isinstance(s, str):
                    print(f"{scene:<26}{s}")
                    continue
                print(f"{scene:<26}{variant:<17}{s['drift_pct']:>8.2f}{s['start_aligned_drift_pct']:>10.2f}"
                      f"{s['path_m']:>8.1f}{s['ate_rmse_m']:>8.2f}{s['max_error_m']:>8.2f}"
                      f"{s['prior_rmse_m']:>9.2f}{s['degenerate_frames']:>7}{s['median_ms']:>7.1f}")  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100, help="perturbations per band")
    parser.add_argument("--object-trials", type=int, default=4)
    parser.add_argument("--quick", action="store_true", help="10 trials, 1 per object, for a smoke run")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--skip", nargs="*", default=[], choices=["real", "ouster", "objects", "noise", "odometry"])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench_icp.json")
    args = parser.parse_args(argv)
    _threads(args.threads)
    trials, obj = (10, 1) if args.quick else (args.trials, args.object_trials)
    from seafuse_fusion.icp.bench_objects import noise_table, object_table

    report: dict = {"threads": args.threads, "trials": trials, "load_avg_start": os.getloadavg()[0]}
    started = time.perf_counter()
    steps = {"real": ("small_gicp", lambda: bench_small_gicp(trials)), "ouster": ("ouster", lambda: bench_ouster(trials)),
             "objects": ("objects", lambda: object_table(trials=obj)), "noise": ("noise", lambda: noise_table(trials=obj)),
             "odometry": ("odometry", bench_odometry_sim)}  # fmt: skip
    for step, (key, fn) in steps.items():
        if step in args.skip:
            continue
        t0 = time.perf_counter()
        report[key] = fn()
        print(f"[bench-icp] {key}: {time.perf_counter() - t0:.0f} s", flush=True)
    report["wall_s"] = time.perf_counter() - started
    report["load_avg_end"] = os.getloadavg()[0]
    print_tables(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
