"""Poses from images alone: structure from motion with COLMAP (pycolmap), written as a transforms.json.

The recipe of nerfstudio's `ns-process-data images` on a CPU: SIFT features on one shared OPENCV camera,
exhaustive matching, incremental mapping; the largest model gives every registered image its pose and the
camera its intrinsics and distortion. The world is then centred on the cameras and scaled so that they lie
within a unit sphere (SfM has no metric scale), and the poses are written in the OpenGL convention that
`data.load_transforms` reads.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seafuse_recon.cameras import GL_TO_CV
from seafuse_recon.data import DatasetError
from seafuse_recon.frames import pose_distance

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass
class SfmConfig:
    """Structure from motion of an image folder."""

    max_image_size: int = 800
    """Longer image side SIFT runs at, px (images are not changed on disk), >= 256."""
    max_num_features: int = 8192
    """SIFT features per image, >= 512."""
    threads: int = 2
    """CPU threads of feature extraction and matching (the mapper runs one), >= 1."""
    min_registered: int = 3
    """Fewer registered images than this is a failure, >= 3."""
    seed: int = 0
    """Seed of the mapper's random sampling."""


@dataclass
class SfmResult:
    """What the reconstruction gave."""

    transforms_path: Path
    registered: list[str]
    """Image file names with a pose."""
    unregistered: list[str]
    seconds: float
    points: int
    """Triangulated 3D points of the chosen model."""


def image_files(folder: Path) -> list[Path]:
    """The images of a folder (not recursive), sorted by name."""
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())


def _progress(stage: str, done: int, total: int) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    print(f"\r  sfm {stage:<10} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="", file=sys.stderr)
    if done >= total:
        print(file=sys.stderr)


def recover_poses(images_dir: str | Path, out_dir: str | Path, *, config: SfmConfig | None = None) -> SfmResult:
    """Run SfM on the images of `images_dir` and write `out_dir/transforms.json` (file paths relative to it).

    Raises:
        DatasetError: fewer than 3 images, identical images only, or fewer than `min_registered` registered.
    """
    try:
        import pycolmap
    except ImportError as exc:
        raise DatasetError(f"structure from motion needs pycolmap (make setup installs it): {exc}") from exc
    cfg = config or SfmConfig()
    pycolmap.logging.minloglevel = 2  # errors only: the progress line says where it is
    images_dir, out_dir = Path(images_dir).resolve(), Path(out_dir).resolve()
    files = image_files(images_dir)
    if len(files) < 3:
        raise DatasetError(f"{images_dir}: {len(files)} images, structure from motion needs at least 3")
    work = out_dir / "colmap"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    start = time.perf_counter()
    try:
        model = _reconstruct(pycolmap, images_dir, files, work, cfg)
    except RuntimeError as exc:  # COLMAP's own failures (unreadable image, database, solver)
        raise DatasetError(f"{images_dir}: structure from motion failed: {exc}") from exc
    registered = sorted(image.name for image in model.images.values())
    if len(registered) < cfg.min_registered:
        raise DatasetError(f"{images_dir}: structure from motion registered {len(registered)} of {len(files)} images")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "transforms.json"
    path.write_text(json.dumps(transforms_of(model, images_dir, out_dir), indent=1))
    unregistered = sorted({f.name for f in files} - set(registered))
    return SfmResult(path, registered, unregistered, time.perf_counter() - start, len(model.points3D))


def _reconstruct(pycolmap, images_dir: Path, files: list[Path], work: Path, cfg: SfmConfig):
    """Features, exhaustive matches and incremental mapping; the model with the most registered images."""
    database = work / "database.db"
    _progress("features", 0, 3)
    extraction = pycolmap.FeatureExtractionOptions(num_threads=cfg.threads, max_image_size=cfg.max_image_size)
    extraction.sift.max_num_features = cfg.max_num_features
    reader = pycolmap.ImageReaderOptions(camera_model="OPENCV")
    pycolmap.extract_features(database, images_dir, image_names=[f.name for f in files],
                              camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                              extraction_options=extraction, device=pycolmap.Device.cpu)  # fmt: skip
    _progress("matching", 1, 3)
    matching = pycolmap.FeatureMatchingOptions(num_threads=cfg.threads)
    pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    _progress("mapping", 2, 3)
    # Several models: a poor initial pair that grows into a small model no longer ends the mapping (the largest
    # model is kept). One mapper thread: with more, which initial pair won changed from run to run.
    options = pycolmap.IncrementalPipelineOptions(num_threads=1, random_seed=cfg.seed, multiple_models=True)
    models = pycolmap.incremental_mapping(database, images_dir, work / "sparse", options=options)
    _progress("done", 3, 3)
    if not models:
        raise DatasetError(
            f"{images_dir}: structure from motion registered no images (too few matches, or no baseline)"
        )
    return max(models.values(), key=lambda m: m.num_reg_images())


def transforms_of(model, images_dir: Path, out_dir: Path) -> dict:
    """A nerfstudio / instant-ngp transforms dict of a pycolmap Reconstruction with one OPENCV camera: the
    camera centres moved to the origin and scaled into the unit sphere, camera-to-world in OpenGL axes."""
    camera = next(iter(model.cameras.values()))
    fx, fy, cx, cy, k1, k2, p1, p2 = (float(v) for v in camera.params)
    names, c2w_cv = [], []
    for image in sorted(model.images.values(), key=lambda im: im.name):
        cam_from_world = np.vstack([image.cam_from_world().matrix(), [0.0, 0.0, 0.0, 1.0]])
        names.append(image.name)
        c2w_cv.append(np.linalg.inv(cam_from_world))
    c2w_cv = np.stack(c2w_cv)
    centre = c2w_cv[:, :3, 3].mean(0)
    scale = 1.0 / max(np.linalg.norm(c2w_cv[:, :3, 3] - centre, axis=1).max(), 1e-9)
    c2w_cv[:, :3, 3] = (c2w_cv[:, :3, 3] - centre) * scale
    frames = [{"file_path": os.path.relpath(images_dir / name, out_dir), "transform_matrix": (c2w @ GL_TO_CV).tolist()}
              for name, c2w in zip(names, c2w_cv, strict=True)]  # fmt: skip
    points = np.array([p.xyz for p in model.points3D.values()]).reshape(-1, 3)
    return {"fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy, "w": int(camera.width), "h": int(camera.height),
            "k1": k1, "k2": k2, "p1": p1, "p2": p2, "camera_model": "OPENCV", "frames": frames,
            **declared_cube((points - centre) * scale),
            "sfm": {"tool": "pycolmap", "world_scale": scale, "world_centre": centre.tolist()}}  # fmt: skip


def declared_cube(points: np.ndarray) -> dict:
    """Instant-NGP's aabb_scale / scale / offset declaring the cube about the 2-98 % bounds of the sparse points
    [N x 3] (the scene the photos see, in the transforms' world frame); {} for fewer than 10 points."""
    if len(points) < 10:
        return {}
    low, high = np.percentile(points, 2, axis=0), np.percentile(points, 98, axis=0)
    side = float(max((high - low).max(), 1e-6))
    corner = (low + high) / 2 - side / 2
    # Instant-NGP maps p to (p_y, p_z, p_x) * scale + offset and renders [0.5 - aabb_scale / 2, 0.5 + aabb_scale / 2].
    return {"aabb_scale": 1, "scale": 1.0 / side, "offset": (-corner[[1, 2, 0]] / side).tolist()}


def similarity_align(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) minimising |s R source + t - target|^2 over [N x 3] point pairs (Umeyama)."""
    mean_s, mean_t = source.mean(0), target.mean(0)
    xs, xt = source - mean_s, target - mean_t
    u, d, vt = np.linalg.svd(xt.T @ xs / len(source))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ flip @ vt
    scale = float(np.trace(np.diag(d) @ flip) / (xs**2).sum() * len(source))
    return scale, rot, mean_t - scale * rot @ mean_s


def pose_errors(recovered: dict, reference: dict) -> dict[str, float]:
    """Rotation error (deg) per image of two transforms dicts (frames matched by file name) after the
    similarity that best aligns the recovered camera centres onto the reference ones."""
    poses = [{Path(f["file_path"]).name: np.asarray(f["transform_matrix"]) for f in d["frames"]}
             for d in (recovered, reference)]  # fmt: skip
    names = sorted(set(poses[0]) & set(poses[1]))
    if len(names) < 3:
        raise ValueError(f"{len(names)} images in common, need 3 to align")
    scale, rot, shift = similarity_align(*(np.stack([p[n][:3, 3] for n in names]) for p in poses))
    errors = {}
    for n in names:
        aligned = np.eye(4)
        aligned[:3, :3], aligned[:3, 3] = rot @ poses[0][n][:3, :3], scale * rot @ poses[0][n][:3, 3] + shift
        errors[n] = pose_distance(poses[1][n], aligned)[1]
    return errors
