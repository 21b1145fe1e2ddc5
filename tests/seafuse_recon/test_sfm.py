"""Poses from images alone (seafuse_recon.sfm, pycolmap): a subset of the real fox capture is posed within a
degree of its published COLMAP poses and trains through `seafuse recon fit IMAGES_DIR`; degenerate folders
fail with a clear message; the similarity alignment is exact on a known transform."""

import json
import shutil
import subprocess

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from seafuse_recon.data import DatasetError, declared_box
from seafuse_recon.sfm import SfmConfig, declared_cube, pose_errors, recover_poses, similarity_align
from tests.helpers import PYTHON, real_data

FOX = "instant_ngp_fox"
# Measured: every 4th of the 50 fox photos (13 images), the default SfmConfig: all 13 registered, median
# rotation error 0.66 deg (max 0.80) against the published poses.
MEDIAN_ROTATION_ERROR_MAX_DEG = 1.0


def test_fox_subset_is_posed_like_the_published_poses_and_trains(tmp_path):
    fox = real_data(FOX)
    images = tmp_path / "fox_images"
    images.mkdir()
    for path in sorted((fox / "images").glob("*.jpg"))[::4]:
        shutil.copy(path, images / path.name)
    sfm_dir, report = tmp_path / "sfm", tmp_path / "report.json"
    cmd = [PYTHON, "-m", "seafuse_ros.cli", "recon", "fit", str(images), "--sfm-dir", str(sfm_dir), "--downscale", "8",
           "--max-steps", "2", "--report", str(report), "--set", "threads=1", "--set", "batch_rays=64"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "13 of 13 images posed" in proc.stderr
    recovered = json.loads((sfm_dir / "transforms.json").read_text())
    errors = pose_errors(recovered, json.loads((fox / "transforms.json").read_text()))
    assert len(errors) == 13 and np.median(list(errors.values())) <= MEDIAN_ROTATION_ERROR_MAX_DEG
    rep = json.loads(report.read_text())
    assert rep["train_frames"] + rep["test_frames"] == 13 and rep["test_frames"] == 2  # views 0 and 8 held out
    # The sparse points declare the scene's cube, so the capture trains bounded in it.
    assert recovered["aabb_scale"] == 1 and rep["scene_box"] == "declared (aabb_scale)" and rep["preset"] == "bounded"


def test_identical_images_are_a_clear_failure(tmp_path):
    texture = cv2.resize(np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8), (640, 480))
    for i in range(4):
        cv2.imwrite(str(tmp_path / f"{i:02d}.png"), texture)
    with pytest.raises(DatasetError, match="structure from motion registered"):
        recover_poses(tmp_path, tmp_path / "out", config=SfmConfig(threads=1, max_image_size=640))


def test_fewer_than_three_images_is_a_clear_failure(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(DatasetError, match="1 images, structure from motion needs at least 3"):
        recover_poses(tmp_path, tmp_path / "out")


def test_similarity_alignment_recovers_a_known_transform():
    points = np.random.default_rng(1).normal(size=(20, 3))
    rot = Rotation.from_euler("xyz", [10, -35, 120], degrees=True).as_matrix()
    scale, r, t = similarity_align(points, 2.5 * points @ rot.T + [1.0, -2.0, 0.5])
    assert np.isclose(scale, 2.5) and np.allclose(r, rot) and np.allclose(t, [1.0, -2.0, 0.5])


def test_the_sparse_points_declare_the_cube_about_their_bounds(tmp_path):
    rng = np.random.default_rng(0)
    points = np.concatenate([rng.uniform([-1.0, -2.0, 0.0], [3.0, 1.0, 0.5], (2000, 3)), [[500.0, 0.0, 0.0]]])
    meta = declared_cube(points)  # the outlier lies past the 98th percentile
    (tmp_path / "transforms.json").write_text(json.dumps({**meta, "frames": []}))
    box = declared_box(tmp_path, [])
    side = box[1] - box[0]
    assert np.allclose(side, side[0]) and 3.7 < side[0] < 4.0, "a cube as wide as the points' widest axis"
    assert np.allclose((box[0] + box[1]) / 2, [1.0, -0.5, 0.25], atol=0.1)
    assert declared_cube(points[:5]) == {}
