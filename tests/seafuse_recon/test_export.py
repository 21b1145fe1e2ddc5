"""Marching tetrahedra and PLY export."""

import numpy as np
import open3d as o3d

from seafuse_recon.export import clean_cloud, marching_tetrahedra, visible_faces, write_cloud_ply, write_mesh_ply


def test_marching_tetrahedra_sphere(tmp_path):
    n = 30
    g = np.linspace(-1, 1, n)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    values = np.sqrt(x**2 + y**2 + z**2) - 0.6
    verts, faces = marching_tetrahedra(values, level=0.0, origin=np.full(3, -1.0), spacing=np.full(3, 2 / (n - 1)))
    r = np.linalg.norm(verts, axis=1)
    assert np.abs(r - 0.6).max() < 0.01
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(faces))
    assert mesh.is_edge_manifold()
    assert abs(mesh.get_surface_area() - 4 * np.pi * 0.36) < 0.05
    mesh.compute_triangle_normals()
    outward = (np.asarray(mesh.triangle_normals) * verts[faces].mean(axis=1)).sum(axis=1) > 0
    assert outward.all()
    write_mesh_ply(tmp_path / "m.ply", verts, faces)
    back = o3d.io.read_triangle_mesh(str(tmp_path / "m.ply"))
    assert len(back.triangles) == len(faces)


def test_clean_cloud_removes_outliers_and_downsamples(tmp_path):
    rng = np.random.default_rng(0)
    plane = np.c_[rng.random((4000, 2)), np.zeros(4000)]
    outliers = rng.random((20, 3)) * 5 + 3
    pts, _ = clean_cloud(np.vstack([plane, outliers]), None, voxel=0.05)
    assert len(pts) < 1000 and np.abs(pts[:, 2]).max() < 0.01
    write_cloud_ply(tmp_path / "c.ply", pts, np.ones_like(pts) * 0.5)
    assert len(o3d.io.read_point_cloud(str(tmp_path / "c.ply")).points) == len(pts)


def _square(z: float, x0: float) -> tuple[np.ndarray, np.ndarray]:
    """Two triangles of a 2 m square in the plane at depth z, x from x0 to x0 + 2."""
    v = np.array([[x0, -1, z], [x0 + 2, -1, z], [x0 + 2, 1, z], [x0, 1, z]], dtype=np.float64)
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def test_visible_faces_keeps_the_first_surface_only():
    # A camera at the origin looking down +z (OpenCV axes), 60 x 60 px, f = 30 (90 deg field of view):
    # a square at z = 2 in view, a hidden one right behind it at z = 3, one outside the view at x = 10.
    parts = [_square(2.0, -1.0), _square(3.0, -1.0), _square(2.0, 10.0)]
    verts = np.concatenate([v for v, _ in parts])
    faces = np.concatenate([f + 4 * i for i, (_, f) in enumerate(parts)])
    camera = ((30.0, 30.0, 30.0, 30.0), np.eye(4), 60, 60)
    keep = visible_faces(verts, faces, [camera])
    assert keep.tolist() == [True, True, False, False, False, False]
    # Seen from behind (camera at z = 5 looking down -z), the other square is the first surface.
    back = np.diag([1.0, -1.0, -1.0, 1.0])
    back[2, 3] = 5.0
    assert visible_faces(verts, faces, [(camera[0], back, 60, 60)]).tolist() == [False, False, True, True, False, False]
    assert not visible_faces(verts, faces, []).any()


def test_poisson_mesh_of_a_seen_terrain_lies_on_it_covers_it_and_faces_the_cameras():
    from seafuse_recon.export import poisson_mesh

    rng = np.random.default_rng(0)
    xy = rng.uniform(-10, 10, (6000, 2))
    terrain = np.c_[xy, 0.5 * np.sin(xy[:, 0] / 2)]
    cameras = np.array([[-5.0, 0.0, 15.0], [5.0, 0.0, 15.0]])
    verts, faces = poisson_mesh(terrain, cameras)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(faces))
    off_surface = np.abs(verts[:, 2] - 0.5 * np.sin(verts[:, 0] / 2))
    assert np.median(off_surface) < 0.05 and np.quantile(off_surface, 0.95) < 0.3
    assert 0.8 * 400 < mesh.get_surface_area() < 1.2 * 400  # the 20 m x 20 m patch, no invented balloon
    mesh.compute_triangle_normals()
    assert np.mean(np.asarray(mesh.triangle_normals)[:, 2] > 0) > 0.95
