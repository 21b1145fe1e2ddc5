"""The fused CPU hash encoding (hash_kernel.cpp), compiled on first use by torch's C++ extension loader.

The build is cached under $TORCH_EXTENSIONS_DIR (default ~/.cache/torch_extensions) and `make setup`
builds it ahead, so a trainer does not spend its time budget on the compiler. Where no compiler
works, `kernel()` warns once and returns None and the encoding stays in PyTorch.
"""

from __future__ import annotations

import subprocess
import warnings
from functools import cache
from pathlib import Path

import torch

from seafuse_common.cpu import cpu_signature

SOURCE = Path(__file__).with_name("hash_kernel.cpp")


@cache
def kernel():
    """The compiled extension module (forward, backward), or None where it cannot be built: compiled for this CPU
    (-march=native, under a name that carries the CPU's signature, so a cache shared with another CPU never
    loads it), else generic where the compiler refuses that flag."""
    from torch.utils import cpp_extension

    failure = None
    for name, flags in ((f"seafuse_hash_kernel_{cpu_signature()}", ["-O3", "-march=native"]),
                        ("seafuse_hash_kernel", ["-O3"])):  # fmt: skip
        try:
            return cpp_extension.load(name=name, sources=[str(SOURCE)], extra_cflags=flags)
        except (OSError, RuntimeError, ImportError, subprocess.CalledProcessError) as exc:
            failure = exc
    warnings.warn(f"fused hash encoding unavailable, using the PyTorch one: {failure}", stacklevel=2)
    return None


class FusedHashEncoding(torch.autograd.Function):
    """features [N x L*F] = encode(points [N x 3], table [L*T x F]); the gradient reaches the table only."""

    @staticmethod
    def forward(ctx, points, table, resolutions, level_weights, num_dense: int, table_size: int):
        ctx.save_for_backward(points, table, resolutions, level_weights)
        ctx.sizes = (num_dense, table_size)
        return kernel().forward(points, table, resolutions, level_weights, num_dense, table_size)

    @staticmethod
    def backward(ctx, grad_out):
        points, table, resolutions, level_weights = ctx.saved_tensors
        grad_table = kernel().backward(grad_out, points, table, resolutions, level_weights, *ctx.sizes)
        return None, grad_table, None, None, None, None


def applies(points: torch.Tensor, table: torch.Tensor) -> bool:
    """Whether the fused kernel can encode these points: CPU float32 and no gradient wanted for them."""
    return (
        points.device.type == "cpu"
        and points.dtype == torch.float32
        and table.dtype == torch.float32
        and not points.requires_grad
        and kernel() is not None
    )
