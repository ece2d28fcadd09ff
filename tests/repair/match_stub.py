"""A stand-in for a Match: the fields the zipper and the stitcher read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StubMatch:
    id: int
    chain_a: np.ndarray
    chain_b: np.ndarray
    cyclic: bool = False
    max_gap: float = 0.05
