"""`make bench-sim`: simulator frames/s per sensor and scene, bag write/read MB/s; table + JSON.

Baselines measured in the same run: for every sensor, a bare Open3D ray cast of the same rays
against the same mesh (so `x raw` = sensor fps / raw ray-cast fps, the cost of the sensor model
around the ray cast), and for bag I/O the plain-file write/read of the same bytes
(seafuse_bags.bag_bench.bench_bag_io). Reading the shipped bags is timed as well.

    python -m seafuse_bags.bench [--frames 8] [--out out/bench_sim.json] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader
from seafuse_bags.sim import make_scene
from seafuse_bags.sim.radar import _fan, render_radar
from seafuse_bags.sim.raycast import Raycaster
from seafuse_bags.sim.sensors import lidar_directions, lidar_preset, pinhole_rays, render_camera, render_lidar

ROOT = Path(__file__).resolve().parents[2]


def _best(fn, repeats: int) -> float:
    """Median wall time of fn() over `repeats` calls, seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _raw(caster: Raycaster, origin: np.ndarray, dirs: np.ndarray):
    import open3d as o3d

    rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], 1).astype(np.float32)
    return lambda: caster._scene.cast_rays(o3d.core.Tensor(rays))


def _sensor_jobs(scene, t: float, caster: Raycaster, rng) -> dict[str, tuple]:
    """name -> (rays, model callable, raw ray-cast callable) for the scene's sensors at time t."""
    cfg, lighting = scene.config, scene.config.lighting
    t_w_b, v_w = scene.platform(t)
    ext = scene.extrinsics()
    jobs = {}
    cam_pose = t_w_b @ ext["camera"]
    o, d = pinhole_rays(cfg.camera.k, cfg.camera.width, cfg.camera.height, cam_pose)
    cam = f"camera {cfg.camera.width}x{cfg.camera.height}"
    jobs[cam] = (len(d), lambda: render_camera(caster, cfg.camera, cam_pose, lighting, rng, t), _raw(caster, o, d))
    if cfg.lidar is not None:
        for preset in ("os32", "os128"):
            lcfg = dataclasses.replace(lidar_preset(preset), mount=cfg.lidar.mount)
            pose = t_w_b @ ext["lidar"]
            dirs = lidar_directions(lcfg)[0].reshape(-1, 3) @ pose[:3, :3].T
            fn = lambda lcfg=lcfg, pose=pose: render_lidar(caster, lcfg, pose, lighting, rng)  # noqa: E731
            jobs[f"lidar {lcfg.rings}x{lcfg.columns}"] = (len(dirs), fn, _raw(caster, pose[:3, 3], dirs))
    if getattr(cfg, "radar", None) is not None:
        pose = t_w_b @ ext["radar"]
        dirs = _fan(cfg.radar) @ pose[:3, :3].T
        vel = np.array([o.velocity for o in scene.mesh_at(t)[1]]).reshape(-1, 3)
        fn = lambda: render_radar(caster, cfg.radar, pose, sensor_velocity=v_w, object_velocities=vel, rng=rng)  # noqa: E731
        jobs["radar"] = (len(dirs), fn, _raw(caster, pose[:3, 3], dirs))
    return jobs


def bench_scene(name: str, frames: int) -> list[dict]:
    """Rows of frames/s per sensor of one scene (default resolutions)."""
    scene = make_scene(name, seed=0)
    rng = np.random.default_rng(0)
    t = 1.0
    mesh = scene.mesh_at(t)[0]
    caster = Raycaster(mesh)
    rows = []
    one_ray = (np.zeros((1, 3)), np.array([[0.0, 0.0, -1.0]]))
    build_s = _best(lambda: Raycaster(scene.mesh_at(t)[0]).cast(*one_ray), frames)  # Open3D builds the BVH lazily
    rows.append({"scene": name, "sensor": f"mesh + BVH ({len(mesh.triangles)} tris)", "fps": 1 / build_s})
    for sensor, (rays, model, raw) in _sensor_jobs(scene, t, caster, rng).items():
        model_s, raw_s = _best(model, frames), _best(raw, frames)
        rows.append({"scene": name, "sensor": sensor, "rays": rays, "fps": 1 / model_s, "raw_fps": 1 / raw_s})
    full_s = _best(lambda: scene.render(t), frames)
    rows.append({"scene": name, "sensor": "full frame (all sensors + GT)", "fps": 1 / full_s})
    return rows


def bench_shipped_read(repeats: int) -> list[dict]:
    """BagReader MB/s over each shipped bag (all messages, raw CDR)."""
    rows = []
    for bag in sorted((ROOT / "bags" / "data").glob("*/metadata.yaml")):
        size_mb = sum(p.stat().st_size for p in bag.parent.glob("*.mcap")) / 1e6

        def read(path=bag.parent):
            with BagReader(path) as r:
                return sum(len(m.data) for m in r.messages())

        payload_mb = read() / 1e6
        seconds = _best(read, repeats)
        rows.append({"bag": bag.parent.name, "file_mb": round(size_mb, 2), "payload_mb": round(payload_mb, 2),
                     "read_payload_mb_s": round(payload_mb / seconds, 1)})  # fmt: skip
    return rows


def format_rows(rows: list[dict]) -> str:
    out = [f"{'scene':<11} {'sensor':<34} {'rays':>7} {'frames/s':>9} {'raw cast/s':>11} {'x raw':>7}"]
    for r in rows:
        raw = r.get("raw_fps")
        ratio = f"{r['fps'] / raw:7.3f}" if raw else f"{'-':>7}"
        raw_s = f"{raw:11.1f}" if raw else f"{'-':>11}"
        out.append(f"{r['scene']:<11} {r['sensor']:<34} {r.get('rays', ''):>7} {r['fps']:9.1f} {raw_s} {ratio}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    from seafuse_bags.bag_bench import bench_bag_io, format_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=8, help="timed repetitions per measurement")
    parser.add_argument("--scenes", nargs="*", default=["harbor", "tidal_flat", "underwater"])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and a smaller bag payload")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench_sim.json")
    args = parser.parse_args(argv)
    frames = 2 if args.quick else args.frames
    rows = [row for name in args.scenes for row in bench_scene(name, frames)]
    print("simulator frames/s (default resolutions; x raw = model fps / bare Open3D cast of the same rays)")
    print(format_rows(rows))
    with tempfile.TemporaryDirectory() as tmp:
        io = bench_bag_io(tmp, target_mb=2.0 if args.quick else 8.0, repeats=1 if args.quick else 3)
    print()
    print(format_table(io))
    shipped = bench_shipped_read(1 if args.quick else 3)
    print()
    print(f"{'shipped bag':<12} {'file MB':>8} {'payload MB':>11} {'read MB/s':>10}")
    for r in shipped:
        print(f"{r['bag']:<12} {r['file_mb']:>8.2f} {r['payload_mb']:>11.2f} {r['read_payload_mb_s']:>10.1f}")
    result = {"render": [{k: (round(v, 2) if isinstance(v, float) else v) for k, v in r.items()} for r in rows],
              "bag_io": io, "shipped_read": shipped, "frames": frames}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
