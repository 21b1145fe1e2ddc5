"""What the CPU can do natively, read from /proc/cpuinfo (no torch, no ROS)."""

from __future__ import annotations

import functools
import hashlib
import platform
from pathlib import Path

NATIVE_BF16_FLAGS = ("avx512_bf16", "amx_bf16")
"""/proc/cpuinfo flags of x86 CPUs whose bfloat16 dot products run in hardware."""


@functools.cache
def cpu_has_native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """True when the CPU lists a hardware bfloat16 dot product (else bfloat16 is emulated, slower)."""
    try:
        flags = set(cpuinfo.read_text().split())
    except OSError:  # not Linux, or no procfs: no way to tell, so no bfloat16
        return False
    return bool(flags & set(NATIVE_BF16_FLAGS))


@functools.cache
def cpu_signature(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """8 hex digits naming the CPU model and its instruction set flags (the machine's architecture where procfs is
    missing): code compiled for this CPU (-march=native) is cached under it, so another CPU never loads it."""
    try:
        lines = cpuinfo.read_text().splitlines()
    except OSError:
        lines = [platform.machine(), platform.processor()]
    keys = ("model name", "flags", "features", "cpu part", "cpu implementer")
    described = sorted({line.strip() for line in lines if line.split(":")[0].strip().lower() in keys})
    return hashlib.sha256("\n".join(described or lines[:1]).encode()).hexdigest()[:8]
