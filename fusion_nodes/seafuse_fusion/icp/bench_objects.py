"""Simulated object-wise registration (paper 002 Table 3) and noise sensitivity (Table 4):
noisy NeRF-like clouds of a few object classes registered to LiDAR-like clouds of the same object.

NeRF-like: dense uniform surface samples with Gaussian noise, floaters (outliers) and a pose
error like a GNSS-derived initial placement. LiDAR-like: only the surface visible from one
viewpoint (hidden point removal), sparser, with range noise.
"""

from __future__ import annotations

import time

import numpy as np
import open3d as o3d

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import RegistrationConfig
from seafuse_fusion.icp.metrics import chamfer, cloud_to_cloud
from seafuse_fusion.icp.registration import CloudRegistrar


def _mesh(*parts) -> o3d.geometry.TriangleMesh:
    out = o3d.geometry.TriangleMesh()
    for mesh, offset in parts:
        mesh.translate(offset)
        out += mesh
    return out


def object_meshes() -> dict[str, o3d.geometry.TriangleMesh]:
    """A few maritime object classes from Open3D primitives (metres)."""
    g = o3d.geometry.TriangleMesh
    hull = g.create_box(6.0, 2.2, 1.2)
    boat = _mesh(
        (hull, (-3.0, -1.1, 0.0)),
        (g.create_box(2.0, 1.6, 1.4), (-1.5, -0.8, 1.2)),
        (g.create_cylinder(0.08, 3.0), (0.5, 0.0, 2.6)),
    )
    buoy = _mesh((g.create_cylinder(0.6, 1.4), (0.0, 0.0, 0.7)), (g.create_cone(0.6, 1.2), (0.0, 0.0, 1.4)))
    bollard = _mesh(
        (g.create_cylinder(0.25, 0.8), (0.0, 0.0, 0.4)),
        (g.create_cylinder(0.4, 0.15), (0.0, 0.0, 0.85)),
        (g.create_box(2.0, 2.0, 0.3), (-1.0, -1.0, -0.3)),
    )
    pier = _mesh(
        *[(g.create_cylinder(0.3, 3.0), (x, y, 1.5)) for x in (-3.0, 0.0, 3.0) for y in (-1.5, 1.5)],
        (g.create_box(8.0, 4.0, 0.4), (-4.0, -2.0, 3.0)),
    )
    debris = _mesh(
        (g.create_box(1.2, 0.8, 0.5), (0.0, 0.0, 0.0)),
        (g.create_torus(0.6, 0.12), (1.5, 0.5, 0.1)),
        (g.create_sphere(0.35), (-0.6, 1.0, 0.3)),
    )
    return {"boat": boat, "buoy": buoy, "bollard": bollard, "pier": pier, "debris": debris}


def _sample(mesh, n: int, rng) -> o3d.geometry.PointCloud:
    """Uniform surface samples, seeded (Open3D's sampler draws from its global generator)."""
    o3d.utility.random.seed(int(rng.integers(1 << 30)))
    return mesh.sample_points_uniformly(n)


def nerf_like(mesh, rng, *, points: int, noise: float, floaters: float) -> np.ndarray:
    """Dense surface samples + Gaussian noise + a fraction of floaters around the object."""
    pts = np.asarray(_sample(mesh, points, rng).points)
    pts = pts + rng.normal(scale=noise, size=pts.shape)
    lo, hi = pts.min(axis=0) - 0.5, pts.max(axis=0) + 0.5
    junk = rng.uniform(lo, hi, size=(int(floaters * len(pts)), 3))
    return np.vstack([pts, junk])


def lidar_like(mesh, rng, *, points: int, noise: float, views: int = 3) -> np.ndarray:
    """Union of the surface visible from `views` viewpoints ~15 m away around the object (a USV
    passing by), with range noise along each ray."""
    out = []
    for k in range(views):
        pcd = _sample(mesh, points // views, rng)
        az = rng.uniform(0, 2 * np.pi / views) + 2 * np.pi * k / views
        view = pcd.get_center() + 15.0 * np.array([np.cos(az), np.sin(az), 0.35])
        _, idx = pcd.hidden_point_removal(view, 15.0 * 100)
        pts = np.asarray(pcd.points)[idx]
        rays = pts - view
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        out.append(pts + rays * rng.normal(scale=noise, size=(len(pts), 1)))
    return np.vstack(out)


def object_config() -> RegistrationConfig:
    """Paper 002 settings: 0.05 m voxels for ICP, 0.1 m max correspondence; global init at 0.15 m."""
    cfg = RegistrationConfig()
    cfg.preprocess.voxel_size, cfg.preprocess.normal_radius = 0.05, 0.15
    cfg.preprocess.outlier_neighbors, cfg.preprocess.outlier_std_ratio = 16, 2.0
    cfg.refine.max_correspondence_distance, cfg.refine.kernel_scale = 0.1, 0.05
    cfg.refine.max_iterations = 50
    cfg.global_init.voxel_size, cfg.global_init.feature_radius = 0.15, 0.75
    cfg.global_init.max_correspondence_distance = 0.25
    cfg.global_init.min_fitness = 0.7
    return cfg


NOISE_LEVELS = {
    # name: (GNSS/IMU initial pose error m, deg; NeRF surface noise m)
    "low": (0.2, 2.0, 0.01),
    "medium": (0.5, 5.0, 0.02),
    "high": (1.0, 10.0, 0.04),
}


def register_object(mesh, rng, registrar: CloudRegistrar, *, pose_err: tuple[float, float], noise: float) -> dict:
    """One NeRF-like -> LiDAR-like registration from a GNSS-like initial placement."""
    target = lidar_like(mesh, rng, points=60000, noise=0.01)
    truth = se3.random_perturbation(
        rng, angle_deg=(0.5 * pose_err[1], pose_err[1]), dist_m=(0.5 * pose_err[0], pose_err[0])
    )
    nerf = nerf_like(mesh, rng, points=60000, noise=noise, floaters=0.03)
    source = (nerf - truth[:3, 3]) @ truth[:3, :3]  # p_target = truth @ p_source
    start = time.perf_counter()
    result = registrar.register(source, target, init=np.eye(4))  # the prior: the GNSS placement
    runtime = time.perf_counter() - start
    dist, angle = se3.pose_error(result.transformation, truth)
    surface = np.asarray(_sample(mesh, 20000, np.random.default_rng(1)).points)
    aligned = source[: -int(0.03 * 60000)] @ result.transformation[:3, :3].T + result.transformation[:3, 3]
    c2c = cloud_to_cloud(aligned, surface).mean
    return {
        "rmse_m": result.inlier_rmse,
        "fitness": result.fitness,
        "iterations": result.iterations,
        "runtime_s": runtime,
        "initial_rmse_m": result.rmse_curve[0],
        "error_m": dist,
        "error_deg": angle,
        # A symmetric object (the buoy) leaves its axis rotation unobservable: flagged degenerate,
        # judged by its surface distance instead of the pose.
        "success": bool((dist <= 0.05 and angle <= 1.0) or (result.degenerate and c2c <= 0.05)),
        "degenerate": bool(result.degenerate),
        "c2c_mean_m": c2c,
        "chamfer_m": chamfer(aligned[::4], surface[::4]),
        "initialisation": result.initialisation,
        "curve": [float(v) for v in result.rmse_curve],
    }


def object_table(*, trials: int = 5, seed: int = 0) -> dict:
    """Per class: mean over `trials` seeded registrations at the medium noise level."""
    registrar = CloudRegistrar(object_config())
    out = {}
    for i, (name, mesh) in enumerate(object_meshes().items()):
        rng = np.random.default_rng([seed, i])
        level = NOISE_LEVELS["medium"]
        runs = [register_object(mesh, rng, registrar, pose_err=level[:2], noise=level[2]) for _ in range(trials)]
        out[name] = _summary(runs)
    return out


def noise_table(*, trials: int = 5, seed: int = 1) -> dict:
    """Per noise level: mean over every class x `trials`."""
    registrar = CloudRegistrar(object_config())
    out = {}
    for j, (level, (dist, deg, noise)) in enumerate(NOISE_LEVELS.items()):
        runs = []
        for i, mesh in enumerate(object_meshes().values()):
            rng = np.random.default_rng([seed, j, i])
            runs += [register_object(mesh, rng, registrar, pose_err=(dist, deg), noise=noise) for _ in range(trials)]
        out[level] = _summary(runs) | {"pose_noise_m": dist, "pose_noise_deg": deg, "surface_noise_m": noise}
    return out


def _summary(runs: list[dict]) -> dict:
    keys = (
        "rmse_m",
        "fitness",
        "iterations",
        "runtime_s",
        "initial_rmse_m",
        "error_m",
        "error_deg",
        "c2c_mean_m",
        "chamfer_m",
    )
    out = {k: float(np.mean([r[k] for r in runs])) for k in keys}
    out["success_rate"] = float(np.mean([r["success"] for r in runs]))
    out["degenerate_rate"] = float(np.mean([r["degenerate"] for r in runs]))
    out["global_fraction"] = float(np.mean([r["initialisation"] == "global" for r in runs]))
    out["trials"] = len(runs)
    out["example_curve"] = runs[0]["curve"]
    return out
