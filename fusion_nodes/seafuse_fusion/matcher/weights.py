"""The matcher's networks on disk: the shipped checkpoints, loading them without executing code
(`torch.load(..., weights_only=True)`), and preparing them for inference."""

from __future__ import annotations

from pathlib import Path

import torch

from .model import LocalFeatureNet, MatcherNet, ModelConfig, fuse_batchnorm

CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "matcher.pt"
SEARCH_CHECKPOINT = "search16.pt"
"""The dense search's distilled width-16 local head (`distill.py`, the node default's `dense.network`)."""


def load_net(path: str | Path = DEFAULT_CHECKPOINT) -> MatcherNet:
    """Rebuild the network from a checkpoint {model, config, train} (weights_only load)."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    net = MatcherNet(ModelConfig(**ckpt["config"]))
    net.load_state_dict(ckpt["model"])
    return net.eval()


def load_local_net(path: str | Path = DEFAULT_CHECKPOINT) -> LocalFeatureNet:
    """The local head of a checkpoint {model, config, train} alone (weights_only load), eval mode: a match
    without rotation search or refinement runs nothing else (`MatchingConfig.runs_attention`)."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    cfg = ModelConfig(**ckpt["config"])
    net = LocalFeatureNet(cfg.dim, cfg.width)
    net.load_state_dict({k.removeprefix("local."): v for k, v in ckpt["model"].items() if k.startswith("local.")})
    return net.eval()


def load_search_net(path: str | Path) -> LocalFeatureNet:
    """A distilled search network {model, config, train} (`distill.py`; weights_only load), eval mode."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    net = LocalFeatureNet(int(ckpt["config"]["dim"]), int(ckpt["config"]["width"]))
    net.load_state_dict(ckpt["model"])
    return net.eval()


def for_inference(net: torch.nn.Module) -> torch.nn.Module:
    """The network in eval mode, batch norms folded into the convolutions and the convolution weights
    channels-last: oneDNN then runs the convolutions in its NHWC kernels (the 36-canvas backbone pass of a
    512 px pair: 103 -> 64 ms, 2 threads, AMD EPYC), outputs equal within 2e-6."""
    return fuse_batchnorm(net.eval()).to(memory_format=torch.channels_last)


def resolve(path: str) -> Path:
    """A bare checkpoint file name -> the shipped checkpoints folder; anything else as given."""
    return CHECKPOINT_DIR / path if Path(path).name == path and not Path(path).exists() else Path(path)
