"""A narrower local-descriptor network for the dense search, distilled from the shipped matcher's.

Why: the dense search (dense_search.py) runs the local head on image 1 turned by all 36 angles of the
node's grid, the largest single cost of a match (5.7 GMAC for a 256 px pair, near this 2-core box's
peak); a width-16 copy of `LocalFeatureNet` does a quarter of the multiply-adds. It is trained to
reproduce the teacher's unit descriptors on what the search feeds it (grey images at the processing
size, turned by any angle on their own canvas, both modalities), so the search ranks its peaks as
before while the verifier, the polish and the guided matches keep the teacher.

    python -m seafuse_fusion.matcher.distill --threads 1 --out fusion_nodes/seafuse_fusion/matcher/checkpoints/search16.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_common.config import require

from .canvas import rotate_canvas
from .data import appearance, normalize, resize_to_side, to_gray
from .model import LocalFeatureNet, fuse_batchnorm
from .train import SRIF_ROOT, TrainConfig, adamw_cosine, load_training_samples
from .weights import DEFAULT_CHECKPOINT, load_net


@dataclass
class DistillConfig:
    """Distillation of the dense search's local-descriptor network (written into the checkpoint)."""

    width: int = 16
    """Base channel width of the student (`LocalFeatureNet`; the teacher's is 32)."""
    dim: int = 64
    """Descriptor dimension (the teacher's, so both describe the same space)."""
    steps: int = 8000
    """Optimiser steps."""
    batch: int = 8
    """Canvases per step."""
    crop: int = 160
    """Side of the crop taken from each turned canvas, pixels (a multiple of the stride, 8)."""
    side: int = 256
    """Longer side of the images before they are turned (the pipeline's `max_side`)."""
    lr: float = 3e-3
    """AdamW learning rate, cosine-decayed to 0.05 of it, > 0."""
    seed: int = 0
    """Seed of numpy and torch."""
    threads: int = 2
    """torch threads."""
    sim_pairs: int = 64
    """Simulated tidal_flat pairs (scene seeds 1000+) added to the SRIF training pairs 1-30."""
    teacher: str = ""
    """Checkpoint of the teacher (empty = the shipped matcher/checkpoints/matcher.pt)."""
    save_every: int = 500
    """Write the checkpoint every this many steps (and at the end)."""

    def validate(self) -> None:
        require(self.width >= 4, "width must be >= 4")
        require(self.dim >= 1, "dim must be >= 1")
        require(self.steps >= 1 and self.batch >= 1, "steps and batch must be >= 1")
        stride = LocalFeatureNet.stride
        require(self.crop >= 4 * stride and self.crop % stride == 0, "crop must be a multiple of 8, >= 32")
        require(self.side >= self.crop, "side must be >= crop")


def load_teacher(path: str | Path) -> LocalFeatureNet:
    """The local head of a matcher checkpoint (weights_only load), eval mode, batch norms folded."""
    return fuse_batchnorm(load_net(path).local.eval())


def prepared_images(samples, side: int) -> list[np.ndarray]:
    """Both images of every sample resized as the pipeline does: grey in [0, 1], longer side `side`."""
    return [resize_to_side(to_gray(image), side) for sample in samples for image in (sample.image0, sample.image1)]


def random_canvas(rng: np.random.Generator, gray: np.ndarray, crop: int) -> tuple[np.ndarray, np.ndarray]:
    """A [crop x crop] piece of the image turned by a random angle on its own canvas (as the search turns
    image 1), after an appearance change -> (image, content mask), float32. Standardised before the turn,
    as the pipeline does, so the cut corners hold 0."""
    gray = normalize(appearance(rng, gray, strong=rng.random() < 0.5))
    if min(gray.shape) < crop:  # a thin image: pad it so any crop fits
        gray = np.pad(gray, [(0, max(0, crop - gray.shape[0])), (0, max(0, crop - gray.shape[1]))])
    deg = float(rng.uniform(0, 360))
    image, _ = rotate_canvas(gray, deg, keep_size=True)
    mask, _ = rotate_canvas(np.ones_like(gray), deg, keep_size=True)
    y = int(rng.integers(0, image.shape[0] - crop + 1))
    x = int(rng.integers(0, image.shape[1] - crop + 1))
    piece, inside = image[y : y + crop, x : x + crop], mask[y : y + crop, x : x + crop] > 0.99
    return piece.astype(np.float32), inside.astype(np.float32)


def distill_loss(student: LocalFeatureNet, teacher: LocalFeatureNet, images, masks) -> torch.Tensor:
    """Mean (1 - cosine) of the unit descriptors over the cells wholly inside the content: images and
    masks [B x 1 x S x S] -> scalar."""
    with torch.no_grad():
        target = F.normalize(teacher.describe(images), dim=1)
    predicted = F.normalize(student.describe(images), dim=1)
    cells = (F.avg_pool2d(masks, LocalFeatureNet.stride) > 0.99).float()[:, 0]
    return ((1 - (predicted * target).sum(1)) * cells).sum() / cells.sum().clamp(min=1)


def distill(cfg: DistillConfig, *, images: list[np.ndarray], out: Path | None = None, log_every: int = 100) -> dict:
    """Train a student from scratch against the teacher; saves {model, config, train} to `out`."""
    cfg.validate()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    teacher = load_teacher(cfg.teacher or DEFAULT_CHECKPOINT)
    student = LocalFeatureNet(cfg.dim, cfg.width)
    opt, sched = adamw_cosine(student, lr=cfg.lr, steps=cfg.steps)
    history, start = [{"images": len(images)}], time.monotonic()
    for step in range(cfg.steps):
        pieces = [random_canvas(rng, images[rng.integers(len(images))], cfg.crop) for _ in range(cfg.batch)]
        batch = torch.from_numpy(np.stack([p for p, _ in pieces]))[:, None]
        masks = torch.from_numpy(np.stack([m for _, m in pieces]))[:, None]
        loss = distill_loss(student.train(), teacher, batch, masks)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % log_every == 0 or step == cfg.steps - 1:
            row = {"step": step, "loss": round(float(loss.detach()), 4), "s": round(time.monotonic() - start, 1)}
            history.append(row)
            print(json.dumps(row), flush=True)
        if out is not None and ((step + 1) % cfg.save_every == 0 or step == cfg.steps - 1):
            save_search_net(student, cfg, out, history)
    return {"net": student.eval(), "history": history}


def save_search_net(net: LocalFeatureNet, cfg: DistillConfig, out: Path, history: list[dict]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    config = {"dim": cfg.dim, "width": cfg.width}
    torch.save({"model": net.state_dict(), "config": config, "train": dataclasses.asdict(cfg)}, out)
    out.with_suffix(".history.json").write_text(json.dumps(history, indent=1))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for name in ("width", "steps", "batch", "crop", "side", "seed", "threads", "sim_pairs"):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=getattr(DistillConfig, name))
    p.add_argument("--lr", type=float, default=DistillConfig.lr)
    p.add_argument("--teacher", default="", help="matcher checkpoint (default: the shipped matcher.pt)")
    p.add_argument("--srif-root", type=Path, default=SRIF_ROOT)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    cfg = DistillConfig(
        width=args.width, steps=args.steps, batch=args.batch, crop=args.crop, side=args.side, lr=args.lr,
        seed=args.seed, threads=args.threads, sim_pairs=args.sim_pairs, teacher=args.teacher,
    )  # fmt: skip
    samples = load_training_samples(TrainConfig(sim_pairs=cfg.sim_pairs), args.srif_root)  # SRIF 1-30 + sim
    distill(cfg, images=prepared_images(samples, cfg.side), out=args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
