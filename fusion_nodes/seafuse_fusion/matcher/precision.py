"""Arithmetic precision of the dense search's backbone passes.

Why: the backbone pass over the 36 turned canvases is compute-bound convolution (a fifth to a quarter of a
512 px match). On a CPU that runs bfloat16 natively (AVX512-BF16 or AMX, through oneDNN) the same pass takes
about half the time: `search16.pt` over 36 x 256 px canvases in batches of 6, 46 -> 25 ms, the primary
network over 30 x 192 px canvases 50 -> 27 ms (AMD EPYC Zen 4, 2 threads), descriptors within cosine
0.99998 of float32. Without native support oneDNN emulates bfloat16 and is slower, so `auto` keeps float32
there. The descriptors feed an arg-max over discrete (rotation, scale, shift) cells, so such small changes
rarely move a peak: the H of all 56 validation pairs were identical (docs/history/matcher.md, "Backbone in bfloat16").
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch
from torch import nn

from seafuse_common.cpu import cpu_has_native_bf16

from .model import LocalFeatureNet

PRECISIONS: tuple[str, ...] = ("auto", "float32", "bfloat16")
"""The names of `DenseSearchConfig.precision`."""


def native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """True when oneDNN can run bfloat16 convolutions and the CPU has a hardware bfloat16 dot product."""
    return cpu_has_native_bf16(cpuinfo) and torch.backends.mkldnn.is_available()


def resolve_precision(precision: str) -> torch.dtype:
    """`auto` -> bfloat16 where `native_bf16()`, else float32; the other names as they say."""
    if precision not in PRECISIONS:
        raise ValueError(f"backbone precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return torch.bfloat16 if native_bf16() else torch.float32
    return torch.bfloat16 if precision == "bfloat16" else torch.float32


def precision_name(dtype: torch.dtype) -> str:
    """torch.bfloat16 -> "bfloat16": the name a log line, /diagnostics or a bench report shows."""
    return str(dtype).removeprefix("torch.")


class LowPrecisionLocal(nn.Module):
    """A LocalFeatureNet run at a lower precision: a copy of it with its weights converted once, its input cast
    to that precision, its outputs back as float32 (the FFT search, the normalisation and the keypoint selection
    run in float32). The values are those of the float32 network under CPU autocast, bit for bit (autocast runs
    the same bfloat16 convolutions), without autocast converting every weight at every call (36 x 256 px
    canvases: 0.9x the time). Same interface: `forward`, `describe`, `stride`; `dtype`."""

    stride = LocalFeatureNet.stride

    def __init__(self, local: nn.Module, dtype: torch.dtype) -> None:
        super().__init__()
        self.local = copy.deepcopy(local).to(dtype)
        self.dtype = dtype

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Grey image [B x 1 x H x W] -> descriptors [B x D x H/8 x W/8], score logits [B x 1 x H/8 x W/8]."""
        desc, score = self.local(image.to(self.dtype))
        return desc.float(), score.float()

    def describe(self, image: torch.Tensor) -> torch.Tensor:
        """Grey image [B x 1 x H x W] -> descriptors [B x D x H/8 x W/8]."""
        return self.local.describe(image.to(self.dtype)).float()


def at_precision(local: nn.Module, dtype: torch.dtype) -> nn.Module:
    """The local head itself for float32, else `LowPrecisionLocal` of it."""
    return local if dtype == torch.float32 else LowPrecisionLocal(local, dtype)


def element_size(local: nn.Module) -> int:
    """Bytes per activation value of a local head from `at_precision` (4 for float32 itself)."""
    return torch.empty((), dtype=getattr(local, "dtype", torch.float32)).element_size()
