"""Vectorised procedural value noise on world coordinates (textures that stay put on surfaces)."""

from __future__ import annotations

import functools

import numpy as np

_PERIOD = 256  # lattice cells before the pattern repeats (256 x the octave's scale)


@functools.lru_cache(maxsize=64)
def _lattice(seed: int) -> np.ndarray:
    """Random lattice values in [0, 1), [PERIOD x PERIOD] float64, one per seed (a table lookup is
    several times faster than hashing the lattice coordinates)."""
    return np.random.default_rng([seed & 0x7FFFFFFF, 99]).random((_PERIOD, _PERIOD))


def value_noise(x: np.ndarray, y: np.ndarray, *, scale: float, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal value noise in about [-1, 1] at world positions x, y (any equal shapes).

    scale is the feature size of the first octave in metres; each octave halves it.
    """
    total = np.zeros(np.broadcast(x, y).shape)
    amp, norm = 1.0, 0.0
    for o in range(octaves):
        table = _lattice(seed + 1013 * o)
        s = scale / (2**o)
        u, v = np.asarray(x) / s, np.asarray(y) / s
        fu, fv = np.floor(u), np.floor(v)
        iu, iv = fu.astype(np.int64) % _PERIOD, fv.astype(np.int64) % _PERIOD
        fu, fv = u - fu, v - fv
        fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)  # smoothstep: no lattice creases
        iu1, iv1 = (iu + 1) % _PERIOD, (iv + 1) % _PERIOD
        a, b, c, d = table[iv, iu], table[iv, iu1], table[iv1, iu], table[iv1, iu1]
        total += amp * ((a + (b - a) * fu) * (1 - fv) + (c + (d - c) * fu) * fv)
        norm += amp
        amp *= 0.5
    return 2.0 * total / norm - 1.0
