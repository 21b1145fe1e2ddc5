"""Rigid transforms and triangle-mesh builders (NumPy only).

A `Mesh` is vertices [V x 3], triangles [T x 3] and per-triangle material and object ids, so
sensors can look up what they hit. Object id -1 means static background.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# camera_optical (x right, y down, z forward) expressed in a REP-103 body frame (x fwd, y left, z up)
BODY_TO_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """3x3 rotation R = Rz(yaw) Ry(pitch) Rx(roll) (REP-103 fixed-axis roll, pitch, yaw)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def make_transform(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a translation."""
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def pose_rpy(x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """4x4 pose from position and roll/pitch/yaw."""
    return make_transform(rpy_matrix(roll, pitch, yaw), (x, y, z))


def sensor_extrinsic(
    x: float, y: float, z: float, roll: float, pitch: float, yaw: float, *, optical: bool
) -> np.ndarray:
    """base_link -> sensor 4x4 from a mounting pose; optical=True appends the camera_optical axes."""
    t = pose_rpy(x, y, z, roll, pitch, yaw)
    if optical:
        t[:3, :3] = t[:3, :3] @ BODY_TO_OPTICAL
    return t


def rotate(rotation: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate vectors [N x 3] by a 3x3 rotation (einsum: a BLAS matmul with K = 3 is slow under load)."""
    return np.einsum("ij,nj->ni", rotation, vectors)


def transform_points(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply 4x4 t to points [N x 3]."""
    return rotate(t[:3, :3], points) + t[:3, 3]


def invert(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) of a 3x3 rotation with angle < pi."""
    cos = np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]])
    return w / 2.0 if angle < 1e-9 else w * angle / (2.0 * np.sin(angle))


def rotation_exp(rotvecs: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vectors [K x 3] -> rotations [K x 3 x 3]."""
    angle = np.linalg.norm(rotvecs, axis=1)
    axis = rotvecs / np.maximum(angle, 1e-12)[:, None]
    k = np.zeros((len(rotvecs), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], (1 - np.cos(angle))[:, None, None]
    return np.eye(3)[None] + s * k + c * np.einsum("kij,kjl->kil", k, k)


def interpolate_poses(t0: np.ndarray, t1: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Poses [K x 4 x 4] between 4x4 t0 (fraction 0) and t1 (fraction 1): linear position, geodesic rotation."""
    fractions = np.asarray(fractions, dtype=np.float64)
    out = np.tile(np.eye(4), (len(fractions), 1, 1))
    delta = rotation_exp(fractions[:, None] * rotation_log(t0[:3, :3].T @ t1[:3, :3])[None])
    out[:, :3, :3] = np.einsum("ij,kjl->kil", t0[:3, :3], delta)
    out[:, :3, 3] = t0[:3, 3] + fractions[:, None] * (t1[:3, 3] - t0[:3, 3])
    return out


def yaw_of(rotation: np.ndarray) -> float:
    """Heading (about +z) of a rotation's x axis, radians in (-pi, pi]."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


@dataclass
class Mesh:
    """Triangle mesh with per-triangle material id and object id (-1 = background)."""

    vertices: np.ndarray
    """[V x 3] float64 positions, metres."""
    triangles: np.ndarray
    """[T x 3] int32 vertex indices."""
    material: np.ndarray
    """[T] int32 material id per triangle (see materials.MATERIALS)."""
    object_id: np.ndarray
    """[T] int32 object index per triangle, -1 for static background."""

    @staticmethod
    def concat(meshes: list[Mesh]) -> Mesh:
        """One mesh holding all the given meshes."""
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return Mesh(
            vertices=np.concatenate([m.vertices for m in meshes]),
            triangles=np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]).astype(np.int32),
            material=np.concatenate([m.material for m in meshes]).astype(np.int32),
            object_id=np.concatenate([m.object_id for m in meshes]).astype(np.int32),
        )

    def transformed(self, t: np.ndarray, *, object_id: int | None = None) -> Mesh:
        """Copy moved by 4x4 t (and relabelled with object_id if given)."""
        oid = self.object_id if object_id is None else np.full_like(self.object_id, object_id)
        return Mesh(transform_points(t, self.vertices), self.triangles, self.material, oid)


def grid_mesh(heights: np.ndarray, x0: float, y0: float, cell: float, material: np.ndarray) -> Mesh:
    """Height field [Ny x Nx] on a regular grid -> mesh; material [Ny-1 x Nx-1] per cell."""
    ny, nx = heights.shape
    xs = x0 + cell * np.arange(nx)
    ys = y0 + cell * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)
    vertices = np.stack([gx, gy, heights], axis=-1).reshape(-1, 3)
    idx = np.arange(ny * nx).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    mat = np.concatenate([material.reshape(-1), material.reshape(-1)]).astype(np.int32)
    return Mesh(vertices, tris.astype(np.int32), mat, np.full(len(tris), -1, np.int32))


def box_mesh(size, material: int, *, center=(0.0, 0.0, 0.0)) -> Mesh:
    """Axis-aligned box of size (lx, ly, lz) around center, outward-facing triangles."""
    s = np.asarray(size, dtype=np.float64) / 2.0
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    v = corners * s + np.asarray(center)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([[f[0], f[1], f[2]] for f in faces] + [[f[0], f[2], f[3]] for f in faces], dtype=np.int32)
    return Mesh(v, tris, np.full(12, material, np.int32), np.full(12, -1, np.int32))


def cylinder_mesh(radius: float, height: float, material: int, *, segments: int = 16, center=(0, 0, 0)) -> Mesh:
    """Closed z-axis cylinder (or a cone-free prism with `segments` sides)."""
    ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang)], -1)
    bottom = np.column_stack([ring, np.full(segments, -height / 2)])
    top = np.column_stack([ring, np.full(segments, height / 2)])
    v = np.concatenate([bottom, top, [[0, 0, -height / 2], [0, 0, height / 2]]]) + np.asarray(center, dtype=float)
    i = np.arange(segments)
    j = (i + 1) % segments
    side = np.concatenate([np.stack([i, j, j + segments], -1), np.stack([i, j + segments, i + segments], -1)])
    caps = np.concatenate(
        [
            np.stack([np.full(segments, 2 * segments), j, i], -1),
            np.stack([np.full(segments, 2 * segments + 1), i + segments, j + segments], -1),
        ]
    )
    tris = np.concatenate([side, caps]).astype(np.int32)
    return Mesh(v, tris, np.full(len(tris), material, np.int32), np.full(len(tris), -1, np.int32))


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane n . x = d through points [N x 3]; n has unit length and n_z >= 0."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    n = vt[-1]
    if n[2] < 0:
        n = -n
    return n, float(n @ centroid)


def plane_homography(k0: np.ndarray, k1: np.ndarray, t_w_c0: np.ndarray, t_w_c1: np.ndarray, n_w, d_w) -> np.ndarray:
    """Plane-induced homography p1 ~ H p0 between two pinhole views of the plane n_w . X = d_w (map).

    H = K1 (R + t n^T / d) K0^-1 with (R, t) the pose of camera 0 in camera 1 and (n, d) the plane
    in camera 0 coordinates (n . X0 = d, so X1 = R X0 + t = (R + t n^T / d) X0). Normalised to H[2, 2] = 1.
    """
    t_c1_c0 = invert(t_w_c1) @ t_w_c0
    r, t = t_c1_c0[:3, :3], t_c1_c0[:3, 3]
    r_c0 = t_w_c0[:3, :3].T
    n0 = r_c0 @ np.asarray(n_w)
    d0 = float(d_w - np.asarray(n_w) @ t_w_c0[:3, 3])
    h = k1 @ (r + np.outer(t, n0) / d0) @ np.linalg.inv(k0)
    return h / h[2, 2]
