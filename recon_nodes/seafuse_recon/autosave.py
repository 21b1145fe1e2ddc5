"""Periodic checkpoints of an incremental session and resume after a crash or restart (no ROS).

The trainer node calls `SessionCheckpointer.resume()` once at start and `save()` from a timer:
after a SIGKILL the respawned node continues from the last checkpoint, losing at most one
checkpoint period of optimisation. What a checkpoint does not hold is lost on a crash: the
keyframe buffer, the held-out views and the queued inputs (the resumed trainer waits for
`init_keyframes` new keyframes before it trains again).
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seafuse_recon.checkpoint import CheckpointError, SavedCheckpoint, atomic_save, load_trainer, trainer_state
from seafuse_recon.session import ReconSession


@dataclass
class ResumeOutcome:
    """What `SessionCheckpointer.resume` did."""

    resumed: bool
    message: str
    refused: bool = False
    step: int = 0
    train_seconds: float = 0.0


class SessionCheckpointer:
    """Writes the session's trainer to `path` atomically and restores it from there."""

    def __init__(
        self, session: ReconSession, path: str | os.PathLike, *, capacity: int, aabb: np.ndarray | None = None
    ) -> None:
        self.session = session
        self.path = Path(path)
        self.capacity = capacity
        self.aabb = aabb
        self.last_saved_step: int | None = None
        self.written = 0
        self.last: SavedCheckpoint | None = None

    def resume(self) -> ResumeOutcome:
        """Restore the trainer from `path` if there is a compatible checkpoint; a refused one is
        renamed to `<name>.refused` so that the new run's checkpoints do not overwrite it."""
        self._remove_stale_temporaries()
        if not self.path.exists():
            return ResumeOutcome(False, f"no checkpoint at {self.path}: starting fresh")
        try:
            trainer, notes = load_trainer(self.path, config=self.session.config, capacity=self.capacity, aabb=self.aabb)
        except CheckpointError as exc:
            aside = self.path.with_name(self.path.name + ".refused")
            try:
                os.replace(self.path, aside)
                kept = f"moved to {aside}"
            except OSError as err:
                kept = f"could not move it aside ({err})"
            return ResumeOutcome(False, f"refusing checkpoint {self.path}: {exc}; {kept}; starting fresh", refused=True)
        self.session.resume(trainer)
        self.last_saved_step = trainer.step_count
        extra = "".join(f"; {n}" for n in notes)
        message = (
            f"resumed from {self.path}: step {trainer.step_count}, {trainer.train_seconds:.1f} s of training, "
            f"scene box {np.asarray(trainer.model_aabb).reshape(-1).round(2).tolist()}; keyframes are not in "
            f"checkpoints: training continues after {self.session.init_keyframes} new keyframes{extra}"
        )
        return ResumeOutcome(True, message, step=trainer.step_count, train_seconds=trainer.train_seconds)

    def _remove_stale_temporaries(self) -> None:
        """Temporary files of writes a crash interrupted (see checkpoint.atomic_save)."""
        for tmp in self.path.parent.glob(f".{self.path.name}.*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()

    def save(self, *, force: bool = False) -> SavedCheckpoint | None:
        """Write a checkpoint (None without a trainer, or when nothing was trained since the last
        one unless `force`). The state is copied under the session lock, written outside it, so
        the worker thread keeps training during the disk write."""
        with self.session.lock:
            trainer = self.session.trainer
            if trainer is None or (not force and trainer.step_count == self.last_saved_step):
                return None
            t0 = time.perf_counter()
            state = trainer_state(trainer)
        size = atomic_save(state, self.path)
        self.last = SavedCheckpoint(self.path, size, time.perf_counter() - t0, state["step"])
        self.last_saved_step = state["step"]
        self.written += 1
        return self.last
