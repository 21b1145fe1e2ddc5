"""Checkpoints: round trip (identical renders, training state), refusal of truncated / foreign /
incompatible files, atomic writes (a SIGKILL mid-write never leaves a torn file), and resuming an
incremental session from its periodic checkpoint."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import textwrap
import threading
import time

import numpy as np
import pytest
import torch

from seafuse_common.config import from_flat
from seafuse_recon.autosave import SessionCheckpointer
from seafuse_recon.checkpoint import CheckpointError, atomic_save, load_trainer, read_checkpoint, save_checkpoint
from seafuse_recon.config import ReconConfig
from seafuse_recon.data import load_transforms
from seafuse_recon.session import ReconSession
from seafuse_recon.trainer import Trainer
from tests.helpers import PYTHON, ROOT
from tests.seafuse_recon.test_session import SMALL as SESSION_SMALL
from tests.seafuse_recon.test_session import feed

SMALL = {"batch_rays": 64, "sampler.num_samples": 16, "field.num_levels": 4, "field.log2_hashmap_size": 12,
         "sampler.occupancy_resolution": 16, "sampler.occupancy_warmup": 1, "sampler.occupancy_update_every": 2,
         "threads": 1}  # fmt: skip


def config(**extra) -> ReconConfig:
    return from_flat(ReconConfig, {**SMALL, **extra})


@pytest.fixture(scope="module")
def frames(tiny_dataset):
    return load_transforms(tiny_dataset, holdout_every=4)


@pytest.fixture(scope="module")
def trained(frames, tmp_path_factory):
    """A trainer after 6 steps and its checkpoint file."""
    train, _ = frames
    trainer = Trainer.from_frames(config(), train)
    trainer.fit(seconds=1e9, max_steps=6)
    path = tmp_path_factory.mktemp("ckpt") / "checkpoint.pt"
    saved = save_checkpoint(trainer, path)
    assert saved.bytes == path.stat().st_size and saved.step == 6
    return trainer, path


def test_round_trip_renders_identically_and_keeps_training_state(frames, trained):
    _train, test = frames
    trainer, path = trained
    loaded, notes = load_trainer(path, config=trainer.config, capacity=trainer.capacity)
    assert notes == []
    assert loaded.step_count == 6 and loaded.train_seconds == pytest.approx(trainer.train_seconds)
    assert loaded.rays_trained == trainer.rays_trained and not loaded.frames  # frames are not saved
    f = test[0]
    a = trainer.render_image(f.intrinsics, f.c2w, 24, 18)
    b = loaded.render_image(f.intrinsics, f.c2w, 24, 18)
    for key in ("rgb", "depth", "acc"):
        assert np.array_equal(a[key], b[key]), key
    # Adam moments and the random generator continue where they were, not from scratch.
    sa, sb = trainer.optimizer.state_dict()["state"], loaded.optimizer.state_dict()["state"]
    assert sa.keys() == sb.keys() and all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    assert torch.equal(trainer.generator.get_state(), loaded.generator.get_state())
    assert torch.equal(trainer.model.occupancy.mask, loaded.model.occupancy.mask)
    # The legacy API (CLI) reads the same file with weights_only=True.
    assert Trainer.load(path).step_count == 6
    assert torch.load(path, weights_only=True)["format"] == "seafuse_recon.trainer"


def test_truncated_foreign_and_garbage_files_are_refused(trained, tmp_path):
    _, path = trained
    data = path.read_bytes()
    cases = {
        "truncated_half.pt": data[: len(data) // 2],
        "truncated_tail.pt": data[:-100],
        "empty.pt": b"",
        "garbage.pt": bytes(range(256)) * 64,
    }
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(CheckpointError, match="unreadable"):
            read_checkpoint(tmp_path / name)
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="missing model"):
        read_checkpoint(tmp_path / "foreign.pt")
    torch.save(ReconConfig(), tmp_path / "pickled_object.pt")  # weights_only refuses arbitrary classes
    with pytest.raises(CheckpointError, match="unreadable"):
        read_checkpoint(tmp_path / "pickled_object.pt")
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        read_checkpoint(tmp_path / "absent.pt")


def test_incompatible_checkpoints_are_refused(trained):
    trainer, path = trained
    with pytest.raises(CheckpointError, match="architecture differs.*field.num_levels"):
        load_trainer(path, config=config(**{"field.num_levels": 5}), capacity=trainer.capacity)
    with pytest.raises(CheckpointError, match="frame capacity"):
        load_trainer(path, config=trainer.config, capacity=trainer.capacity + 1)
    other_box = trainer.model_aabb.numpy() + 1.0
    with pytest.raises(CheckpointError, match="scene box"):
        load_trainer(path, config=trainer.config, capacity=trainer.capacity, aabb=other_box)
    # Hyper-parameters that do not shape tensors may change between runs; the new ones are used.
    loaded, _ = load_trainer(path, config=config(**{"lr": 5e-3, "batch_rays": 32}), capacity=trainer.capacity)
    assert loaded.config.batch_rays == 32 and loaded.optimizer.param_groups[0]["lr"] == 5e-3


def test_failed_write_keeps_the_previous_checkpoint(trained, tmp_path):
    trainer, _ = trained
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(trainer, path)
    before = path.read_bytes()
    with pytest.raises(TypeError, match="pickle"):
        atomic_save({"w": torch.zeros(1000), "bad": threading.Lock()}, path)  # fails half-way through
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]


WRITER = """
import sys, torch
from seafuse_recon.checkpoint import atomic_save
state = {"model": {"w": torch.randn(1_500_000)}, "step": 0}
print("ready", flush=True)
for i in range(100000):
    state["step"] = i
    atomic_save(state, sys.argv[1])
"""


def test_sigkill_during_writes_never_leaves_a_torn_checkpoint(tmp_path):
    path = tmp_path / "checkpoint.pt"
    for attempt in range(3):
        proc = subprocess.Popen([PYTHON, "-c", textwrap.dedent(WRITER), str(path)], cwd=ROOT, stdout=subprocess.PIPE,
                                text=True)  # fmt: skip
        assert proc.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 30.0
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.13 + 0.07 * attempt)  # somewhere in the middle of a 6 MB write
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        state = torch.load(path, weights_only=True)  # the last complete write, never a partial one
        assert state["model"]["w"].shape == (1_500_000,)
    # Left-over temporary files of killed writers are removed by the next resume.
    session = ReconSession(from_flat(ReconConfig, SESSION_SMALL), tolerance_s=0.01)
    SessionCheckpointer(session, path, capacity=6).resume()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_session_resumes_from_its_checkpoint_and_trains_after_new_keyframes(tiny_dataset, tmp_path):
    train, _ = load_transforms(tiny_dataset, holdout_every=0)
    cfg = from_flat(ReconConfig, SESSION_SMALL)
    path = tmp_path / "checkpoint.pt"
    first = ReconSession(cfg, tolerance_s=0.01, init_keyframes=2)
    keeper = SessionCheckpointer(first, path, capacity=cfg.frames.max_keyframes + 1)
    assert keeper.save() is None  # no trainer yet
    feed(first, train[:4], steps=3)
    saved = keeper.save()
    assert saved is not None and saved.step == first.trainer.step_count > 0
    assert keeper.save() is None  # nothing trained since
    # "Crash": a new session in a new process state resumes from the file.
    second = ReconSession(cfg, tolerance_s=0.01, init_keyframes=2)
    outcome = SessionCheckpointer(second, path, capacity=cfg.frames.max_keyframes + 1).resume()
    assert outcome.resumed and outcome.step == saved.step and "resumed from" in outcome.message
    assert second.trainer.step_count == saved.step and second.resumed_from_step == saved.step
    assert second.train(5) == 0 and second.preview() is None  # no keyframes yet
    feed(second, train[4:7], steps=3)
    assert second.num_keyframes >= 2 and second.trainer.step_count > saved.step


def test_refused_checkpoint_is_moved_aside_and_session_starts_fresh(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"PK\x03\x04 not really a zip")
    session = ReconSession(from_flat(ReconConfig, SESSION_SMALL), tolerance_s=0.01)
    outcome = SessionCheckpointer(session, path, capacity=6).resume()
    assert not outcome.resumed and outcome.refused and "unreadable" in outcome.message
    assert session.trainer is None and not path.exists() and (tmp_path / "checkpoint.pt.refused").is_file()
    assert "no checkpoint" in SessionCheckpointer(session, path, capacity=6).resume().message


@pytest.mark.filterwarnings("ignore::UserWarning")  # torch warns about odd pickle opcodes in garbage
def test_bit_flipped_checkpoints_load_cleanly_or_are_refused(trained, tmp_path):
    """Corruption that still unpickles (the zip reader does not check tensor data) must not give a
    NaN model, and no byte pattern may raise anything but CheckpointError."""
    trainer, path = trained
    data = path.read_bytes()
    rng = np.random.default_rng(0)
    outcomes = {"loaded": 0, "refused": 0}
    for i in range(120):
        buf = bytearray(data[: rng.integers(len(data))] if i % 6 == 0 else data)
        for pos in rng.integers(len(buf), size=int(rng.integers(1, 40))):
            buf[pos] = int(rng.integers(256))
        (tmp_path / "c.pt").write_bytes(bytes(buf))
        try:
            loaded, _ = load_trainer(tmp_path / "c.pt", config=trainer.config, capacity=trainer.capacity)
        except CheckpointError:
            outcomes["refused"] += 1
            continue
        outcomes["loaded"] += 1
        assert all(bool(torch.isfinite(p).all()) for p in loaded.model.parameters())
    assert outcomes["refused"] > 0, outcomes


def test_resumed_trainer_of_another_scene_is_dropped_at_the_first_keyframe(tiny_dataset, tmp_path):
    """No aabb configured: a stale checkpoint whose box is far from the camera is not trained on."""
    train, _ = load_transforms(tiny_dataset, holdout_every=0)
    cfg = from_flat(ReconConfig, SESSION_SMALL)
    path = tmp_path / "checkpoint.pt"
    first = ReconSession(cfg, tolerance_s=0.01, init_keyframes=2)
    feed(first, train[:3], steps=2)
    SessionCheckpointer(first, path, capacity=cfg.frames.max_keyframes + 1).save()
    elsewhere = [dataclasses.replace(f, c2w=f.c2w.copy()) for f in train]
    for f in elsewhere:
        f.c2w[:3, 3] += 1000.0  # another survey area
    second = ReconSession(cfg, tolerance_s=0.01, init_keyframes=2)
    assert SessionCheckpointer(second, path, capacity=cfg.frames.max_keyframes + 1).resume().resumed
    feed(second, elsewhere[:4], steps=2)
    assert "another scene" in second.resume_discarded and second.resumed_from_step is None
    assert second.trainer is not None and second.trainer.model_aabb[0, 0] > 900.0  # a fresh box around the cameras
