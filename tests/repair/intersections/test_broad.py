"""Broad phase: the box pairs of the hierarchical grid against all pairs, on faces of mixed sizes."""

from __future__ import annotations

import numpy as np
import pytest

from worker.repair.intersections.broad import TooManyPairs, find_box_pairs


def _boxes(m: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """m boxes, sizes spread over three decades (fine tessellation beside huge slender faces)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0, 10, (m, 3))
    half = np.exp(rng.uniform(np.log(0.01), np.log(8), (m, 1))) * rng.uniform(0.02, 1, (m, 3))
    return centre - half, centre + half, rng.integers(0, 3, m)


def _all_pairs(lo: np.ndarray, hi: np.ndarray, group: np.ndarray | None) -> np.ndarray:
    hit = np.all(lo[:, None] <= hi[None], axis=2) & np.all(hi[:, None] >= lo[None], axis=2)
    hit = np.triu(hit, 1)
    if group is not None:
        hit &= group[:, None] != group[None]
    return np.argwhere(hit)


@pytest.mark.parametrize("bipartite", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_find_box_pairs_mixed_sizes_matches_all_pairs(seed: int, bipartite: bool) -> None:
    lo, hi, group = _boxes(800, seed)
    got = find_box_pairs(lo, hi, group, bipartite=bipartite)
    got = got[np.lexsort((got[:, 1], got[:, 0]))]
    assert np.array_equal(got, _all_pairs(lo, hi, group if bipartite else None))


def test_find_box_pairs_fine_cluster_beside_huge_faces_stays_under_limit() -> None:
    # 2,000 tiny boxes packed in a corner, and a few boxes spanning everything: a single grid sized
    # by the median face crowds the corner's cells with pairs whose boxes miss each other
    rng = np.random.default_rng(3)
    c = rng.uniform(0, 1, (2000, 3))
    lo = np.concatenate([c - 0.002, [[0, 0, 0], [0, 5, 0], [0, 0, 7]]])
    hi = np.concatenate([c + 0.002, [[10, 10, 0.001], [10, 5.001, 10], [10, 10, 7.001]]])
    lo = np.concatenate([lo, rng.uniform(2, 9, (2000, 3))])
    hi = np.concatenate([hi, lo[-2000:] + 1.0])
    want = _all_pairs(lo, hi, None)
    got = find_box_pairs(lo, hi, np.zeros(len(lo), np.int64), bipartite=False, limit=len(want))
    assert len(got) == len(want)
    with pytest.raises(TooManyPairs):
        find_box_pairs(lo, hi, np.zeros(len(lo), np.int64), bipartite=False, limit=len(want) // 2)
