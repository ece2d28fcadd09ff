"""The float32 points around a float64 point: each coordinate rounded down or up, or a few float32 steps
farther (the placements the rounding stage tries for a corner it moved).
"""

from __future__ import annotations

from itertools import product

import numpy as np


def float32_brackets(x: np.ndarray) -> np.ndarray:
    """(k, 3) the float32 points around the float64 point x (3,): each inexact coordinate rounded down or up."""
    near = x.astype(np.float32)
    other = np.nextafter(near, np.where(near < x, np.float32(np.inf), np.float32(-np.inf)).astype(np.float32))
    choices = [(float(n),) if float(n) == xi else (float(n), float(o))
               for n, o, xi in zip(near, other, x, strict=True)]
    return np.array(list(product(*choices)), np.float64)


def float32_grid(x: np.ndarray, steps: int) -> np.ndarray:
    """(k, 3) the float32 points whose every coordinate lies within ``steps`` float32 steps beyond the
    two around x's (3,) (its nearest, and the other when inexact)."""
    axes = []
    for xi in x:
        near = np.float32(xi)
        low, high = (near, near) if float(near) == xi else sorted((near, np.nextafter(
            near, np.float32(np.inf) if float(near) < xi else np.float32(-np.inf))))
        values = [low, high]
        for _ in range(steps):
            values = [np.nextafter(values[0], np.float32(-np.inf)), *values, np.nextafter(values[-1], np.float32(np.inf))]
        axes.append(sorted({float(v) for v in values}))
    return np.array(list(product(*axes)), np.float64)
