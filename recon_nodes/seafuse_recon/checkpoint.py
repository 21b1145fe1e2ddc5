"""Trainer checkpoints: crash-safe writes and validated weights-only loads.

A checkpoint is a `torch.save`d dict of tensors and plain data (no pickled objects): the model's
state_dict, the optimiser state, the per-slot pose corrections, the occupancy grid, the random
generator state, the step count and training time, the scene box and the config as a flat dict.
Keyframes are *not* in it (tens of MB of pixels at 200 keyframes): a resumed trainer starts with
an empty buffer and keeps the learnt field.

Writes are atomic: the file is written under a temporary name in the same directory, fsynced and
renamed over the old one (`os.replace`), so a SIGKILL or power cut mid-write leaves either the
previous checkpoint or the new one, never a torn file. Loads go through `torch.load(...,
weights_only=True)` and every failure (truncated file, foreign file, incompatible architecture)
is a `CheckpointError` naming the reason.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import struct
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from seafuse_common.config import ConfigError, flatten, from_flat
from seafuse_recon.config import ReconConfig
from seafuse_recon.models import HashModel
from seafuse_recon.trainer import Trainer

FORMAT = "seafuse_recon.trainer"
VERSION = 2
REQUIRED_KEYS = ("model", "pose_xi", "config", "kind", "capacity", "aabb", "step")
# Config entries that shape the model's tensors: a checkpoint with other values cannot be loaded
# into the configured trainer. Everything else (learning rate, loss weights, batch size, frame
# selection) may change between runs; the running node's values win.
ARCHITECTURE_PREFIXES = ("field.", "sampler.occupancy_resolution")


# What torch.load raises on truncated, bit-flipped or foreign bytes (measured by fuzzing: the
# weights-only unpickler fails with IndexError / KeyError / UnicodeDecodeError on garbage, too).
UNREADABLE = (RuntimeError, EOFError, OSError, ValueError, IndexError, KeyError, TypeError, AttributeError,
              OverflowError, struct.error, pickle.UnpicklingError, zipfile.BadZipFile)  # fmt: skip


class CheckpointError(ValueError):
    """A checkpoint that cannot be read or does not fit the configured trainer."""


@dataclass
class SavedCheckpoint:
    """Where a checkpoint went and what writing it cost."""

    path: Path
    bytes: int
    seconds: float
    step: int


def trainer_state(trainer: Trainer, *, optimizer: bool = True) -> dict:
    """Everything needed to continue training (except the frames), as tensors and plain data.
    Tensors are copies, so the dict can be serialised while the trainer keeps stepping."""
    state = {
        "format": FORMAT,
        "version": VERSION,
        "model": _copy(trainer.model.state_dict()),
        "pose_xi": trainer.pose_xi.detach().clone(),
        "config": flatten(trainer.config),
        "kind": trainer.kind,
        "capacity": int(trainer.capacity),
        "aabb": trainer.model_aabb.tolist(),
        "step": int(trainer.step_count),
        "train_seconds": float(trainer.train_seconds),
        "rays_trained": int(trainer.rays_trained),
        "generator": trainer.generator.get_state(),
        "saved_unix_s": time.time(),
    }
    if isinstance(trainer.model, HashModel):
        occ = trainer.model.occupancy
        state["occupancy"] = {
            "values": occ.values.clone(),
            "mask": occ.mask.clone(),
            "active": bool(occ.active),
            "updates": int(occ.updates),
        }
    if optimizer:
        state["optimizer"] = _copy(trainer.optimizer.state_dict())
    return state


def _copy(obj):
    """Deep copy of the tensors in a (nested) state dict; other values are immutable here."""
    if isinstance(obj, torch.Tensor):
        return obj.detach().clone()
    if isinstance(obj, dict):
        return {k: _copy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_copy(v) for v in obj]
    return obj


def atomic_save(state: dict, path: str | os.PathLike) -> int:
    """torch.save `state` to `path` via a temporary file + fsync + os.replace; returns the size."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp's 0600 would make the checkpoint unreadable to other users
        with os.fdopen(fd, "wb") as fh:
            torch.save(state, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    # The rename itself is durable only once the directory entry is on disk.
    with contextlib.suppress(OSError):
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return path.stat().st_size


def save_checkpoint(trainer: Trainer, path: str | os.PathLike, *, optimizer: bool = True) -> SavedCheckpoint:
    """Atomically write the trainer's checkpoint (see `trainer_state`)."""
    t0 = time.perf_counter()
    state = trainer_state(trainer, optimizer=optimizer)
    size = atomic_save(state, path)
    return SavedCheckpoint(Path(path), size, time.perf_counter() - t0, state["step"])


def read_checkpoint(path: str | os.PathLike) -> dict:
    """Load a checkpoint with weights_only=True and check its structure (CheckpointError if not)."""
    path = Path(path)
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such checkpoint") from None
    except UNREADABLE as exc:
        raise CheckpointError(f"{path}: unreadable ({type(exc).__name__}: {_reason(exc)})") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: not a trainer checkpoint (a {type(state).__name__})")
    if state.get("format", FORMAT) != FORMAT:
        raise CheckpointError(f"{path}: format {state.get('format')!r}, expected {FORMAT!r}")
    if int(state.get("version", 1)) > VERSION:
        raise CheckpointError(f"{path}: version {state.get('version')} is newer than this code ({VERSION})")
    missing = [k for k in REQUIRED_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"{path}: not a trainer checkpoint (missing {', '.join(missing)})")
    return state


def _reason(exc: Exception) -> str:
    """The gist of a torch.load error (its weights-only message also suggests weights_only=False,
    which is exactly what must not be done with a file of unknown origin)."""
    text = str(exc)
    if "WeightsUnpickler error:" in text:
        text = "refused by the weights-only unpickler: " + text.split("WeightsUnpickler error:", 1)[1]
        text = text.split("Check the documentation", 1)[0]
    text = " ".join(text.split())
    return text if len(text) <= 200 else text[:197] + "..."


def restore_trainer(
    state: dict,
    *,
    config: ReconConfig | None = None,
    capacity: int | None = None,
    aabb: np.ndarray | None = None,
) -> tuple[Trainer, list[str]]:
    """Rebuild a trainer (without frames) from `read_checkpoint`'s dict.

    config / capacity / aabb: what the caller runs with; the checkpoint must match them in the
    architecture (ARCHITECTURE_PREFIXES), the frame capacity and the scene box, else
    CheckpointError. config=None uses the checkpoint's own. Returns the trainer and notes on what
    could not be restored (e.g. an optimiser state of another parameter layout: fresh optimiser).
    """
    try:
        saved = from_flat(ReconConfig, dict(state["config"]))
        capacity_saved, kind = int(state["capacity"]), str(state["kind"])
    except (ConfigError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"config in the checkpoint is not valid here: {exc}") from None
    _check_tensors(state)
    config = config or saved
    _check_compatible(state, flatten(saved), flatten(config), capacity, aabb)
    box = np.asarray(state["aabb"], dtype=np.float64).reshape(2, 3)
    trainer = Trainer(config, aabb=box, capacity=capacity_saved, model=kind)
    try:
        trainer.model.load_state_dict(state["model"])
        with torch.no_grad():
            trainer.pose_xi.copy_(state["pose_xi"])
    except (RuntimeError, KeyError, TypeError) as exc:
        raise CheckpointError(f"model weights do not fit the configured model: {exc}") from None
    try:
        trainer.step_count = int(state["step"])
        trainer.train_seconds = float(state.get("train_seconds", 0.0))
        trainer.rays_trained = int(state.get("rays_trained", 0))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"counters in the checkpoint are not numbers: {exc}") from None
    notes = _restore_extras(trainer, state)
    return trainer, notes


def _check_tensors(state: dict) -> None:
    """Weights must be finite tensors: a bit-flipped file can still unpickle (the zip reader does
    not check the tensor data) and would otherwise give a NaN field."""
    model = state["model"]
    if not isinstance(model, dict) or not isinstance(state["pose_xi"], torch.Tensor):
        raise CheckpointError("model weights are not a state dict of tensors")
    for name, value in [*model.items(), ("pose_xi", state["pose_xi"])]:
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(f"model entry {name!r} is not a tensor")
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise CheckpointError(f"model entry {name!r} holds NaN/Inf values (corrupt file?)")


def _check_compatible(state: dict, saved: dict, wanted: dict, capacity: int | None, aabb) -> None:
    arch = [k for k in wanted if k.startswith(ARCHITECTURE_PREFIXES) and saved.get(k) != wanted[k]]
    if arch:
        diffs = ", ".join(f"{k}: {saved.get(k)!r} in the checkpoint, {wanted[k]!r} configured" for k in arch)
        raise CheckpointError(f"architecture differs ({diffs})")
    if state["kind"] not in ("hash", "vanilla"):
        raise CheckpointError(f"unknown model kind {state['kind']!r}")
    if capacity is not None and int(state["capacity"]) != int(capacity):
        raise CheckpointError(f"frame capacity {state['capacity']} in the checkpoint, {capacity} configured")
    try:
        box = np.asarray(state["aabb"], dtype=np.float64)
    except (TypeError, ValueError):
        box = np.full(1, np.nan)
    if box.shape not in ((2, 3), (6,)) or not np.isfinite(box).all():
        raise CheckpointError(f"scene box {state['aabb']!r} is not a finite 2 x 3 box")
    if aabb is not None and not np.allclose(box.reshape(2, 3), np.asarray(aabb).reshape(2, 3), atol=1e-4):
        given = np.asarray(aabb).reshape(-1).round(3).tolist()
        raise CheckpointError(f"scene box {box.reshape(-1).round(3).tolist()} differs from the configured aabb {given}")


def _restore_extras(trainer: Trainer, state: dict) -> list[str]:
    """Optimiser, generator and occupancy grid: best effort (their absence is not fatal)."""
    notes = []
    if "optimizer" in state:
        configured_lr = [g["lr"] for g in trainer.optimizer.param_groups]
        try:
            trainer.optimizer.load_state_dict(state["optimizer"])
            for group, lr in zip(trainer.optimizer.param_groups, configured_lr, strict=True):
                group["lr"] = lr  # the moments are restored; the learning rate is the configured one
        except (ValueError, KeyError, RuntimeError, TypeError, IndexError) as exc:  # raised before any change
            notes.append(f"optimiser state not restored ({exc}); fresh Adam moments")
    else:
        notes.append("no optimiser state in the checkpoint; fresh Adam moments")
    if "generator" in state:
        try:
            trainer.generator.set_state(state["generator"])
        except (RuntimeError, TypeError) as exc:
            notes.append(f"random generator state not restored ({exc})")
    if isinstance(trainer.model, HashModel):
        occ, saved = trainer.model.occupancy, state.get("occupancy")
        try:
            values, mask = saved["values"].float(), saved["mask"].bool()
            if values.shape != occ.values.shape or mask.shape != occ.mask.shape:
                raise ValueError(f"occupancy grid {tuple(values.shape)}, expected {tuple(occ.values.shape)}")
            occ.values, occ.mask = values.clone(), mask.clone()
            occ.active, occ.updates = bool(saved["active"]), int(saved["updates"])
        except (TypeError, KeyError, AttributeError, ValueError) as exc:
            notes.append(f"occupancy grid rebuilt from the field ({type(exc).__name__}: {exc})")
            trainer.model.update_occupancy()
    return notes


def load_trainer(path: str | os.PathLike, **kwargs) -> tuple[Trainer, list[str]]:
    """read_checkpoint + restore_trainer."""
    return restore_trainer(read_checkpoint(path), **kwargs)
