"""Exports: marching-tetrahedra mesh from a scalar grid, surface cloud clean-up (paper 002), PLY.

scikit-image is not a dependency, so the iso-surface is extracted by a vectorised marching
tetrahedra over the Kuhn split of each cube (6 tetrahedra around the main diagonal, conforming
across neighbouring cubes); vertices on shared grid edges are merged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seafuse_recon.geometry import project_points

# Cube corner c has offset (c & 1, c >> 1 & 1, c >> 2 & 1); the 6 tetrahedra share the 0-7 diagonal.
_CORNER_OFFSETS = np.array([[c & 1, c >> 1 & 1, c >> 2 & 1] for c in range(8)])
_TETS = np.array([[0, 1, 3, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 6, 4, 7], [0, 4, 5, 7], [0, 5, 1, 7]])


def _case_table() -> np.ndarray:
    """[16 x 2 x 3 x 2] tet-vertex pairs (edges) of up to two triangles per inside/outside case;
    -1 marks an absent triangle."""
    table = -np.ones((16, 2, 3, 2), dtype=np.int64)
    for case in range(16):
        inside = [v for v in range(4) if case >> v & 1]
        outside = [v for v in range(4) if not case >> v & 1]
        if len(inside) in (1, 3):
            lone = inside if len(inside) == 1 else outside
            a = lone[0]
            b, c, d = [v for v in range(4) if v != a]
            table[case, 0] = [[a, b], [a, c], [a, d]]
        elif len(inside) == 2:
            (a, b), (c, d) = inside, outside
            table[case, 0] = [[a, c], [a, d], [b, d]]
            table[case, 1] = [[a, c], [b, d], [b, c]]
    return table


_TABLE = _case_table()


def marching_tetrahedra(values: np.ndarray, *, level: float, origin: np.ndarray, spacing: np.ndarray):
    """Iso-surface of a grid [X x Y x Z] at `level` -> (vertices [V x 3], faces [F x 3]).

    Grid point (i, j, k) sits at origin + (i, j, k) * spacing. Faces are oriented so that their
    normals point towards increasing values (outside of an SDF).
    """
    values = np.asarray(values, dtype=np.float64)
    nx, ny, nz = values.shape
    flat = values.reshape(-1)
    ci = np.stack(np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij"), -1)
    ci = ci.reshape(-1, 3)
    corner = ci[:, None, :] + _CORNER_OFFSETS[None]  # [C x 8 x 3]
    cid = (corner[..., 0] * ny + corner[..., 1]) * nz + corner[..., 2]  # [C x 8]
    cv = flat[cid]
    # Only cubes that straddle the level can hold triangles.
    keep = (cv.min(axis=1) < level) & (cv.max(axis=1) >= level)
    cid = cid[keep]
    tet_ids = cid[:, _TETS].reshape(-1, 4)  # [T x 4] grid point ids
    tv = flat[tet_ids]
    case = ((tv < level) * (1 << np.arange(4))).sum(axis=1)
    tris = _TABLE[case]  # [T x 2 x 3 x 2]
    valid = tris[:, :, 0, 0] >= 0
    t_idx, slot = np.nonzero(valid)
    edges = tris[t_idx, slot]  # [F x 3 x 2] tet vertex pairs
    p = np.take_along_axis(tet_ids[t_idx][:, None, :].repeat(3, 1), edges, axis=2)  # [F x 3 x 2] grid ids
    p = np.sort(p, axis=2)
    keys = p[..., 0] * flat.size + p[..., 1]
    uniq, inverse = np.unique(keys.reshape(-1), return_inverse=True)
    a, b = uniq // flat.size, uniq % flat.size
    va, vb = flat[a], flat[b]
    w = np.clip((level - va) / np.where(np.abs(vb - va) < 1e-12, 1e-12, vb - va), 0.0, 1.0)

    def coords(ids: np.ndarray) -> np.ndarray:
        return np.stack([ids // (ny * nz), ids // nz % ny, ids % nz], axis=-1).astype(np.float64)

    grid_pts = coords(a) + w[:, None] * (coords(b) - coords(a))
    vertices = origin + grid_pts * spacing
    faces = inverse.reshape(-1, 3)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    return vertices, _orient(vertices, faces, values, origin, spacing)


def _orient(vertices, faces, values, origin, spacing) -> np.ndarray:
    """Flip faces whose normal disagrees with the value gradient at their centroid."""
    if len(faces) == 0:
        return faces
    grads = np.stack(np.gradient(values), axis=-1)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    cell = np.round((tri.mean(axis=1) - origin) / spacing).astype(np.int64)
    cell = np.clip(cell, 0, np.array(values.shape) - 1)
    g = grads[cell[:, 0], cell[:, 1], cell[:, 2]] / spacing
    flip = (normal * g).sum(axis=1) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def seen_by(points: np.ndarray, cameras: list[tuple[np.ndarray, np.ndarray, int, int]], *,
            max_depths: list[float] | None = None) -> np.ndarray:  # fmt: skip
    """[N] bool: the point [N x 3] projects inside at least one camera's image, in front of it (and no farther
    than that camera's `max_depths` entry, z-depth in metres, when given). cameras: as for `visible_faces`."""
    seen = np.zeros(len(points), dtype=bool)
    for i, (intrinsics, c2w, width, height) in enumerate(cameras):
        cam, _, _, inside = project_points(points, intrinsics, c2w, width, height)
        seen |= inside if max_depths is None else inside & (cam[:, 2] <= max_depths[i])
    return seen


def visible_faces(vertices: np.ndarray, faces: np.ndarray, cameras: list[tuple[np.ndarray, np.ndarray, int, int]],
                  *, max_rays_per_camera: int = 1 << 15) -> np.ndarray:  # fmt: skip
    """[F] bool: the triangle is the first surface hit by at least one pixel ray of some camera.

    cameras: (intrinsics fx fy cx cy, camera-to-world [4 x 4] with OpenCV axes, width, height). Every
    pixel casts a ray, or every stride-th pixel of larger images so that a camera casts at most
    max_rays_per_camera (bounded time in the node, which holds the training lock meanwhile).
    Surfaces no camera can see (the far side of a thin SDF shell, zero crossings under the ground,
    closed pockets) cannot be constrained by the images; culling them is what mesh evaluations of
    image-based reconstructions do (visibility culling), and what a user wants exported.
    """
    import open3d as o3d

    keep = np.zeros(len(faces), dtype=bool)
    if len(faces) == 0 or not cameras:
        return keep
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.asarray(vertices, dtype=np.float32), np.asarray(faces, dtype=np.uint32))
    for (fx, fy, cx, cy), c2w, width, height in cameras:
        stride = max(1, int(np.ceil(np.sqrt(width * height / max_rays_per_camera))))
        v, u = np.mgrid[0:height:stride, 0:width:stride].reshape(2, -1) + 0.5
        dirs = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1) @ np.asarray(c2w)[:3, :3].T
        rays = np.concatenate([np.broadcast_to(np.asarray(c2w)[:3, 3], dirs.shape), dirs], axis=1)
        hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["primitive_ids"].numpy()
        keep[hit[hit != scene.INVALID_ID]] = True
    return keep


def clean_cloud(points: np.ndarray, colors: np.ndarray | None, *, voxel: float, nb_neighbors: int = 20,
                std_ratio: float = 2.0) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """Statistical outlier removal then voxel down-sampling (paper 002's export)."""
    import open3d as o3d

    if len(points) == 0:
        return points, colors
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    if colors is not None:
        pcd.colors = o3d.utility.Vector3dVector(colors.astype(np.float64))
    if len(points) > nb_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=nb_neighbors, std_ratio=std_ratio)
    pcd = pcd.voxel_down_sample(voxel)
    out_colors = np.asarray(pcd.colors) if colors is not None else None
    return np.asarray(pcd.points), out_colors


def poisson_mesh(points: np.ndarray, viewpoints: np.ndarray, *, depth: int = 8,
                 trim_quantile: float = 0.1) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Screened Poisson surface [V x 3], [F x 3] of a surface cloud [N x 3] (Open3D; as nerfstudio exports
    density fields): normals estimated from the neighbours and turned towards the nearest of the
    `viewpoints` [C x 3] (the cameras that saw them); vertices with the lowest `trim_quantile` of Poisson
    support (the surface it invents far from any point) removed."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    if len(points) < 16:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=20))
    normals = np.asarray(pcd.normals)
    to_view = viewpoints[cKDTree(viewpoints).query(points)[1]] - points
    normals[np.einsum("ij,ij->i", normals, to_view) < 0] *= -1.0
    pcd.normals = o3d.utility.Vector3dVector(normals)
    mesh, support = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
    support = np.asarray(support)
    mesh.remove_vertices_by_mask(support < np.quantile(support, trim_quantile))
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles, dtype=np.int64)


def _write_ply(path: Path, vertices: np.ndarray, colors: np.ndarray | None, faces: np.ndarray | None) -> None:
    """Binary little-endian PLY (works for empty clouds too, unlike Open3D's writer)."""
    vertices = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(vertices)}"]
    header += ["property float x", "property float y", "property float z"]
    if colors is not None:
        dtype += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    if faces is not None:
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    data = np.empty(len(vertices), dtype=dtype)
    data["x"], data["y"], data["z"] = vertices.T
    if colors is not None:
        rgb = np.clip(np.asarray(colors, dtype=np.float64).reshape(-1, 3) * 255 + 0.5, 0, 255).astype(np.uint8)
        data["red"], data["green"], data["blue"] = rgb.T
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(data.tobytes())
        if faces is not None:
            f = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
            f["n"], f["v"] = 3, np.asarray(faces, dtype=np.int32).reshape(-1, 3)
            fh.write(f.tobytes())


def write_cloud_ply(path: Path, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    _write_ply(Path(path), points, colors, None)


def write_mesh_ply(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    _write_ply(Path(path), vertices, None, faces)
