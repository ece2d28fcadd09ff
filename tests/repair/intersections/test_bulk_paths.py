"""The engine's bulk passes (issue 10's speed) give what the face-by-face and pair-by-pair passes gave:
the same events, triangles and pairs, and those are right geometrically."""

from __future__ import annotations

import numpy as np

from worker.repair.intersections.broad import _level_entries, find_box_pairs
from worker.repair.intersections.small_faces import Contact, Cross, point_segment, small_face_events
from worker.repair.intersections.tolerances import Tolerances
from worker.repair.intersections.triangulate import _tri_areas, face_regions, finish_faces, triangulate_face


def _pair_by_pair(coords: np.ndarray, segs: list[int], p0: np.ndarray, p1: np.ndarray, reach: float) -> list:
    """The face-by-face pass's events for one face in the plane z = 0 (Python floats, pair by pair)."""
    out: list = []
    for ia, sa in enumerate(segs):
        for sb in segs[ia + 1:]:
            if {p0[sa], p1[sa]} & {p0[sb], p1[sb]}:
                continue
            a0, a1, b0, b1 = coords[p0[sa]], coords[p1[sa]], coords[p0[sb]], coords[p1[sb]]
            touched = [Contact(t, int(p), sa, sb) for p, (s, e), t in
                       ((p0[sb], (a0, a1), sa), (p1[sb], (a0, a1), sa), (p0[sa], (b0, b1), sb), (p1[sa], (b0, b1), sb))
                       if point_segment(coords[p], s, e)[0] <= reach]
            if touched:
                out += touched
                continue
            o = [(e1[0] - s0[0]) * (q[1] - s0[1]) - (e1[1] - s0[1]) * (q[0] - s0[0])
                 for s0, e1, q in ((a0, a1, b0), (a0, a1, b1), (b0, b1, a0), (b0, b1, a1))]
            if o[0] * o[1] < 0 and o[2] * o[3] < 0:
                out.append(Cross(sa, sb, o[2] / (o[2] - o[3])))
    return out


def test_small_face_events_are_the_pair_by_pair_contacts_and_crossings() -> None:
    rng = np.random.default_rng(3)
    reach = 1e-6
    pts, p0, p1, faces = [], [], [], []
    for _ in range(40):  # faces of 2-6 segments: random ones, one ending on another (a T), one sharing an end
        k = int(rng.integers(2, 7))
        ends = rng.uniform(0, 1, size=(k, 2, 3))
        ends[:, :, 2] = 0.0
        ends[1, 0] = ends[0, 0] + 0.37 * (ends[0, 1] - ends[0, 0])  # segment 1 starts on segment 0
        segs = []
        for j in range(k):
            base = len(pts)
            pts += [ends[j, 0], ends[j, 1]]
            p0.append(base)
            p1.append(base + 1 if not (j == k - 1 and k > 2) else p0[-2])  # the last ends where the one before starts
            segs.append(len(p0) - 1)
        faces.append(segs)
    coords = np.asarray(pts)
    p0a, p1a = np.asarray(p0), np.asarray(p1)
    events = small_face_events(coords, faces, np.tile([0, 1], (len(faces), 1)), p0a, p1a, reach)
    want = [_pair_by_pair(coords, segs, p0a, p1a, reach) for segs in faces]
    assert events == want
    crossings = [e for face in events for e in face if isinstance(e, Cross)]
    assert len(crossings) > 10 and sum(isinstance(e, Contact) for face in events for e in face) >= len(faces)
    for c in crossings:  # the point at ta along sa lies on sb
        at = coords[p0a[c.sa]] + c.ta * (coords[p1a[c.sa]] - coords[p0a[c.sa]])
        assert point_segment(at, coords[p0a[c.sb]], coords[p1a[c.sb]])[0] < 1e-9


def _chain_face(rng: np.random.Generator, offset: int, wiggle: float) -> tuple[np.ndarray, list[int], set]:
    """A face (0,0)-(1,0)-(0,1) crossed by a chain of points from its edge 0-1 to its edge 2-0 (wiggle:
    how far the chain's points stray from a straight line; tiny: needles to flip)."""
    s, t = rng.uniform(0.2, 0.8, size=2)
    start, end = np.array([s, 0.0]), np.array([0.0, t])
    inner = [start + (end - start) * u + wiggle * rng.normal(size=2) for u in np.sort(rng.uniform(0.1, 0.9, 4))]
    xy = np.array([[0, 0], [1, 0], [0, 1], start, *inner, end])
    ids = list(range(offset, offset + len(xy)))
    c0, c1, c2, p, q = ids[0], ids[1], ids[2], ids[3], ids[-1]
    chain = [p, *ids[4:-1], q]
    edges = {(c0, p), (p, c1), (c1, c2), (c2, q), (q, c0)} | {(min(a, b), max(a, b)) for a, b in zip(chain[:-1], chain[1:], strict=True)}
    return np.column_stack([xy, np.zeros(len(xy))]), [c0, c1, c2], {(min(a, b), max(a, b)) for a, b in edges}


def test_faces_finished_together_are_triangulated_as_one_by_one() -> None:
    rng = np.random.default_rng(5)
    tol = Tolerances.from_length(1e-7)
    made = [_chain_face(rng, 10 * k, 1e-3 if k % 2 else 1e-9) for k in range(30)]
    coords = np.zeros((10 * len(made), 3))
    for k, (xyz, _, _) in enumerate(made):
        coords[10 * k:10 * k + len(xyz)] = xyz
    alone, flags_alone = [], []
    for k, (_, corners, edges) in enumerate(made):
        alone.append(triangulate_face(coords, k, corners, [coords[c] for c in corners], edges, tol, flags_alone, (0, 1)))
    parts = [face_regions(coords, k, corners, [coords[c] for c in corners], edges, tol, (0, 1))
             for k, (_, corners, edges) in enumerate(made)]
    flags: list = []
    together = finish_faces(parts, tol, flags)  # type: ignore[arg-type]
    assert [f.kind for f in flags] == [f.kind for f in flags_alone]
    for t1, t2, (_, _, edges) in zip(alone, together, made, strict=True):
        assert t1 is not None and t2 is not None and np.array_equal(t1, t2)
        xy = coords[:, :2]
        area = _tri_areas(xy, t2)
        assert abs(area.sum() - 0.5) < 1e-12 and (area > -1e-12).all()  # the face, covered once
        used = {tuple(sorted((int(a), int(b)))) for tri in t2 for a, b in zip(tri, np.roll(tri, -1), strict=True)}
        assert edges <= used  # every arrangement edge is a triangle edge


def test_bipartite_cells_of_one_solid_are_dropped_and_the_pairs_stay() -> None:
    rng = np.random.default_rng(7)
    lo = rng.uniform(0, 10, size=(600, 3))
    hi = lo + rng.uniform(0.05, 0.6, size=(600, 3))
    group = (lo[:, 0] > 4.5).astype(np.int64)  # two solids meeting along a slab
    got = find_box_pairs(lo, hi, group, bipartite=True)
    i, j = np.triu_indices(600, 1)
    hit = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1) & (group[i] != group[j])
    assert sorted(map(tuple, got.tolist())) == sorted(zip(i[hit].tolist(), j[hit].tolist(), strict=True))
    ilo, ihi = np.floor(lo / 1.0).astype(np.int64), np.floor(hi / 1.0).astype(np.int64)
    top = np.ones(600, bool)
    every, mixed = _level_entries(ilo, ihi, np.arange(600), top), _level_entries(ilo, ihi, np.arange(600), top, group)
    assert mixed.examined == every.examined == every.total and mixed.total < every.total / 2
