"""A small procedural scene (textured terrain with a block) rendered by Open3D ray casting and
written as a nerfstudio `transforms.json` folder with depth maps: test data and a benchmark scene
in the public dataset format that needs no download."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from seafuse_recon.cameras import GL_TO_CV


def terrain_mesh(size: float = 4.0, n: int = 64):
    """Open3D TriangleMesh of a bumpy square terrain with a box on it (z up)."""
    import open3d as o3d

    g = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    z = 0.15 * np.sin(1.7 * x) * np.cos(1.3 * y) + 0.05 * np.sin(5 * x + 2 * y)
    verts = np.stack([x, y, z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).reshape(-1)
    faces = np.concatenate([np.stack([a, a + n, a + 1], -1), np.stack([a + 1, a + n, a + n + 1], -1)])
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(faces))
    box = o3d.geometry.TriangleMesh.create_box(0.6, 0.5, 0.4).translate((-0.3, 0.2, -0.05))
    return mesh + box


def texture(points: np.ndarray) -> np.ndarray:
    """Procedural albedo [N x 3] in [0, 1] of world points [N x 3] (stripes, checks, blobs)."""
    x, y, z = points.T
    check = ((np.floor(x * 2.5) + np.floor(y * 2.5)) % 2)[:, None]
    base = np.array([0.55, 0.45, 0.3]) * (0.6 + 0.4 * check) + 0.15 * np.sin(7 * x + 3 * y)[:, None]
    base[:, 1] += 0.2 * np.cos(4 * y - 2 * z)
    base[:, 2] += 0.25 * (z > 0.2)
    return np.clip(base, 0.0, 1.0)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Optical camera-to-world (x right, y down, z forward) looking from eye to target, z-up world."""
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, down, fwd, eye
    return c2w


def orbit_poses(num: int, *, radius: float = 3.0, height: float = 2.0) -> list[np.ndarray]:
    angles = np.linspace(0, 2 * np.pi, num, endpoint=False)
    return [
        look_at(np.array([radius * np.cos(a), radius * np.sin(a), height + 0.3 * np.sin(3 * a)]), np.zeros(3))
        for a in angles
    ]


def render(mesh, c2w: np.ndarray, intrinsics: np.ndarray, width: int, height: int):
    """Ray-cast the mesh: (rgb uint8 [H x W x 3], z-depth float32 [H x W], 0 = sky)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    fx, fy, cx, cy = intrinsics
    v, u = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    d_cam = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], -1).reshape(-1, 3)
    d = d_cam @ c2w[:3, :3].T
    rays = np.concatenate([np.broadcast_to(c2w[:3, 3], d.shape), d], 1).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    t = hit["t_hit"].numpy()
    normals = hit["primitive_normals"].numpy()
    ok = np.isfinite(t)
    pts = c2w[:3, 3] + d * np.where(ok, t, 0)[:, None]
    light = np.array([0.4, 0.3, 0.85]) / np.linalg.norm([0.4, 0.3, 0.85])
    shade = 0.35 + 0.65 * np.abs(normals @ light)[:, None]
    rgb = np.where(ok[:, None], texture(pts) * shade, np.array([0.6, 0.75, 0.9]))
    depth = np.where(ok, t, 0.0)  # t along d_cam (z = 1) is the z-depth
    return (rgb.reshape(height, width, 3) * 255 + 0.5).astype(np.uint8), depth.reshape(height, width).astype(np.float32)


def write_dataset(folder: Path, *, num_frames: int = 24, width: int = 80, height: int = 60, depth: bool = True) -> Path:
    """Render an orbit of the terrain into `folder` (transforms.json, images/, depth/, scene_mesh.ply)."""
    import open3d as o3d

    folder = Path(folder)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(exist_ok=True)
    mesh = terrain_mesh()
    fx = 0.9 * width
    k = np.array([fx, fx, width / 2, height / 2])
    frames = []
    for i, c2w in enumerate(orbit_poses(num_frames)):
        rgb, z = render(mesh, c2w, k, width, height)
        cv2.imwrite(str(folder / "images" / f"{i:04d}.png"), rgb[:, :, ::-1])
        entry = {"file_path": f"images/{i:04d}.png", "transform_matrix": (c2w @ GL_TO_CV).tolist()}
        if depth:
            np.save(folder / "depth" / f"{i:04d}.npy", z)
            entry["depth_file_path"] = f"depth/{i:04d}.npy"
        frames.append(entry)
    meta = {"fl_x": fx, "fl_y": fx, "cx": width / 2, "cy": height / 2, "w": width, "h": height, "frames": frames}
    (folder / "transforms.json").write_text(json.dumps(meta, indent=1))
    o3d.io.write_triangle_mesh(str(folder / "scene_mesh.ply"), mesh)
    return folder
