"""PNG figures of the demo report (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import ConnectionPatch, Polygon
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


def render_view(images: list[np.ndarray], titles: list[str], depths: list[np.ndarray], depth_titles: list[str],
                path: Path) -> str:  # fmt: skip
    """Colour panels, then z-depth panels [H x W] (m, <= 0 = none: grey) on one colour scale and colourbar
    (logarithmic when the depths span more than 4x)."""
    valid = [d[np.isfinite(d) & (d > 0)] for d in depths]
    values = np.concatenate(valid) if any(v.size for v in valid) else np.ones(1)
    lo, hi = np.percentile(values, [1, 99]).clip(0.1)
    wide = hi > 4 * lo  # a sea to its horizon spans 4-100 m: a linear scale would hide the near range
    norm = matplotlib.colors.LogNorm(lo, hi) if wide else matplotlib.colors.Normalize(lo, hi)
    cmap = plt.get_cmap("magma").with_extremes(bad="0.8")
    count = len(images) + len(depths)
    fig, axes = plt.subplots(1, count + 1, figsize=(3.6 * count + 0.8, 3.2),
                             gridspec_kw={"width_ratios": [1.0] * count + [0.05]})  # fmt: skip
    for ax, img, title in zip(axes, images, titles):
        ax.imshow(img)
        ax.set_title(title)
        ax.axis("off")
    for ax, depth, title in zip(axes[len(images) : count], depths, depth_titles):
        shown = ax.imshow(np.ma.masked_less_equal(np.nan_to_num(depth), 0.0), cmap=cmap, norm=norm)
        ax.set_title(title)
        ax.axis("off")
    bar = fig.colorbar(shown, cax=axes[count], label="z-depth (m); grey: none")
    if wide:
        bar.minorticks_off()
        ticks = [t for t in (1, 2, 5, 10, 20, 50, 100, 200, 500) if lo <= t <= hi]
        bar.set_ticks(ticks, labels=[str(t) for t in ticks])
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


def _stretch(image: np.ndarray) -> np.ndarray:
    """Grey image in [0, 1]: RGB averaged, then its 1 - 99.5 percentiles stretched (a 16-bit ambient image)."""
    grey = image.astype(np.float64).mean(axis=2) if image.ndim == 3 else image.astype(np.float64)
    lo, hi = np.percentile(grey, [1.0, 99.5])
    return np.clip((grey - lo) / max(hi - lo, 1e-9), 0.0, 1.0)


def _panorama_window(image1: np.ndarray, columns: np.ndarray, margin: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(the panorama's columns around `columns` (wrapping), the columns' x in that window)."""
    width = image1.shape[1]
    ang = 2 * np.pi * columns / width
    centre = (np.angle(np.mean(np.exp(1j * ang))) % (2 * np.pi)) * width / (2 * np.pi)
    offset = (columns - centre + width / 2) % width - width / 2
    lo = int(np.floor(offset.min())) - margin
    hi = min(int(np.ceil(offset.max())) + margin, lo + width - 1)
    idx = (np.round(centre).astype(int) + np.arange(lo, hi + 1)) % width
    return image1[:, idx], offset - lo + (centre - np.round(centre))


def correspondences(example: dict, path: Path, title: str, *, correct_px: float = 3.0, max_lines: int = 200) -> str:
    """Published correspondences against ground truth: the camera image above, the ambient image below (a panorama
    cut to the columns its correspondences and their truths fall in, rows drawn `example["aspect"]` tall); a line
    is green where the correspondence lies within correct_px of its truth, red where not (a cross at the truth),
    grey where it is unscorable; correspondences published off the ambient image are counted, not drawn; of more
    than max_lines every k-th is drawn. example: `evaluate.correspondence_metrics`' "example"."""
    pair, kpts0, kpts1, truth, errors = (example[k] for k in ("pair", "kpts0", "kpts1", "truth", "errors"))
    h1, w1 = pair.image1.shape[:2]
    on = (kpts1[:, 0] >= -0.5) & (kpts1[:, 0] <= w1 - 0.5) & (kpts1[:, 1] >= -0.5) & (kpts1[:, 1] <= h1 - 0.5)
    every = max(1, int(np.ceil(on.sum() / max_lines)))  # a panorama's grid would cover the figure in lines
    kpts0, kpts1, truth, errors = (a[on][::every] for a in (kpts0, kpts1, truth, errors))
    image1, x1, xt = pair.image1, kpts1[:, 0].copy(), truth[:, 0].copy()
    finite = np.isfinite(xt)
    if example["panoramic"] and len(kpts1):
        image1, xs = _panorama_window(image1, np.concatenate([x1, xt[finite]]))
        x1, xt[finite] = xs[: len(x1)], xs[len(x1) :]
    aspect = float(example.get("aspect", 1.0))
    ratio0, ratio1 = pair.image0.shape[0] / pair.image0.shape[1], image1.shape[0] * aspect / image1.shape[1]
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(6.0, 6.0 * (ratio0 + ratio1) + 0.8),
                                   gridspec_kw={"height_ratios": [ratio0, ratio1]})  # fmt: skip
    ax0.imshow(_stretch(pair.image0), cmap="gray")
    ax1.imshow(_stretch(image1), cmap="gray", aspect=aspect)
    wrong = np.isfinite(errors) & (errors > correct_px)
    for i in np.argsort(np.nan_to_num(errors, nan=-1.0)):  # grey first, red on top
        colour = "0.6" if not np.isfinite(errors[i]) else "tab:red" if wrong[i] else "tab:green"
        fig.add_artist(ConnectionPatch(xyA=(kpts0[i, 0], kpts0[i, 1]), coordsA=ax0.transData, xyB=(x1[i], kpts1[i, 1]),
                                       coordsB=ax1.transData, color=colour, lw=0.6, alpha=0.8))  # fmt: skip
    shown = wrong & finite & (truth[:, 1] >= -0.5) & (truth[:, 1] <= h1 - 0.5)
    ax1.scatter(xt[shown], truth[shown, 1], marker="x", s=12, c="tab:red", lw=0.8)
    ax0.set_title(title, fontsize=9)
    where = " (panorama columns around the camera)" if example["panoramic"] else ""
    drawn = f"1 in {every} drawn; " if every > 1 else ""
    ax1.set_xlabel(f"ambient image{where}; {drawn}x: truth of a wrong one; {int((~on).sum())} published off the image")
    for ax in (ax0, ax1):
        ax.set_xticks([])
        ax.set_yticks([])
    return _save(fig, path)
