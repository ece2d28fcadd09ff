"""Broad phase: the box pairs of the hierarchical grid against all pairs, on faces of mixed sizes."""

from __future__ import annotations

import numpy as np
import pytest

from worker.repair.intersections import resolve_intersections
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


def _along_diagonal(v: np.ndarray) -> np.ndarray:
    """v rotated so that the z axis points along (1, 1, 1)."""
    axis = np.array([1.0, 1.0, 1.0]) / 3**0.5
    z = np.array([0.0, 0.0, 1.0])
    k = np.cross(z, axis)
    k /= np.linalg.norm(k)
    c = float(z @ axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return v @ (np.eye(3) + np.sqrt(1 - c * c) * kx + (1 - c) * kx @ kx).T


def _twisted_tube(n: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed convex tube of radius 1 along (1, 1, 1): 2n long slender side triangles whose
    boxes all overlap (each spans most of the tube's box), fan caps at both ends."""
    angle = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(n)])
    v = np.concatenate([ring, ring + [0, 0, length], [[0, 0, 0], [0, 0, length]]])
    i, j = np.arange(n), (np.arange(n) + 1) % n
    side = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    caps = np.concatenate([np.column_stack([np.full(n, 2 * n), j, i]), np.column_stack([np.full(n, 2 * n + 1), n + i, n + j])])
    return _along_diagonal(v), np.concatenate([side, caps]).astype(np.int64)


def _spindle(n: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Two cones of radius 1 base to base along (1, 1, 1): 2n long slender faces, n at each apex."""
    angle = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(n)])
    v = np.concatenate([ring, [[0, 0, -length / 2], [0, 0, length / 2]]])
    i, j = np.arange(n), (np.arange(n) + 1) % n
    f = np.concatenate([np.column_stack([np.full(n, n), j, i]), np.column_stack([np.full(n, n + 1), i, j])])
    return _along_diagonal(v), f.astype(np.int64)


def test_find_box_pairs_triangles_drop_pairs_on_one_side_of_a_plane() -> None:
    # the side triangles of a convex tube: their boxes overlap and straddle each other's planes, but
    # each one's corners lie inside the others' planes but for its neighbours
    v, f = _twisted_tube(200, 50.0)
    tri = v[f]
    lo, hi = tri.min(axis=1) - 1e-6, tri.max(axis=1) + 1e-6
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    offset = np.einsum("ij,ij->i", normal, tri.mean(axis=1))
    group = np.zeros(len(f), np.int64)
    boxes = find_box_pairs(lo, hi, group, bipartite=False, planes=(normal, offset, 1e-6))
    got = find_box_pairs(lo, hi, group, bipartite=False, planes=(normal, offset, 1e-6), shapes=(tri, f))
    a, b = boxes[:, 0], boxes[:, 1]
    shared = f[a][:, :, None] == f[b][:, None, :]
    apart = np.zeros(len(boxes), bool)
    for one, other, mine in ((a, b, shared.any(axis=2)), (b, a, shared.any(axis=1))):
        d = np.einsum("kjc,kc->kj", tri[one], normal[other]) - offset[other][:, None]
        apart |= ((d > 1e-6) | mine).all(axis=1) | ((d < -1e-6) | mine).all(axis=1)
    apart &= shared.any(axis=2).sum(axis=1) < 2
    want = boxes[~apart]
    assert len(boxes) > 40_000
    assert np.array_equal(np.sort(got[:, 0] * len(f) + got[:, 1]), np.sort(want[:, 0] * len(f) + want[:, 1]))
    # left: the caps' fans (coplanar) and the sides' neighbours (across an edge, or a corner in the plane)
    side = len(f) // 2
    assert ((got < side).all(axis=1)).sum() < 4 * side


def test_resolve_long_slender_convex_faces_within_pair_budget() -> None:
    # 2,000 slender faces, each half's boxes all overlapping at its apex: 1M box pairs, beyond
    # the pair budget unless the corners' plane test drops them; the solid crosses nothing and comes
    # back unchanged
    v, f = _spindle(1000, 100.0)
    res = resolve_intersections(v, f)
    assert res.report.flags_total == 0, res.report.note
    assert res.report.pairs_tested < 20 * len(f)
    assert np.array_equal(res.faces, f) and np.array_equal(res.vertices, v)
