"""Removed input the union kept as flat shells: a wall of no thickness once."""

from __future__ import annotations

import numpy as np

from tests.repair.crossings import crossing_pairs
from worker.repair.finish.sheets import flat_shells_of, one_layer


def _square(z: float, split: int, flip: bool, tilt: float = 0.0) -> np.ndarray:
    """The square [0, 10]^2 at height z + tilt * (x - 5) as 2 * split^2 triangles (k, 3, 3), facing
    down if flip."""
    step = 10.0 / split
    tris = []
    for i in range(split):
        for j in range(split):
            a, b = (i * step, j * step, z), ((i + 1) * step, j * step, z)
            c, d = ((i + 1) * step, (j + 1) * step, z), (i * step, (j + 1) * step, z)
            tris += [[a, b, c], [a, c, d]] if (i + j) % 2 == 0 else [[a, b, d], [b, c, d]]
    t = np.array(tris)
    t[:, :, 2] += tilt * (t[:, :, 0] - 5.0)
    return t[:, ::-1] if flip else t


def test_one_layer_keeps_one_sheet_of_a_wall_of_no_thickness() -> None:
    # two sheets of opposite orientation a hair apart, at a tiny angle (crossing), triangulated
    # differently, and a piece of the upper sheet beyond the lower one: the lower sheet stays, the
    # upper one where it lies on it goes
    lower, upper = _square(0.0, 1, flip=False), _square(0.0, 3, flip=True, tilt=4e-5)
    beyond = np.array([[[10.0, 0.0, 2e-4], [12.0, 0.0, 2e-4], [10.0, 5.0, 2e-4]]])
    pieces = np.concatenate([lower, upper, beyond])
    source = np.arange(len(pieces))
    keep = one_layer(pieces, source, reach=1e-3)
    assert keep.tolist() == [True] * len(lower) + [False] * len(upper) + [True]
    # as flat shells, both sheets cross each other; one of them crosses nothing
    v_both, f_both = flat_shells_of(np.concatenate([lower, upper]), 1e-3)
    assert len(crossing_pairs(v_both, f_both)) > 0
    v, f = flat_shells_of(pieces[keep], 1e-3)
    assert len(f) == 2 * 3 and len(crossing_pairs(v, f)) == 0


def test_one_layer_keeps_sheets_apart() -> None:
    # the same sheets farther apart than reach: both are kept
    pieces = np.concatenate([_square(0.0, 1, flip=False), _square(0.01, 3, flip=True)])
    assert one_layer(pieces, np.arange(len(pieces)), reach=1e-3).all()
