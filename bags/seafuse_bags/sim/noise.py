"""Vectorised procedural value noise on world coordinates (textures that stay put on surfaces)."""

from __future__ import annotations

import functools

import numpy as np

_PERIOD = 256  # lattice cells before the pattern repeats (256 x the octave's scale)


@functools.lru_cache(maxsize=64)
def _lattice(seed: int) -> np.ndarray:
    """Random lattice values in [0, 1), [PERIOD x PERIOD] float32, one per seed (a table lookup is
    several times faster than hashing the lattice coordinates)."""
    return np.random.default_rng([seed & 0x7FFFFFFF, 99]).random((_PERIOD, _PERIOD), dtype=np.float32)


def value_noise(x: np.ndarray, y: np.ndarray, *, scale: float, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal value noise in about [-1, 1] at world positions x, y (any equal shapes).

    scale is the feature size of the first octave in metres; each octave halves it.
    """
    x = np.asarray(x, dtype=np.float32)
    y = np.asarray(y, dtype=np.float32)
    total = np.zeros(np.broadcast(x, y).shape, dtype=np.float32)
    amp, norm = 1.0, 0.0
    for o in range(octaves):
        table = _lattice(seed + 1013 * o).reshape(-1)
        inv = np.float32(2**o / scale)
        u, v = x * inv, y * inv
        fu, fv = np.floor(u), np.floor(v)
        iu, iv = fu.astype(np.int64) % _PERIOD, fv.astype(np.int64) % _PERIOD
        fu, fv = u - fu, v - fv
        fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)  # smoothstep: no lattice creases
        row0, row1 = iv * _PERIOD, ((iv + 1) % _PERIOD) * _PERIOD
        iu1 = (iu + 1) % _PERIOD
        a, b = table.take(row0 + iu), table.take(row0 + iu1)
        c, d = table.take(row1 + iu), table.take(row1 + iu1)
        top, bottom = a + (b - a) * fu, c + (d - c) * fu
        total += np.float32(amp) * (top + (bottom - top) * fv)
        norm += amp
        amp *= 0.5
    return (2.0 / norm) * total.astype(np.float64) - 1.0
