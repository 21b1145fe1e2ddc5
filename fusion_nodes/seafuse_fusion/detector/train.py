"""Training loop: `python -m seafuse_fusion.detector.train` or `seafuse detect train`."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from seafuse_fusion.detector.config import DetectorConfig, TrainConfig
from seafuse_fusion.detector.dataset import DetectionDataset
from seafuse_fusion.detector.evaluate import evaluate_model
from seafuse_fusion.detector.infer import load_checkpoint, save_checkpoint
from seafuse_fusion.detector.losses import detection_loss
from seafuse_fusion.detector.model import RCFFree


def train(train_frames: list[dict], val_frames: list[dict], *, cfg: DetectorConfig, tcfg: TrainConfig,
          out: Path | None = None, log=print) -> tuple[RCFFree, dict]:  # fmt: skip
    """Train RCF-Free on frames; returns (model, history). Saves `out` (checkpoint) + curves beside it."""
    torch.manual_seed(tcfg.seed)
    np.random.seed(tcfg.seed)
    torch.set_num_threads(tcfg.threads)
    model = RCFFree(cfg)
    if tcfg.init:
        start, start_cfg, _ = load_checkpoint(tcfg.init)
        # The decoding (post) may differ: it is not part of the weights. So may the radar channels from
        # doppler to both: the first three keep their meaning and the added rcs channel enters through
        # zero weights (`load_grown`). Any other change would feed trained weights a different quantity.
        grows = (start_cfg.encoder.value_channel, cfg.encoder.value_channel) == ("doppler", "both")
        encoder = dataclasses.replace(start_cfg.encoder, value_channel="both") if grows else start_cfg.encoder
        if dataclasses.replace(start_cfg, post=cfg.post, encoder=encoder) != cfg:
            raise ValueError(f"--init {tcfg.init}: its detector config differs from this run's")
        load_grown(model, start.state_dict())
    data = training_samples(train_frames, cfg, tcfg, seed=tcfg.seed)
    gen = torch.Generator().manual_seed(tcfg.seed)
    loader = torch.utils.data.DataLoader(
        data, batch_size=tcfg.batch_size, shuffle=True, generator=gen, drop_last=len(data) > tcfg.batch_size
    )
    steps_total = tcfg.epochs * max(len(loader), 1)
    if tcfg.max_iters:
        steps_total = min(steps_total, tcfg.max_iters)
    opt = torch.optim.AdamW(model.parameters(), lr=tcfg.lr, weight_decay=tcfg.weight_decay)
    # The average, not the last step, is what validation scores and the checkpoint holds: with a small
    # training set the last step's weights swing several AP points from one validation to the next.
    ema = _averaged(model, tcfg.ema_decay)
    hist: dict = {"step": [], "loss": {}, "val_epoch": [], "val_map": [], "val_miou": [], "minutes": 0.0}
    t0, step, progress = time.monotonic(), 0, 0.0
    for epoch in range(tcfg.epochs):
        model.train()
        for batch in loader:
            losses = detection_loss(
                model(batch["image"], batch["raster"], batch["projection"]),
                batch,
                cfg,
                mask_weight=tcfg.mask_weight,
                objectness=tcfg.objectness,
            )
            opt.zero_grad(set_to_none=True)
            losses["total"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            if ema is not None:
                ema.update_parameters(model)
            step += 1
            # Progress = the larger of step and wall-clock fractions: the cosine decay ends when the budget does.
            progress = max(step / steps_total, (time.monotonic() - t0) / 60 / tcfg.max_minutes)
            for group in opt.param_groups:
                group["lr"] = tcfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0))))
            hist["step"].append(step)
            for k, v in losses.items():
                hist["loss"].setdefault(k, []).append(float(v.detach()))
            if step % 20 == 0:
                log(
                    f"epoch {epoch} step {step}/{steps_total} "
                    + " ".join(f"{k}={float(v.detach()):.3f}" for k, v in losses.items())
                )
            if progress >= 1.0:
                break
        last = progress >= 1.0 or epoch == tcfg.epochs - 1
        validate = bool(val_frames) and ((epoch + 1) % tcfg.val_every == 0 or last)
        kept = model if ema is None else ema.module
        if ema is not None and (validate or last):
            refresh_batchnorm(kept, training_samples(train_frames, cfg, tcfg, seed=tcfg.seed + 1), tcfg)
        if validate:
            if ema is not None:
                hist.setdefault("val_map_last_step", []).append(evaluate_model(model, cfg, val_frames)["map_bev50"])
            res = evaluate_model(kept, cfg, val_frames)
            hist["val_epoch"].append(epoch)
            hist["val_map"].append(res["map_bev50"])
            hist["val_miou"].append(res["miou_bev"])
            log(
                f"epoch {epoch} val mAP_BEV@0.5={res['map_bev50']:.1f} mIoU_BEV={res['miou_bev']:.1f} {res['ap_per_class']}"
            )
        hist["minutes"] = (time.monotonic() - t0) / 60
        if out is not None and (ema is None or validate or last):  # an average only with its own statistics
            save_checkpoint(out, kept, cfg, epoch=epoch, steps=step, minutes=hist["minutes"], seed=tcfg.seed)
        if last:
            break
    if out is not None:
        save_curves(hist, Path(out).with_suffix(".png"))
        Path(out).with_suffix(".history.json").write_text(json.dumps(hist))
    return kept.eval(), hist


def training_samples(frames: list[dict], cfg: DetectorConfig, tcfg: TrainConfig, *, seed: int) -> DetectionDataset:
    """The training split with the run's augmentations, drawn from seed."""
    return DetectionDataset(
        frames,
        cfg,
        flip=True,
        seed=seed,
        mount_noise_deg=tcfg.mount_noise_deg,
        radar_dropout=tcfg.radar_dropout,
        scene_rotation_deg=tcfg.scene_rotation_deg,
        point_dropout=tcfg.point_dropout,
    )


def _averaged(model: torch.nn.Module, decay: float) -> torch.optim.swa_utils.AveragedModel | None:
    """An EMA shadow of model's parameters, or None when decay is 0."""
    if decay == 0:
        return None
    multi_avg_fn = torch.optim.swa_utils.get_ema_multi_avg_fn(decay)
    return torch.optim.swa_utils.AveragedModel(model, multi_avg_fn=multi_avg_fn)


@torch.no_grad()
def refresh_batchnorm(model: RCFFree, samples: DetectionDataset, tcfg: TrainConfig) -> None:
    """Recompute model's BatchNorm statistics as plain means over one pass of samples (train mode).

    The statistics that training kept belong to the last step's weights; averaged weights give smaller
    activations (their directions differ), so the old statistics would shrink every output (SWA's
    update_bn, for this network's three inputs). Leaves model in eval mode.
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative mean over the pass
    model.train()
    gen = torch.Generator().manual_seed(tcfg.seed + 1)
    for batch in torch.utils.data.DataLoader(samples, batch_size=tcfg.batch_size, shuffle=True, generator=gen):
        model(batch["image"], batch["raster"], batch["projection"])
    for m, momentum in zip(norms, momenta):
        m.momentum = momentum
    model.eval()


def load_grown(model: torch.nn.Module, state: dict[str, torch.Tensor]) -> None:
    """Load `state` into `model`, where a weight may have grown along its input channels (dim 1).

    The grown input channels get zero weights, so the model computes what the loaded one did
    until training uses them. Any other shape difference, or a missing/extra key, raises.
    """
    own = model.state_dict()
    if own.keys() != state.keys():
        raise ValueError(f"checkpoint keys differ: {sorted(own.keys() ^ state.keys())[:4]}")
    merged = {}
    for name, value in state.items():
        target = own[name]
        if value.shape == target.shape:
            merged[name] = value
        elif _grows_in_dim1(value.shape, target.shape):
            grown = torch.zeros_like(target)
            grown[:, : value.shape[1]] = value
            merged[name] = grown
        else:
            raise ValueError(f"{name}: checkpoint shape {tuple(value.shape)} cannot grow into {tuple(target.shape)}")
    model.load_state_dict(merged)


def _grows_in_dim1(old: torch.Size, new: torch.Size) -> bool:
    return len(old) >= 2 and len(old) == len(new) and old[0] == new[0] and old[2:] == new[2:] and old[1] < new[1]


def save_curves(hist: dict, path: Path) -> None:
    """Loss terms (moving average) and validation mAP/mIoU per epoch as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for k, v in hist["loss"].items():
        v = np.asarray(v)
        w = max(1, min(25, len(v) // 5))
        a.plot(np.convolve(v, np.ones(w) / w, mode="valid"), label=k)
    a.set_xlabel("step")
    a.set_ylabel("loss")
    a.set_yscale("log")
    a.legend()
    b.plot(hist["val_epoch"], hist["val_map"], "o-", label="val mAP_BEV@0.5")
    if "val_map_last_step" in hist:
        b.plot(hist["val_epoch"], hist["val_map_last_step"], "x:", label="val mAP_BEV@0.5, last step's weights")
    b.plot(hist["val_epoch"], hist["val_miou"], "s-", label="val mIoU_BEV")
    b.set_xlabel("epoch")
    b.set_ylabel("%")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
