"""Incremental session: association by stamp, queued images, keyframe cap, reset, determinism."""

import dataclasses

import numpy as np
import pytest

from seafuse_common.config import from_flat
from seafuse_recon.config import ReconConfig
from seafuse_recon.data import load_transforms
from seafuse_recon.nodes.trainer_node import safe_output_path
from seafuse_recon.session import ReconSession

SMALL = {"batch_rays": 64, "sampler.num_samples": 12, "field.num_levels": 4, "field.log2_hashmap_size": 12,
         "sampler.occupancy_resolution": 16, "frames.min_translation_m": 0.1, "frames.holdout_every": 4,
         "frames.max_keyframes": 5, "frames.max_noise": 40.0, "threads": 1}  # fmt: skip


def feed(session, frames, steps=2, *, train=True, first=0):
    outcomes = []
    for i, f in enumerate(frames, start=first):
        stamp = (i + 1) * 500_000_000
        h, w = f.size
        # The image first: it waits for its CameraInfo and pose.
        outcomes += session.add_image(stamp, f.image)
        session.add_camera_info(stamp, f.intrinsics, (w, h))
        session.add_pose(stamp, f.c2w)
        for _, o in session.process_pending():
            outcomes.append((stamp, o))
            if o.keyframe and train:
                session.train(steps)
    return outcomes


@pytest.fixture(scope="module")
def frames(tiny_dataset):
    train, _ = load_transforms(tiny_dataset, holdout_every=0)
    return train


def test_queued_images_become_keyframes_and_buffer_is_bounded(frames):
    session = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, init_keyframes=2)
    outcomes = feed(session, frames)
    assert all(o.accepted for _, o in outcomes)
    assert sum(o.keyframe for _, o in outcomes) == len(frames)
    assert session.trainer is not None and session.trainer.step_count > 0
    assert session.num_keyframes <= 5 and len(session.heldout) >= 1
    assert session.buffer_bytes > 0
    out = session.preview(scale=0.5)
    assert out["rgb"].shape == (9, 12, 3) and np.isfinite(session.last_eval.psnr)


def test_missing_pose_is_rejected_and_backwards_stamp_resets(frames):
    session = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, pending_timeout_s=0.5)
    f = frames[0]
    h, w = f.size
    session.add_camera_info(1_000_000_000, f.intrinsics, (w, h))
    assert session.add_image(1_000_000_000, f.image) == []
    resolved = session.add_image(3_000_000_000, f.image)
    assert [o.reason for _, o in resolved] == ["no_pose"] and session.frames_rejected == 1
    assert session.check_stamp(3_000_000_000)
    assert not session.check_stamp(1_000_000_000) and session.resets == 1 and not session.pending_images


def test_lockstep_feeding_is_deterministic(frames):
    renders = []
    for _ in range(2):
        session = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, init_keyframes=2)
        feed(session, frames[:5], steps=3)
        renders.append(session.preview(scale=1.0)["rgb"])
    assert np.array_equal(renders[0], renders[1])


def test_output_paths_cannot_escape(tmp_path):
    assert safe_output_path(str(tmp_path), "mesh.ply") == (tmp_path / "mesh.ply").resolve()
    with pytest.raises(ValueError, match="not allowed|outside"):
        safe_output_path(str(tmp_path), "../outside.ply")


def test_keyframes_arriving_while_the_trainer_holds_the_lock_never_block_and_are_added_in_order(frames):
    """The node's input callbacks run add_image while the worker trains (or an export renders)
    under the session lock: they must not wait for it, and the deferred keyframes must end up
    exactly as if added at once (same trainer state as a session that never had to defer)."""
    import threading
    import time

    roomy = {**SMALL, "frames.max_keyframes": 8}  # the inbox holds up to max_keyframes, then add_image waits
    deferred = ReconSession(from_flat(ReconConfig, roomy), tolerance_s=0.01, init_keyframes=2)
    direct = ReconSession(from_flat(ReconConfig, roomy), tolerance_s=0.01, init_keyframes=2)
    held, release = threading.Event(), threading.Event()

    def hold_lock():
        with deferred.lock:
            held.set()
            release.wait(30.0)

    holder = threading.Thread(target=hold_lock)
    holder.start()
    held.wait(5.0)
    started = time.monotonic()
    assert len(frames) <= deferred.config.frames.max_keyframes
    outcomes = feed(deferred, frames, train=False)  # as the node's callbacks in worker mode
    took = time.monotonic() - started
    release.set()
    holder.join()
    assert took < 5.0, took  # did not wait for the 30 s the lock was held
    assert sum(o.keyframe for _, o in outcomes) == len(frames)
    assert deferred.trainer is None and len(deferred.inbox) == len(frames) - len(deferred.heldout) > 0
    deferred.train(0)  # the next train() call takes them in
    feed(direct, frames, train=False)
    assert direct.trainer is None and direct.num_keyframes == len(frames) - len(direct.heldout)
    direct.train(0)  # the trainer itself is built by train(), not in an input callback
    assert not deferred.inbox and deferred.trainer is not None
    assert deferred.num_keyframes == direct.num_keyframes and len(deferred.heldout) == len(direct.heldout)
    assert deferred.slot_of_keyframe == direct.slot_of_keyframe and deferred.trainer.frames == direct.trainer.frames
    assert [f.stamp_ns for f in deferred.heldout] == [f.stamp_ns for f in direct.heldout]


def test_a_keyframe_outside_the_measured_box_rebuilds_the_model_around_every_keyframe(frames):
    session = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, init_keyframes=2)
    feed(session, frames[:4], steps=1)
    kept = session.num_keyframes
    lo, hi = session.trainer.model_aabb.double().numpy()
    assert session.box_regrowths == 0
    far = dataclasses.replace(frames[4], c2w=frames[4].c2w.copy())
    far.c2w[:3, 3] += 3.0 * (hi - lo)  # the platform moved three box sizes away
    feed(session, [far], steps=1, first=4)
    lo2, hi2 = session.trainer.model_aabb.double().numpy()
    assert session.box_regrowths == 1 and session.num_keyframes == kept + 1
    assert np.all(lo2 <= lo) and np.all(far.c2w[:3, 3] < hi2) and session.trainer.step_count == 1
    fixed = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, init_keyframes=2,
                         aabb=np.stack([lo, hi]))  # fmt: skip
    feed(fixed, [*frames[:4], far], steps=1)
    assert fixed.box_regrowths == 0 and np.allclose(fixed.trainer.model_aabb.double().numpy(), [lo, hi], atol=1e-5)


def test_a_snapshot_renders_as_the_trainer_and_is_untouched_by_later_steps(frames):
    session = ReconSession(from_flat(ReconConfig, SMALL), tolerance_s=0.01, init_keyframes=2)
    feed(session, frames[:4], steps=2)
    trainer, f = session.trainer, frames[0]
    h, w = f.size
    snap = session.snapshot()
    before = snap.render_image(f.intrinsics, f.c2w, w, h)["rgb"]
    assert np.array_equal(before, trainer.render_image(f.intrinsics, f.c2w, w, h)["rgb"])
    session.train(3)
    assert np.array_equal(before, snap.render_image(f.intrinsics, f.c2w, w, h)["rgb"])
    assert not np.array_equal(before, trainer.render_image(f.intrinsics, f.c2w, w, h)["rgb"])
