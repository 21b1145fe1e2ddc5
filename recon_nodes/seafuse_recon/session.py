"""Incremental reconstruction session (no ROS): associates images, intrinsics, poses and LiDAR by
stamp, selects keyframes into a bounded buffer, owns the trainer and answers status queries.

The trainer node converts messages and calls this; a lockstep replay through it is deterministic
because training steps can be tied to keyframes (`steps_per_keyframe`).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from seafuse_common.sensors import LidarBeams
from seafuse_common.stamps import StampedBuffer
from seafuse_recon.config import ReconConfig
from seafuse_recon.data import Frame, measured_points, scene_box
from seafuse_recon.frames import FrameSelector
from seafuse_recon.geometry import lidar_in_camera
from seafuse_recon.trainer import EvalResult, Trainer


@dataclass
class Outcome:
    """What happened to an input image."""

    accepted: bool
    reason: str
    keyframe: bool = False


class ReconSession:
    """Keyframe buffer + trainer; thread-safe through `lock`."""

    def __init__(self, config: ReconConfig, *, tolerance_s: float, init_keyframes: int = 3,
                 t_cam_lidar: np.ndarray | None = None, lidar_beams: LidarBeams | None = None,
                 aabb: np.ndarray | None = None, pending_timeout_s: float = 1.0) -> None:  # fmt: skip
        self.config = config
        self.tolerance_s = tolerance_s
        self.pending_timeout_ns = int(pending_timeout_s * 1e9)
        self.pending_images: list[tuple[int, np.ndarray]] = []
        self.init_keyframes = init_keyframes
        self.t_cam_lidar = t_cam_lidar
        self.lidar_beams = lidar_beams  # with them, swept rays without a return are free space (the sky)
        self.fixed_aabb = aabb
        self.lock = threading.RLock()
        self.poses = StampedBuffer(256)
        self.infos = StampedBuffer(32)
        self.lidar = StampedBuffer(16)
        self.selector = FrameSelector(config.frames)
        self.pending: list[Frame] = []
        # Keyframes selected while the lock was busy (a training step, an export, a preview): added
        # by the next train() call, so an input callback never waits for the trainer.
        self.inbox: deque[tuple[Frame, int | None]] = deque()
        self.heldout: deque[Frame] = deque(maxlen=4)
        self.trainer: Trainer | None = None
        self.slot_of_keyframe: list[int] = []
        self.frames_received = 0
        self.frames_rejected = 0
        self.keyframes_seen = 0
        self.resets = 0
        self.box_regrowths = 0
        """Times the measured scene box was outgrown and the model rebuilt in a larger one."""
        self.last_image_stamp: int | None = None
        self.last_eval: EvalResult | None = None
        # A trainer resumed from a checkpoint has no frames: it waits for init_keyframes new ones
        # before training again, so the first keyframe alone cannot overwrite what it learnt.
        self.training_ready = False
        self.resumed_from_step: int | None = None
        self.resume_discarded = ""

    # -- inputs ------------------------------------------------------------------------------
    def add_pose(self, stamp_ns: int, c2w: np.ndarray) -> None:
        self.poses.add(stamp_ns, np.asarray(c2w, dtype=np.float64))

    def add_camera_info(self, stamp_ns: int, intrinsics: np.ndarray, size: tuple[int, int]) -> None:
        self.infos.add(stamp_ns, (np.asarray(intrinsics, dtype=np.float64), size))

    def add_lidar(self, stamp_ns: int, xyz: np.ndarray) -> None:
        self.lidar.add(stamp_ns, xyz)

    def check_stamp(self, stamp_ns: int) -> bool:
        """False (and everything reset) when image stamps go backwards: a looped replay."""
        if self.last_image_stamp is not None and stamp_ns < self.last_image_stamp:
            self.reset()
            self.last_image_stamp = stamp_ns
            return False
        self.last_image_stamp = stamp_ns
        return True

    def resume(self, trainer: Trainer) -> None:
        """Continue with a trainer restored from a checkpoint (scene box fixed, no frames yet)."""
        with self.lock:
            self.trainer = trainer
            self.slot_of_keyframe.clear()
            self.pending.clear()
            self.training_ready = False
            self.resumed_from_step = trainer.step_count

    def _check_resumed_box(self, frame: Frame) -> None:
        """A resumed trainer whose scene box (derived, not configured) lies far from the camera's
        first new keyframe learnt another scene (a stale checkpoint in output_dir): start fresh."""
        if self.fixed_aabb is not None:
            return  # a configured box was already checked against the checkpoint's
        lo, hi = self.trainer.model_aabb.double().numpy()
        pad, pos = 0.5 * (hi - lo), np.asarray(frame.c2w, dtype=np.float64)[:3, 3]
        if np.all(pos >= lo - pad) and np.all(pos <= hi + pad):
            return
        self.resume_discarded = (
            f"camera at {pos.round(2).tolist()} is far outside the resumed scene box "
            f"{np.concatenate([lo, hi]).round(2).tolist()}: the checkpoint is of another scene; starting fresh"
        )
        self.trainer = None
        self.resumed_from_step = None

    def reset(self) -> None:
        with self.lock:
            self.poses.clear()
            self.infos.clear()
            self.lidar.clear()
            self.selector.reset()
            self.pending.clear()
            self.pending_images = []
            self.inbox.clear()
            self.heldout.clear()
            self.trainer = None
            self.training_ready = False
            self.slot_of_keyframe.clear()
            self.keyframes_seen = 0
            self.last_eval = None
            self.resets += 1

    def add_image(self, stamp_ns: int, rgb: np.ndarray) -> list[tuple[int, Outcome]]:
        """Queue an RGB image [H x W x 3] until its CameraInfo, pose (and LiDAR) arrive; returns the
        images resolved by this call as (stamp, Outcome)."""
        self.frames_received += 1
        resolved = self._expire(stamp_ns)
        self.pending_images.append((stamp_ns, rgb))
        return resolved + self.process_pending()

    def process_pending(self) -> list[tuple[int, Outcome]]:
        """Process every queued image whose inputs are complete (call after each new input)."""
        resolved, keep = [], []
        for stamp, rgb in self.pending_images:
            info = self.infos.nearest(stamp, self.tolerance_s)
            pose = self.poses.nearest(stamp, self.tolerance_s)
            lidar_ok = self.t_cam_lidar is None or self.lidar.nearest(stamp, self.tolerance_s) is not None
            if info is not None and pose is not None and lidar_ok:
                resolved.append((stamp, self._associate(stamp, rgb, info, pose)))
            else:
                keep.append((stamp, rgb))
        self.pending_images = keep
        return resolved

    def _expire(self, newest_ns: int) -> list[tuple[int, Outcome]]:
        """Images older than the newest one by more than pending_timeout: process them without
        LiDAR if intrinsics and pose are there, reject them otherwise."""
        resolved, keep = [], []
        for stamp, rgb in self.pending_images:
            if newest_ns - stamp <= self.pending_timeout_ns and len(keep) < 4:
                keep.append((stamp, rgb))
                continue
            info = self.infos.nearest(stamp, self.tolerance_s)
            pose = self.poses.nearest(stamp, self.tolerance_s)
            if info is None:
                resolved.append((stamp, self._rejected("missing_camera_info")))
            elif pose is None:
                resolved.append((stamp, self._rejected("no_pose")))
            else:
                resolved.append((stamp, self._associate(stamp, rgb, info, pose)))
        self.pending_images = keep
        return resolved

    def _associate(self, stamp_ns: int, rgb: np.ndarray, info, c2w: np.ndarray) -> Outcome:
        k, (w, h) = info
        if rgb.shape[:2] != (h, w):
            return self._rejected("size_mismatch")
        decision = self.selector.decide(rgb, c2w)
        if not decision.accepted:
            return self._rejected(decision.reason)
        if not decision.keyframe:
            return Outcome(True, decision.reason)
        depth, free_range = None, None  # a keyframe's only: the free rays take a KD-tree query per pixel
        xyz = self.lidar.nearest(stamp_ns, self.tolerance_s) if self.t_cam_lidar is not None else None
        if xyz is not None:
            depth, free_range = lidar_in_camera(xyz, self.t_cam_lidar, k, w, h, c2w=c2w, beams=self.lidar_beams)
        frame = Frame(image=rgb, intrinsics=k, c2w=c2w, depth=depth, free_range=free_range, stamp_ns=stamp_ns)
        self._add_keyframe(frame, decision.drop_index)
        return Outcome(True, "keyframe", keyframe=True)

    def _drain_inbox(self) -> None:
        """Give the deferred keyframes to the trainer in arrival order (each drop index refers to
        the keyframe list after the ones before it). Call with the lock held."""
        while self.inbox:
            self._add_to_trainer(*self.inbox.popleft())

    def _rejected(self, reason: str) -> Outcome:
        self.frames_rejected += 1
        return Outcome(False, reason)

    def _add_keyframe(self, frame: Frame, drop_index: int | None) -> None:
        """Selector bookkeeping now (the next decision depends on it), the trainer's part under the
        lock if it is free, else deferred to the next train() call."""
        self.keyframes_seen += 1
        every = self.config.frames.holdout_every
        if every and self.keyframes_seen % every == every // 2:
            self.heldout.append(frame)
            if drop_index is None:
                # The selector counted it as a keyframe; it is held out, so forget its pose there.
                self.selector.poses.pop()
            return
        # Waiting here blocked the node's executor for a whole step or a 5-7 s export, so its
        # best-effort input queues overflowed (bench-suite: 4-6 of 120 images taken). It waits
        # only when the inbox already holds a full keyframe buffer's worth: memory stays bounded.
        if not self.lock.acquire(blocking=len(self.inbox) >= self.config.frames.max_keyframes):
            self.inbox.append((frame, drop_index))
            return
        try:
            self._drain_inbox()
            self._add_to_trainer(frame, drop_index)
        finally:
            self.lock.release()

    def _add_to_trainer(self, frame: Frame, drop_index: int | None) -> None:
        if self.trainer is not None and not self.training_ready and not self.slot_of_keyframe:
            self._check_resumed_box(frame)
        if self.trainer is None:
            # The trainer is built by the next train() call: its first construction takes seconds, and in an
            # input callback the best-effort image queue overflows meanwhile.
            if drop_index is not None and drop_index < len(self.pending):
                self.pending.pop(drop_index)
            self.pending.append(frame)
            return
        if drop_index is not None and drop_index < len(self.slot_of_keyframe):
            self.trainer.remove_frame(self.slot_of_keyframe.pop(drop_index))
        if self._outgrows_box(frame):
            # A hash grid cannot be extended in place: train afresh in a box around every keyframe.
            self.box_regrowths += 1
            self.pending = [self.trainer.frames[s] for s in self.slot_of_keyframe] + [frame]
            self.trainer, self.slot_of_keyframe, self.training_ready = None, [], False
            return
        self.slot_of_keyframe.append(self.trainer.add_frame(frame))
        self.training_ready = self.training_ready or len(self.trainer.frames) >= self.init_keyframes

    def _start_trainer(self, frames: list[Frame]) -> None:
        """A new trainer on `frames`, in the configured box or one measured around them."""
        box = self.fixed_aabb
        if box is None:
            box = scene_box(frames, margin=self.config.frames.box_margin)
        self.trainer = Trainer(self.config, aabb=box, capacity=self.config.frames.max_keyframes + 1)
        self.slot_of_keyframe = [self.trainer.add_frame(f) for f in frames]
        self.training_ready = True

    def _outgrows_box(self, frame: Frame) -> bool:
        """True when the box is measured, training has begun, and too much of what `frame` measures lies outside."""
        if self.fixed_aabb is not None or not self.training_ready:
            return False
        lo, hi = self.trainer.model_aabb.double().numpy()
        pts = measured_points(frame, max_points=4096)
        outside = np.any((pts < lo) | (pts > hi), axis=1).mean()
        return bool(outside > self.config.frames.box_regrow_outside)

    # -- training and queries ----------------------------------------------------------------
    def train(self, steps: int) -> int:
        """Run up to `steps` optimisation steps (0 before init_keyframes keyframes are in, also when resumed);
        builds the trainer (or rebuilds it in a grown box) first when it is due; returns steps done."""
        done = 0
        with self.lock:
            self._drain_inbox()
            if self.trainer is None and len(self.pending) >= self.init_keyframes:
                self._start_trainer(self.pending)
                self.pending = []
            if self.trainer is None or not self.training_ready:
                return 0
            for _ in range(steps):
                self.trainer.step()
                done += 1
        return done

    @property
    def num_keyframes(self) -> int:
        return len(self.pending) if self.trainer is None else len(self.trainer.frames)

    @property
    def buffer_bytes(self) -> int:
        """Bytes of image data held; read without the lock (the status timer must not wait for a
        training step) and without building the pixel store (that is the worker's job, under the
        lock, after a keyframe invalidated it), so it may lag one step."""
        trainer = self.trainer
        if trainer is None or not trainer.store_bytes:
            return int(sum(f.image.nbytes for f in list(self.pending)))
        return trainer.store_bytes

    def snapshot(self) -> Trainer | None:
        """A frozen copy of the trainer (Trainer.snapshot) to export from without holding the lock, or None."""
        with self.lock:
            return None if self.trainer is None else self.trainer.snapshot()

    def preview(self, scale: float = 0.5) -> dict[str, np.ndarray] | None:
        """Render the latest held-out view (or the latest keyframe) at `scale` of its size: rgb,
        depth, acc, and stamp_ns of that view; a held-out render also updates `last_eval` (PSNR/SSIM/depth error at that size)."""
        import cv2
        import torch

        from seafuse_recon.metrics import psnr, ssim

        with self.lock:
            if self.trainer is None or not (self.heldout or self.slot_of_keyframe):
                return None  # a resumed trainer before its first keyframe has no view to render
            held = bool(self.heldout)
            f = self.heldout[-1] if held else self.trainer.frames[self.slot_of_keyframe[-1]]
            model = self.trainer.snapshot()  # rendered outside the lock: training goes on meanwhile
        h, w = f.size
        sw, sh = max(int(w * scale), 8), max(int(h * scale), 8)
        k = np.asarray(f.intrinsics) * np.array([sw / w, sh / h, sw / w, sh / h])
        out = model.render_image(k, f.gt_c2w if f.gt_c2w is not None else f.c2w, sw, sh)
        if held:
            gt = cv2.resize(f.image, (sw, sh), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
            pred, ref = torch.from_numpy(out["rgb"]), torch.from_numpy(gt)
            err = float("nan")
            if f.depth is not None and (f.depth > 0).any():
                d = cv2.resize(f.depth, (sw, sh), interpolation=cv2.INTER_NEAREST)
                err = float(np.abs(out["depth"][d > 0] - d[d > 0]).mean()) if (d > 0).any() else err
            self.last_eval = EvalResult(psnr=psnr(pred, ref), ssim=ssim(pred, ref), depth_error_m=err)
        out["stamp_ns"] = int(f.stamp_ns)  # the rendered view's own stamp, so viewers can pair it with the camera image
        return out
