"""Self-supervised training of the matcher network on SRIF training pairs (1-30) with random
homographies and cross-modal appearance augmentation (exact GT for every crop pair).

    python -m seafuse_fusion.matcher.train --threads 1 --out fusion_nodes/seafuse_fusion/matcher/checkpoints/matcher.pt

Losses: dual-softmax NLL of the matcher's assignment at GT matches, the same on the raw local
descriptors (auxiliary), cross-modal InfoNCE on the semantic descriptors, and a BCE reliability
target for the keypoint score (1 where the assignment's argmax is the GT match).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_common.config import require
from seafuse_common.paths import real_data_dir

from .data import PairSample, load_pair, make_training_pair
from .model import LocalFeatureNet, MatcherNet, ModelConfig, dual_softmax, keypoint_set

SRIF_ROOT = real_data_dir() / "srif"


@dataclass
class TrainConfig:
    """Training run (written next to the checkpoint)."""

    model: ModelConfig = field(default_factory=ModelConfig)
    steps: int = 3600
    """Optimiser steps (the shipped matcher.pt's, chosen on the validation pairs 31-40)."""
    batch: int = 4
    """Crop pairs per step."""
    crop: int = 160
    """Crop side, pixels."""
    lr: float = 2e-3
    """AdamW learning rate, cosine-decayed to 0.05 of it, > 0."""
    seed: int = 0
    """Seed of numpy and torch."""
    max_rot_deg: float = 45.0
    """Max relative in-plane rotation of a crop pair (larger ones are handled by test-time rotations)."""
    max_shift: float = 0.15
    """Largest relative shift of a crop pair per axis, fraction of the crop side, [0, 1)."""
    threads: int = 2
    """torch threads."""
    pairs: tuple[int, ...] = tuple(range(1, 31))
    """SRIF pair indices used for training, within 1-30 (31-40 validate, 41-60 test)."""
    folders: tuple[str, ...] = ("Optical-Depth", "Optical-Infrared")
    """SRIF sub-folders used."""
    sim_pairs: int = 24
    """Simulated tidal_flat pairs added to the training set (scene seeds 1000+, disjoint from the bench's)."""
    init: str = ""
    """Checkpoint to start from (fine-tuning / continuing a run); empty = random init."""
    save_every: int = 100
    """Write the checkpoint every this many steps (and at the end)."""

    def validate(self) -> None:
        require(self.steps >= 1, "steps must be >= 1")
        require(self.batch >= 1, "batch must be >= 1")
        require(self.crop >= 64 and self.crop % 16 == 0, "crop must be >= 64 and a multiple of 16")
        require(0 <= self.max_shift < 0.5, "max_shift must be in [0, 0.5)")
        self.model.validate()
        require(not set(self.pairs) & set(range(31, 61)), "pairs 31-40 validate and 41-60 test: do not train on them")


def gt_matches(xy0: torch.Tensor, xy1: torch.Tensor, H: torch.Tensor, size: int) -> torch.Tensor:
    """Mutual GT correspondences between stride-8 cell keypoints: xy [B x N x 2] px, H [B x 3 x 3]
    -> index into image-1 keypoints per image-0 keypoint [B x N] (-1 = none)."""
    s = LocalFeatureNet.stride
    cells = size // s

    def cell_of(xy, Hm):
        hom = torch.cat([xy, torch.ones_like(xy[..., :1])], -1) @ Hm.transpose(1, 2)
        p = hom[..., :2] / hom[..., 2:].clamp(min=1e-6)
        ij = torch.floor(p / s).long()
        inside = (hom[..., 2] > 0) & (ij >= 0).all(-1) & (ij < cells).all(-1)
        return torch.where(inside, ij[..., 1] * cells + ij[..., 0], torch.full_like(ij[..., 0], -1))

    fwd = cell_of(xy0, H)  # [B x N]
    bwd = cell_of(xy1, torch.linalg.inv(H))  # [B x M]
    back = torch.gather(bwd, 1, fwd.clamp(min=0))
    own = torch.arange(xy0.shape[1])[None].expand_as(fwd)
    return torch.where((fwd >= 0) & (back == own), fwd, torch.full_like(fwd, -1))


def batch_tensors(pairs, dtype=torch.float32) -> dict[str, torch.Tensor]:
    stack = lambda name: torch.from_numpy(np.stack([getattr(p, name) for p in pairs]))  # noqa: E731
    return {
        "image0": stack("image0")[:, None].to(dtype),
        "image1": stack("image1")[:, None].to(dtype),
        "valid0": stack("valid0")[:, None].to(dtype),
        "valid1": stack("valid1")[:, None].to(dtype),
        "H": stack("H").to(dtype),
    }


def valid_at(valid: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
    """Validity map [B x 1 x S x S] at integer keypoint pixels [B x N x 2] -> bool [B x N]."""
    _b, _, h, w = valid.shape
    idx = xy[..., 1].round().long().clamp(0, h - 1) * w + xy[..., 0].round().long().clamp(0, w - 1)
    return torch.gather(valid.flatten(1), 1, idx) > 0.5


def compute_losses(net: MatcherNet, batch: dict[str, torch.Tensor], size: int) -> dict[str, torch.Tensor]:
    """All training losses for one batch of crop pairs; 'total' is their weighted sum."""
    f0, f1 = net.features(batch["image0"]), net.features(batch["image1"])
    k0, k1 = keypoint_set(f0, (size, size)), keypoint_set(f1, (size, size))
    k0["mask"], k1["mask"] = valid_at(batch["valid0"], k0["xy_px"]), valid_at(batch["valid1"], k1["xy_px"])
    gt = gt_matches(k0["xy_px"], k1["xy_px"], batch["H"], size)
    gt_valid = (gt >= 0) & k0["mask"] & torch.gather(k1["mask"], 1, gt.clamp(min=0))
    gt_idx = gt.clamp(min=0)[..., None]
    npos = gt_valid.sum().clamp(min=1)

    def nll(log_p):
        return -(torch.gather(log_p, 2, gt_idx)[..., 0] * gt_valid).sum() / npos

    log_p = net.matcher(k0, k1)
    raw = dual_softmax(torch.einsum("bnd,bmd->bnm", k0["desc"], k1["desc"]), 0.1, k0["mask"], k1["mask"])
    sem_logits = torch.einsum("bnc,bmc->bnm", k0["sem"], k1["sem"]) / 0.07
    sem_logits = sem_logits.masked_fill(~k1["mask"][:, None, :], -1e4)
    sem = F.cross_entropy(sem_logits.transpose(1, 2), gt.clamp(min=0), reduction="none")
    sem = (sem * gt_valid).sum() / npos
    with torch.no_grad():
        correct = (log_p.argmax(-1) == gt) & gt_valid
    score_logit = k0["score"]
    rel = F.binary_cross_entropy_with_logits(score_logit, correct.float(), reduction="none")
    rel = (rel * k0["mask"]).sum() / k0["mask"].sum().clamp(min=1)
    losses = {"match": nll(log_p), "desc": nll(raw), "sem": sem, "score": rel}
    losses["total"] = losses["match"] + 0.5 * losses["desc"] + 0.5 * losses["sem"] + 0.2 * losses["score"]
    losses["precision"] = correct.sum() / npos
    return losses


def adamw_cosine(net: torch.nn.Module, *, lr: float, steps: int):
    """AdamW (weight decay 1e-4) and its schedule: cosine decay of the learning rate to 5 % over `steps`."""
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * min(s / steps, 1.0)))
    )
    return opt, sched


def load_training_samples(cfg: TrainConfig, root: Path = SRIF_ROOT) -> list[PairSample]:
    samples = [load_pair(root / folder, i) for folder in cfg.folders for i in cfg.pairs]
    if cfg.sim_pairs:
        from .sim_pairs import tidal_flat_pairs

        samples += tidal_flat_pairs(cfg.sim_pairs, seed=1000)
    return samples


def train(cfg: TrainConfig, *, samples: list[PairSample], out: Path | None = None, log_every: int = 50) -> dict:
    """Train from scratch; saves {model, config, train} to `out` (torch.save of plain dicts)."""
    cfg.validate()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    net = MatcherNet(cfg.model)
    if cfg.init:
        net.load_state_dict(torch.load(cfg.init, map_location="cpu", weights_only=True)["model"])
    opt, sched = adamw_cosine(net, lr=cfg.lr, steps=cfg.steps)
    history, start = [], time.monotonic()
    history.append({"samples": len(samples)})
    for step in range(cfg.steps):
        pairs = [
            make_training_pair(
                rng,
                samples[rng.integers(len(samples))],
                size=cfg.crop,
                max_rot_deg=cfg.max_rot_deg,
                max_shift=cfg.max_shift,
            )
            for _ in range(cfg.batch)
        ]
        batch = batch_tensors(pairs)
        losses = compute_losses(net.train(), batch, cfg.crop)
        opt.zero_grad()
        losses["total"].backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        sched.step()
        if step % log_every == 0 or step == cfg.steps - 1:
            row = {k: round(float(v.detach()), 4) for k, v in losses.items()} | {
                "step": step,
                "s": round(time.monotonic() - start, 1),
            }
            history.append(row)
            print(json.dumps(row), flush=True)
        if out is not None and (step + 1) % cfg.save_every == 0:
            save_checkpoint(net, cfg, out, history)  # partial runs stay usable
    if out is not None:
        save_checkpoint(net, cfg, out, history)
    return {"net": net, "history": history}


def save_checkpoint(net: MatcherNet, cfg: TrainConfig, out: Path, history: list[dict]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    train_cfg = dataclasses.asdict(cfg)
    train_cfg.pop("model")
    torch.save({"model": net.state_dict(), "config": dataclasses.asdict(cfg.model), "train": train_cfg}, out)
    out.with_suffix(".history.json").write_text(json.dumps(history, indent=1))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=TrainConfig.steps)
    p.add_argument("--batch", type=int, default=TrainConfig.batch)
    p.add_argument("--crop", type=int, default=TrainConfig.crop)
    p.add_argument("--lr", type=float, default=TrainConfig.lr)
    p.add_argument("--seed", type=int, default=TrainConfig.seed)
    p.add_argument("--threads", type=int, default=TrainConfig.threads)
    p.add_argument("--init", default="", help="start from this checkpoint")
    p.add_argument("--max-rot-deg", type=float, default=TrainConfig.max_rot_deg)
    p.add_argument("--max-shift", type=float, default=TrainConfig.max_shift)
    p.add_argument("--sim-pairs", type=int, default=TrainConfig.sim_pairs)
    p.add_argument("--positions", default=ModelConfig.positions, choices=["absolute", "rotary"])
    p.add_argument("--srif-root", type=Path, default=SRIF_ROOT)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    cfg = TrainConfig(
        model=ModelConfig(positions=args.positions),
        steps=args.steps,
        batch=args.batch,
        crop=args.crop,
        lr=args.lr,
        seed=args.seed,
        threads=args.threads,
        sim_pairs=args.sim_pairs,
        init=args.init,
        max_rot_deg=args.max_rot_deg,
        max_shift=args.max_shift,
    )
    train(cfg, samples=load_training_samples(cfg, args.srif_root), out=args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
