"""Broad phase: the box pairs of the hierarchical grid against all pairs, on faces of mixed sizes."""

from __future__ import annotations

import numpy as np
import pytest

from worker.repair.intersections import resolve_intersections
from worker.repair.intersections.broad import find_box_pairs
from worker.repair.intersections.coplanar import coplanar_segments
from worker.repair.intersections.geometry import edge_table
from worker.repair.intersections.narrow import intersect_pairs
from worker.repair.intersections.pair_tests import APART_FACTOR, TooManyPairs, apart_in_projection
from worker.repair.intersections.tolerances import Tolerances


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
    got_key, want_key = np.sort(got[:, 0] * len(f) + got[:, 1]), np.sort(want[:, 0] * len(f) + want[:, 1])
    assert np.isin(got_key, want_key).all()
    # the others lie apart in a projection (apart_in_projection): the narrow phase finds nothing there
    dropped = want_key[~np.isin(want_key, got_key)]
    _, face_edges = edge_table(f)
    nr = intersect_pairs(v, f, face_edges, normal, offset, np.column_stack([dropped // len(f), dropped % len(f)]),
                         np.zeros(len(f), np.int64), Tolerances.from_length(5e-7))
    assert len(nr.seg_f) == 0 and len(nr.coplanar) == 0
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


def _diagonal_strips(n: int, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """n parallel strips (two triangles each) of width 0.1, 10 long, along (1, 1) in the plane z = 0,
    gap apart: slender coplanar faces whose boxes overlap many others' but that touch only their own strip's."""
    across = np.array([1.0, -1.0, 0.0]) / 2**0.5
    along = np.array([1.0, 1.0, 0.0]) / 2**0.5 * 10.0
    v, f = [], []
    for k in range(n):
        o = k * (0.1 + gap) * across
        v += [o, o + along, o + along + 0.1 * across, o + 0.1 * across]
        f += [[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]]
    return np.array(v), np.array(f, np.int64)


def _planes(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    return normal, np.einsum("ij,ij->i", normal, tri.mean(axis=1))


def test_find_box_pairs_drops_coplanar_slender_faces_apart_in_their_plane() -> None:
    # 60 diagonal strips 0.01 apart: every box overlaps dozens of others' and every face lies in every
    # other's plane, but only the two triangles of one strip meet
    v, f = _diagonal_strips(60, 0.01)
    tri = v[f]
    tol = Tolerances.from_length(1e-6)
    lo, hi = tri.min(axis=1) - tol.box_grow, tri.max(axis=1) + tol.box_grow
    normal, offset = _planes(tri)
    boxes = find_box_pairs(lo, hi, np.zeros(len(f), np.int64), bipartite=False)
    got = find_box_pairs(lo, hi, np.zeros(len(f), np.int64), bipartite=False, planes=(normal, offset, tol.face),
                         shapes=(tri, f))
    assert len(boxes) > 20 * len(f)
    assert np.array_equal(np.sort(got, axis=0), np.column_stack([np.arange(0, len(f), 2), np.arange(1, len(f), 2)]))
    # within the maximum vertex tolerance of each other the strips still pair (they may touch)
    v, f = _diagonal_strips(60, 0.5 * tol.max_vertex)
    tri = v[f]
    normal, offset = _planes(tri)
    got = find_box_pairs(tri.min(axis=1) - tol.box_grow, tri.max(axis=1) + tol.box_grow, np.zeros(len(f), np.int64),
                         bipartite=False, planes=(normal, offset, tol.face), shapes=(tri, f))
    assert len(got) > 1.5 * len(f)  # each strip with its own and both neighbours


def test_apart_in_projection_pairs_have_no_segment() -> None:
    # random small triangles near one plane (some in it within tolerance, some tilted), at gaps around
    # the margin: every pair called apart has no segment in the narrow phase, and the coplanar ones
    # cut nothing out of each other
    rng = np.random.default_rng(5)
    tol = Tolerances.from_length(1e-6)
    k = 4000
    centre = rng.uniform(0, 0.004, (k, 2, 3)) * [1, 1, 0]
    corners = centre[:, :, None, :] + rng.normal(0, 0.002, (k, 2, 3, 3)) * [1, 1, 0]
    tilt = rng.random(k) < 0.5
    corners[tilt, 1, :, 2] += rng.normal(0, 0.002, (int(tilt.sum()), 3))
    corners[~tilt, 1, :, 2] += rng.uniform(-tol.vertex, tol.vertex, (int((~tilt).sum()), 3))
    v = corners.reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    normal, offset = _planes(v[f])
    a, b = np.arange(0, len(f), 2), np.arange(1, len(f), 2)
    apart = apart_in_projection(v[f[a]], v[f[b]], normal[a], APART_FACTOR * tol.face)
    assert 200 < apart.sum() < k - 200
    _, face_edges = edge_table(f)
    nr = intersect_pairs(v, f, face_edges, normal, offset, np.column_stack([a, b])[apart],
                         np.zeros(len(f), np.int64), tol)
    assert len(nr.seg_f) == 0 and len(nr.coplanar) > 0
    assert len(coplanar_segments(v, f, face_edges, normal, nr.coplanar, tol).f) == 0  # nor is cut along the other
    near = intersect_pairs(v, f, face_edges, normal, offset, np.column_stack([a, b])[~apart],
                           np.zeros(len(f), np.int64), tol)
    assert len(near.seg_f) + len(near.coplanar) > 100


def test_pairs_of_faces_blocks_sharing_one_sweep_find_what_each_finds_alone() -> None:
    # a probe's blocks of faces swept through one BoxSweep: the pairs of each block are those of
    # the block swept on its own, among them all of find_box_pairs' with a face in the block
    from tests.repair.intersections.shapes import box, join, moved, rotation
    from worker.repair.intersections.box_sweep import BoxSweep, pairs_of_faces

    plate = box((0, 0, 0), (12.0, 12.0, 1.0))
    v_post, f_post = box((-0.2, -0.2, -0.5), (0.2, 0.2, 0.5))
    posts = [moved((v_post, f_post[4:]), rotation(np.array([1.0, 0.4 + 0.1 * (i % 5), 0.3]), 3 + (7 * i) % 11),
                   (1.0 + 2.0 * (i % 6), 1.0 + 2.0 * (i // 6), 1.0)) for i in range(36)]
    v, f = join(plate, *posts)
    tri = v[f]
    lo, hi = tri.min(axis=1) - 1e-9, tri.max(axis=1) + 1e-9
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normals = np.cross(e1, e2)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    planes = (normals, np.einsum("ij,ij->i", normals, tri[:, 0]), 1e-9)
    every = find_box_pairs(lo, hi, np.zeros(len(f), np.int64), bipartite=False, planes=planes, shapes=(tri, f))
    every = {tuple(p) for p in every.tolist()}
    sweep = BoxSweep(lo, hi)
    rng = np.random.default_rng(7)
    for block in (np.array([0, 1]), rng.choice(len(f), 4, replace=False), rng.choice(len(f), 8, replace=False)):
        shared = pairs_of_faces(lo, hi, block, planes=planes, shapes=(tri, f), sweep=sweep)
        alone = pairs_of_faces(lo, hi, block, planes=planes, shapes=(tri, f))
        assert shared is not None and alone is not None
        assert np.array_equal(shared, alone)
        assert {p for p in every if p[0] in block or p[1] in block} <= {tuple(p) for p in shared.tolist()}
    assert len(sweep._along) >= 1
