"""Vectorised procedural value noise on world coordinates (textures that stay put on surfaces)."""

from __future__ import annotations

import numpy as np


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """Integer lattice -> pseudo-random values in [0, 1) (deterministic, no RNG state)."""
    h = (ix.astype(np.int64) * 374761393 + iy.astype(np.int64) * 668265263 + seed * 2147483647) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    return ((h ^ (h >> 16)) & 0xFFFFFF).astype(np.float64) / float(0x1000000)


def value_noise(x: np.ndarray, y: np.ndarray, *, scale: float, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal value noise in about [-1, 1] at world positions x, y (any equal shapes).

    scale is the feature size of the first octave in metres; each octave halves it.
    """
    total = np.zeros(np.broadcast(x, y).shape)
    amp, norm = 1.0, 0.0
    for o in range(octaves):
        s = scale / (2**o)
        u, v = np.asarray(x) / s, np.asarray(y) / s
        iu, iv = np.floor(u), np.floor(v)
        fu, fv = u - iu, v - iv
        fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)  # smoothstep: no lattice creases
        k = seed + 1013 * o
        a, b = _hash(iu, iv, k), _hash(iu + 1, iv, k)
        c, d = _hash(iu, iv + 1, k), _hash(iu + 1, iv + 1, k)
        total += amp * ((a * (1 - fu) + b * fu) * (1 - fv) + (c * (1 - fu) + d * fu) * fv)
        norm += amp
        amp *= 0.5
    return 2.0 * total / norm - 1.0
