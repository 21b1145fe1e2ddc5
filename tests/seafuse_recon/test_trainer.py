"""Two-iteration CPU smoke test of every trainer configuration, checkpoints, rendering, export."""

import numpy as np
import open3d as o3d
import pytest
import torch

from seafuse_common.config import from_flat
from seafuse_recon.cli import build_config
from seafuse_recon.config import PRESETS, ReconConfig
from seafuse_recon.data import load_transforms
from seafuse_recon.exporter import ExportCancelledError, export_all, extract_mesh, surface_cloud
from seafuse_recon.geometry import in_free_space
from seafuse_recon.trainer import Trainer

SMALL = {"batch_rays": 64, "sampler.num_samples": 16, "field.num_levels": 4, "field.log2_hashmap_size": 12,
         "sampler.occupancy_resolution": 16, "sampler.occupancy_warmup": 1, "sampler.occupancy_update_every": 1,
         "mesh_resolution": 16, "threads": 1}  # fmt: skip

CONFIGS = {
    **{name: dict(values) for name, values in PRESETS.items()},
    "water": {"field.water": True},
    "cone": {"sampler.cone": True},
    "pose_refine": {"pose.refine": True, "pose.coarse_to_fine_steps": 2},
}


def small_config(**extra) -> ReconConfig:
    return from_flat(ReconConfig, {**SMALL, **extra})


@pytest.fixture(scope="module")
def frames(tiny_dataset):
    return load_transforms(tiny_dataset, holdout_every=4)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_two_iterations(frames, name):
    train, test = frames
    trainer = Trainer.from_frames(small_config(**CONFIGS[name]), train)
    untrained = trainer.evaluate(test[:1]).psnr
    before = [p.detach().clone() for p in trainer.model.parameters()]
    for _ in range(2):
        result = trainer.step()
        assert np.isfinite(list(result.losses.values())).all() and result.rays > 0
    assert any(not torch.equal(a, b) for a, b in zip(before, trainer.model.parameters()))
    assert "rgb" in result.losses
    if CONFIGS[name].get("field.mode") == "sdf":
        assert "eikonal" in result.losses
    ev = trainer.evaluate(test[:1])
    # Two steps move the held-out PSNR by +0.04 to +0.09 dB from the untrained 11.9 to 12.1 (every
    # configuration): a step that diverges or a broken renderer drops it.
    assert ev.psnr >= untrained - 0.05 and ev.psnr >= 11.5, (untrained, ev.psnr)
    assert 0 <= ev.ssim <= 0.2 and 0 < ev.depth_error_m < 1.0, ev


def test_vanilla_baseline_two_iterations(frames):
    train, _ = frames
    trainer = Trainer.from_frames(small_config(), train, model="vanilla")
    for _ in range(2):
        result = trainer.step()
    assert {"rgb", "rgb_coarse"} <= set(result.losses)
    out = trainer.render_image(train[0].intrinsics, train[0].c2w, 8, 6)
    assert out["rgb"].shape == (6, 8, 3)


def test_ambient_frames_train_their_own_head(frames):
    from seafuse_recon.data import Frame

    train, _ = frames
    amb = [
        Frame(image=f.image.mean(axis=2).astype(np.float32) / 255.0, intrinsics=f.intrinsics, c2w=f.c2w)
        for f in train[:2]
    ]
    trainer = Trainer.from_frames(small_config(**{"loss.ambient_weight": 1.0}), train + amb)
    assert "ambient" in trainer.step().losses


def test_training_improves_and_checkpoint_round_trip(frames, tmp_path):
    train, _ = frames
    config = small_config(**{"batch_rays": 256, "sampler.num_samples": 24})
    trainer = Trainer.from_frames(config, train)
    first = trainer.evaluate(train[:2]).psnr
    trainer.fit(seconds=1e9, max_steps=30)
    after = trainer.evaluate(train[:2]).psnr
    assert after > first + 1.0, (first, after)
    path = tmp_path / "ckpt.pt"
    trainer.save(path)
    loaded = Trainer.load(path)
    a = trainer.render_image(train[0].intrinsics, train[0].c2w, 24, 18)
    b = loaded.render_image(train[0].intrinsics, train[0].c2w, 24, 18)
    assert np.allclose(a["rgb"], b["rgb"], atol=1e-4)
    # weights_only loading works on the raw file too
    state = torch.load(path, weights_only=True)
    assert state["kind"] == "hash" and "model" in state


def test_export_writes_cloud_and_mesh(frames, tmp_path):
    train, _ = frames
    trainer = Trainer.from_frames(small_config(**{"field.mode": "sdf", "batch_rays": 128}), train)
    trainer.fit(seconds=1e9, max_steps=30)
    info = export_all(trainer, tmp_path)
    # 30 steps: 1255 faces and 25 surface points (after 5 steps the SDF has no zero crossing yet).
    assert info["mesh_faces"] >= 1000 and info["cloud_points"] >= 20, info
    mesh = o3d.io.read_triangle_mesh(str(tmp_path / "mesh.ply"))
    assert len(mesh.triangles) == info["mesh_faces"] and len(mesh.vertices) == info["mesh_vertices"]
    assert len(o3d.io.read_point_cloud(str(tmp_path / "cloud.ply")).points) == info["cloud_points"]


def test_export_carves_what_the_lidar_found_empty(frames):
    train, _ = frames
    trainer = Trainer.from_frames(small_config(**{"field.mode": "sdf", "batch_rays": 128}), train)
    trainer.fit(seconds=1e9, max_steps=30)
    kept, _ = surface_cloud(trainer)
    _, faces = extract_mesh(trainer, cloud=kept)
    # Every ray of the first view found empty to 100 m: nothing it sees may be exported.
    first = min(trainer.frames)
    trainer.frames[first].free_range = np.full(trainer.frames[first].size, 100.0, np.float32)
    carved, _ = surface_cloud(trainer)
    carved_verts, carved_faces = extract_mesh(trainer, cloud=carved)
    assert len(carved) < len(kept) and len(carved_faces) < len(faces), (len(kept), len(carved))
    view = [(train[0].intrinsics, trainer.frame_pose(first), trainer.frames[first].free_range)]
    assert not in_free_space(carved, view).any()
    assert not in_free_space(carved_verts[carved_faces].mean(axis=1), view).any()
    assert len(surface_cloud(trainer, carve=False)[0]) == len(kept)


def test_export_stops_at_its_next_step_when_asked(frames):
    """The node's shutdown cancels a running export (trainer_node.close): the stop check is polled
    between frames and grid chunks, and the export ends with ExportCancelledError at the first True."""
    train, _ = frames
    trainer = Trainer.from_frames(small_config(**{"field.mode": "sdf", "mesh_resolution": 48}), train)
    trainer.fit(seconds=1e9, max_steps=2)
    polls = []

    def stop_after(n):
        return lambda: polls.append(1) or len(polls) > n

    extract_mesh(trainer, should_stop=stop_after(10**6))
    full_polls = len(polls)
    assert full_polls >= 4  # grid chunks (49^3 points: 2), before and after the tetrahedra, culling
    for stop_at in (0, 1, full_polls - 1):
        polls.clear()
        with pytest.raises(ExportCancelledError):
            extract_mesh(trainer, should_stop=stop_after(stop_at))
        assert len(polls) == stop_at + 1
    polls.clear()
    with pytest.raises(ExportCancelledError):
        surface_cloud(trainer, stride=8, should_stop=stop_after(1))
    assert len(polls) == 2


def test_pose_refinement_reduces_the_pose_error(tmp_path):
    from seafuse_recon.bench import perturb, relative_pose_error
    from seafuse_recon.synthetic import write_dataset

    train, _ = load_transforms(write_dataset(tmp_path / "scene", num_frames=12, width=48, height=36), holdout_every=6)
    noisy = perturb(train, rot_deg=2.0, trans_frac=0.02, seed=0)
    truth = np.stack([f.gt_c2w for f in noisy])
    rot0, trans0 = relative_pose_error(np.stack([f.c2w for f in noisy]), truth)
    values = {"batch_rays": 256, "sampler.num_samples": 24, "field.num_levels": 8, "field.log2_hashmap_size": 14,
              "sampler.occupancy_resolution": 16, "threads": 1, "pose.refine": True}  # fmt: skip
    trainer = Trainer.from_frames(from_flat(ReconConfig, values), noisy)
    trainer.fit(seconds=1e9, max_steps=100)
    rot, trans = relative_pose_error(np.stack([trainer.frame_pose(s) for s in sorted(trainer.frames)]), truth)
    # 100 steps: relative rotation error 2.53 -> 1.20 deg (x 0.47), translation 0.087 -> 0.057 (x 0.65).
    assert rot <= 0.57 * rot0 and trans <= 0.78 * trans0, (rot0, rot, trans0, trans)


def test_pose_learning_rate_warms_up_then_decays(frames):
    train, _ = frames
    values = {
        "pose.refine": True,
        "pose.lr": 1e-2,
        "pose.warmup_steps": 2,
        "pose.decay_steps": 4,
        "pose.lr_final": 1e-4,
    }
    trainer = Trainer.from_frames(small_config(**values), train)
    lrs, moved = [], []
    for _ in range(8):
        trainer.step()
        lrs.append(trainer.optimizer.param_groups[-1]["lr"])
        moved.append(float(trainer.pose_xi.detach().abs().sum()))
    assert moved[:2] == [0.0, 0.0] and moved[2] > 0  # still during the warm-up, moving after it
    np.testing.assert_allclose(lrs, [0, 0, 1e-2, 1e-2 * 0.01**0.25, 1e-3, 1e-2 * 0.01**0.75, 1e-4, 1e-4], rtol=1e-9)


def test_ablation_presets_without_lidar_use_no_depth():
    """Paper 000 Table 3: 'density' and '+SDF' train on images alone; LiDAR enters at 'sdf_lidar'."""
    for name in ("density", "sdf"):
        cfg = from_flat(ReconConfig, PRESETS[name])
        assert cfg.loss.depth_weight == 0 and (cfg.field.mode == "density" or cfg.loss.sdf_depth_weight == 0)
    lidar = from_flat(ReconConfig, PRESETS["sdf_lidar"])
    assert lidar.loss.depth_weight > 0 and lidar.loss.sdf_depth_weight > 0


def test_build_config_presets_and_overrides():
    cfg = build_config("full", ["batch_rays=128", "field.mode=density"])
    assert cfg.batch_rays == 128 and cfg.field.mode == "density" and cfg.pose.refine
