"""PNG figures of the demo report (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from seafuse_fusion.detector.geometry import corners as box_corners


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # legends placed outside the axes stay in
    plt.close(fig)
    return path.name


def psnr_curve(curve: np.ndarray, path: Path, title: str) -> str:
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ok = np.isfinite(curve[:, 2])
    ax.plot(curve[ok, 0], curve[ok, 2], "o-", ms=3)
    ax.set_xlabel("bag time (s)")
    ax.set_ylabel("held-out PSNR (dB)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def side_by_side(images: list[np.ndarray], titles: list[str], path: Path) -> str:
    fig, axes = plt.subplots(1, len(images), figsize=(3.6 * len(images), 3.2))
    for ax, img, title in zip(np.atleast_1d(axes), images, titles):
        ax.imshow(img, cmap="magma" if img.ndim == 2 else None)
        ax.set_title(title)
        ax.axis("off")
    return _save(fig, path)


def mesh_view(vertices: np.ndarray, path: Path, title: str, max_triangles: int = 20000) -> str:
    """vertices: [3T x 3] triangle list (as in a Marker TRIANGLE_LIST)."""
    tris = vertices[: (len(vertices) // 3) * 3].reshape(-1, 3, 3)
    if len(tris) > max_triangles:
        tris = tris[np.linspace(0, len(tris) - 1, max_triangles).astype(int)]
    fig = plt.figure(figsize=(5, 4))
    ax = fig.add_subplot(projection="3d")
    if len(tris):
        normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
        shade = 0.45 + 0.55 * np.abs(normals @ np.array([0.3, 0.3, 0.9]) / np.linalg.norm([0.3, 0.3, 0.9]))
        # Colour by height: a flat survey (a tidal flat is 130 m wide and a few m high) shaded grey
        # on white is invisible; the z axis gets its own range for the same reason.
        z = tris[:, :, 2].mean(axis=1)
        height = (z - z.min()) / max(float(np.ptp(z)), 1e-6)
        colours = plt.cm.viridis(height)
        colours[:, :3] *= shade[:, None]
        ax.add_collection3d(Poly3DCollection(tris, facecolors=colours, edgecolor="none"))
        lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
        centre, span = (lo + hi) / 2, float((hi[:2] - lo[:2]).max()) / 2 or 1.0
        for axis, c in zip("xy", centre):
            getattr(ax, f"set_{axis}lim")(c - span, c + span)
        ax.set_zlim(lo[2] - 0.05 * span, hi[2] + 0.05 * span)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    ax.set_title(f"{title}\n({len(tris)} triangles, colour = height, z stretched)", fontsize=9)
    return _save(fig, path)


def bev_boxes(pred, gt, path: Path, title: str, min_score: float = 0.3, *, extent: tuple[float, float] = (64.0, 32.0),
              points: np.ndarray | None = None) -> str:  # fmt: skip
    """Ground-truth and detected boxes (score >= min_score) seen from above; extent = (x_max, y_half) of
    the plot, metres; points: [N x >=2] radar points (base_link) drawn under the boxes."""
    if pred is not None and len(pred):
        pred = pred.select(pred.score >= min_score)
    fig, ax = plt.subplots(figsize=(4.5, 4.5 * extent[0] / (2 * extent[1])))
    if points is not None and len(points):
        ax.scatter(-points[:, 1], points[:, 0], s=1.5, c="0.55", lw=0, label="radar returns")
    for boxes, colour, label in (
        (gt, "tab:green", "ground truth"),
        (pred, "tab:red", f"detected, score >= {min_score}"),
    ):
        if boxes is None or not len(boxes):
            continue
        for i, corners in enumerate(box_corners(boxes.bev)):
            # BEV plot with x forward pointing up, y left pointing left (REP-103 seen from above).
            ax.add_patch(
                Polygon(corners[:, ::-1] * [-1, 1], fill=False, ec=colour, lw=1.5, label=label if i == 0 else None)
            )
    ax.set_xlim(-extent[1], extent[1])
    ax.set_ylim(0, extent[0])
    ax.set_xlabel("-y (m, right)")
    ax.set_ylabel("x (m, forward)")
    ax.set_aspect("equal")
    # Below the axes: inside, it hid the farthest boxes.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize="small", markerscale=4, frameon=False)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def trajectory(est_xy: np.ndarray, ref_xy: np.ndarray, path: Path, title: str) -> str:
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot(ref_xy[:, 0], ref_xy[:, 1], "g-", lw=2, label="ground truth")
    ax.plot(est_xy[:, 0], est_xy[:, 1], "r--", lw=1.5, label="ICP odometry")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend()
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def registration_overlay(map_xyz: np.ndarray, scan_xyz: np.ndarray, path: Path, title: str) -> str:
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    if len(map_xyz):
        ax.scatter(map_xyz[:, 0], map_xyz[:, 1], s=0.5, c="0.6", label="local map")
    if len(scan_xyz):
        ax.scatter(scan_xyz[:, 0], scan_xyz[:, 1], s=0.8, c="tab:red", label="registered scan")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(markerscale=8)
    ax.set_title(title)
    return _save(fig, path)
