"""Surface cloud and mesh export from a trained model (PLY), used by the CLI and the node."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from seafuse_recon.export import (
    clean_cloud,
    marching_tetrahedra,
    poisson_mesh,
    seen_by,
    visible_faces,
    write_cloud_ply,
    write_mesh_ply,
)
from seafuse_recon.geometry import in_free_space

StopCheck = Callable[[], bool] | None
"""Polled between the export's steps (frames, grid chunks); True ends it with ExportCancelledError."""


class ExportCancelledError(RuntimeError):
    """The caller's stop check turned true: a node shutting down does not wait out a 5-15 s export."""


def _check(should_stop: StopCheck) -> None:
    if should_stop is not None and should_stop():
        raise ExportCancelledError("export cancelled")


def surface_cloud(
    trainer, *, stride: int = 2, max_frames: int = 30, should_stop: StopCheck = None, carve: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project rendered depth of the training views (opacity > 0.5), less (with `carve`) what lies in space
    the LiDAR found empty (`in_free_space`: the field paints its sky on a surface there), then SOR + voxel grid."""
    pts, cols = [], []
    slots = [s for s in sorted(trainer.frames) if trainer.frames[s].modality == "rgb"][:max_frames]
    for slot in slots:
        _check(should_stop)
        f = trainer.frames[slot]
        h, w = f.size
        k = np.array(f.intrinsics, dtype=np.float64) / stride
        out = trainer.render_image(k, trainer.frame_pose(slot), w // stride, h // stride, slot=slot)
        v, u = np.nonzero(out["acc"] > 0.5)
        z = out["depth"][v, u]
        cam = np.stack([(u + 0.5 - k[2]) / k[0] * z, (v + 0.5 - k[3]) / k[1] * z, z], axis=-1)
        c2w = trainer.frame_pose(slot)
        pts.append(cam @ c2w[:3, :3].T + c2w[:3, 3])
        cols.append(out["rgb"][v, u])
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    pts, cols = np.concatenate(pts), np.concatenate(cols)
    keep = ~in_free_space(pts, free_views(trainer)) if carve else np.ones(len(pts), dtype=bool)
    return clean_cloud(pts[keep], cols[keep], voxel=trainer.config.export_voxel_m)


def extract_mesh(
    trainer,
    *,
    resolution: int | None = None,
    cull: bool | None = None,
    should_stop: StopCheck = None,
    cloud: np.ndarray | None = None,
    carve: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The model's surface as a mesh in space some training camera sees and, with `carve`, the LiDAR did not find
    empty; with `cull` (default: config.mesh_visibility_cull) only faces some training pixel's ray hits first.

    SDF models: marching tetrahedra on the zero level, in cells the occupancy grid marks. Density models,
    whose iso-surfaces break into floaters, as nerfstudio exports them: the Poisson surface of the
    rendered surface cloud (`cloud` [N x 3], else rendered here by `surface_cloud`)."""
    cameras = training_cameras(trainer)
    if trainer.model.is_sdf:
        verts, faces = _sdf_mesh(trainer, resolution or trainer.config.mesh_resolution, should_stop)
    else:
        points = (
            cloud if cloud is not None else surface_cloud(trainer, stride=4, should_stop=should_stop, carve=carve)[0]
        )
        _check(should_stop)
        verts, faces = poisson_mesh(points, np.stack([c2w[:3, 3] for _, c2w, _, _ in cameras]))
    if len(faces):
        centroids = verts[faces].mean(axis=1)
        keep = seen_by(centroids, cameras)
        faces = faces[keep & ~in_free_space(centroids, free_views(trainer)) if carve else keep]
    if len(faces) and (trainer.config.mesh_visibility_cull if cull is None else cull):
        _check(should_stop)
        faces = faces[visible_faces(verts, faces, cameras)]
    used, inverse = np.unique(faces.reshape(-1), return_inverse=True)
    return verts[used], inverse.reshape(-1, 3)


@torch.no_grad()
def _sdf_mesh(trainer, res: int, should_stop: StopCheck) -> tuple[np.ndarray, np.ndarray]:
    """Marching tetrahedra on the SDF zero level over a res^3 grid, faces in occupied cells."""
    model = trainer.model
    field = model.field
    lo, hi = field.aabb[0].double().numpy(), field.aabb[1].double().numpy()
    axes = [np.linspace(lo[i], hi[i], res + 1) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    vals = []
    for chunk in torch.from_numpy(grid.astype(np.float32)).split(65536):
        _check(should_stop)
        geo, _ = field.geometry(chunk)
        vals.append(geo)
    values = torch.cat(vals).reshape(res + 1, res + 1, res + 1).double().numpy()
    _check(should_stop)
    verts, faces = marching_tetrahedra(values, level=0.0, origin=lo, spacing=(hi - lo) / res)
    _check(should_stop)
    if len(faces):
        centroids = torch.from_numpy(verts[faces].mean(axis=1).astype(np.float32))
        faces = faces[model.occupancy.occupied(centroids).numpy()]
    return verts, faces


def free_views(trainer) -> list[tuple]:
    """(intrinsics, refined camera-to-world, free range [H x W]) of every training frame with a `Frame.free_range`,
    for `in_free_space`."""
    return [(f.intrinsics, trainer.frame_pose(s), f.free_range) for s, f in trainer.frames.items()
            if f.free_range is not None]  # fmt: skip


def training_cameras(trainer) -> list[tuple]:
    """(intrinsics, refined camera-to-world, width, height) of every training frame, for `visible_faces` and
    `seen_by`."""
    return [(f.intrinsics, trainer.frame_pose(s), f.size[1], f.size[0]) for s, f in trainer.frames.items()]


def export_all(trainer, folder: Path) -> dict[str, object]:
    """Write cloud.ply and mesh.ply (hash models) into folder; returns paths and sizes."""
    folder.mkdir(parents=True, exist_ok=True)
    pts, cols = surface_cloud(trainer)
    write_cloud_ply(folder / "cloud.ply", pts, cols)
    out: dict[str, object] = {"cloud": str(folder / "cloud.ply"), "cloud_points": len(pts)}
    if hasattr(trainer.model, "field"):
        verts, faces = extract_mesh(trainer, cloud=pts)
        write_mesh_ply(folder / "mesh.ply", verts, faces)
        out.update(mesh=str(folder / "mesh.ply"), mesh_vertices=len(verts), mesh_faces=len(faces))
    return out
