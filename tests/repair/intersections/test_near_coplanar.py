"""Faces a fraction of a degree apart (Segal & Sequin, "Numerical accuracy", Fig. 19): a vertex within
tolerance of the other plane lies up to tol / sin θ off the planes' common line, so the interval the
narrow phase finds from it must be checked against the faces themselves; and faces narrower than the
tolerance (spikes) meet nothing. Built from primitives: two wedges at one apex, a box with a flap of
spikes along one edge, and boxes stacked one float32 step apart; and one generated part (a fixture) where
the file's float32 resolution is too coarse a tolerance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import (
    assert_solid,
    crossing_face_pairs,
    point_to_surface,
    surface_samples,
    to_manifold64,
    volume,
)
from tests.repair.intersections.shapes import box, join
from worker.repair.intersections import resolve_intersections
from worker.repair.intersections.face_tolerances import face_tolerances
from worker.repair.intersections.geometry import edge_table, face_components, face_planes
from worker.repair.intersections.narrow import intersect_pairs
from worker.repair.intersections.tolerances import Tolerances

TOL = 2e-5


def _wedges(alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Two triangles at apex S = 0: f in z = 0 on the +y side of the x axis (its edge S-B along it), g in
    z = alpha * y on the -y side, its edge S-C 0.013 (650 tol) off the axis at x = 60. B lies in g's
    plane and C within tolerance of f's: the planes meet along f's edge, outside g."""
    v = np.array([[0, 0, 0], [60, 0.5, 0], [60, 0, 0],
                  [60, -0.013, -0.013 * alpha], [60, -0.5, -0.5 * alpha]], float)
    return v, np.array([[0, 2, 1], [0, 3, 4]])


def _segments(v: np.ndarray, f: np.ndarray, tol: float) -> int:
    _, face_edges = edge_table(f)
    normals, offsets, _ = face_planes(v, f)
    pairs = np.array([[0, 1]])
    nr = intersect_pairs(v, f, face_edges, normals, offsets, pairs, face_components(f, len(v))[1],
                         Tolerances.from_length(tol))
    return len(nr.seg_f)


def test_intersect_wedges_at_one_apex_nearly_coplanar_touch_at_the_apex() -> None:
    v, f = _wedges(1e-3)  # 0.057 degrees apart
    assert abs(v[3, 2]) < TOL  # C in f's plane, B in g's: the tolerance decisions give a segment along S-B
    assert _segments(v, f, TOL) == 0


def test_intersect_wedges_at_one_apex_crossing_still_cut() -> None:
    v, f = _wedges(1e-3)
    v[3, 1] = 0.013  # C across the axis: g's wedge now holds f's edge S-B, they meet along it
    v[3, 2] = 0.013 * 1e-3
    assert _segments(v, f, TOL) == 1


def _box_with_spike_flap(noise: float, k: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """The unit box with its edge a-b (x = 0..1 at y = 0, z = 1) re-triangulated on one side as the
    needle stage leaves a fan over a T-junction: the top face's edge a-b kept, the front face's
    triangle along it a fan from its third corner over points p_1..p_k on a-b, and the pocket between
    the chain and a-b closed by spikes (p_j, p_j+1, b) whose width is noise."""
    v, f = box((0, 0, 0), (1, 1, 1))
    a, b = (int(np.flatnonzero((v == x).all(axis=1))[0]) for x in ([0, 0, 1], [1, 0, 1]))
    front = [i for i, t in enumerate(f) if a in t and b in t and (v[t][:, 1] == 0).all()]
    (i_front,) = front
    d = int(next(x for x in f[i_front] if x not in (a, b)))
    rng = np.random.default_rng(3)
    xs = np.linspace(0, 1, k + 2)[1:-1]
    pts = np.column_stack([xs, rng.uniform(0, noise, k), 1 - rng.uniform(0, noise, k)])  # just inside the box
    ids = len(v) + np.arange(k)
    chain = np.concatenate([[a], ids, [b]])
    t = f[i_front]
    forward = any(t[j] == a and t[(j + 1) % 3] == b for j in range(3))  # the front face runs a -> b
    fan = [[chain[j + 1], chain[j], d] if not forward else [chain[j], chain[j + 1], d] for j in range(k + 1)]
    spikes = [[chain[j], chain[j + 1], b] if not forward else [chain[j + 1], chain[j], b] for j in range(k)]
    faces = np.concatenate([np.delete(f, i_front, axis=0), fan, spikes]).astype(np.int64)
    return np.vstack([v, pts]), faces


def test_resolve_box_with_flap_of_spikes_is_the_box() -> None:
    v, f = _box_with_spike_flap(noise=1e-9)  # spikes up to 0.6 tol wide (the unit box's tol is 1.7e-9)
    assert_solid(v, f)
    r = resolve_intersections(v, f)
    assert r.report.closed, r.report.note
    assert abs(_volume(r.vertices, r.faces) - 1.0) < 1e-6
    assert point_to_surface(surface_samples(v, f, n=2000), r.vertices, r.faces).max() < 1e-6


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _stacked(step: float) -> tuple[np.ndarray, np.ndarray]:
    """A 200 x 200 x 1 plate and a 160 x 160 x 1 plate on it whose bottom lies on float32 levels one step
    above, at, and one step below the plate's top in turn (a file's float32 noise): the two layers touch
    face to face and cross back and forth by a step."""
    base = box((-100, -100, 0), (100, 100, 1))
    n = 9
    g = np.linspace(-80, 80, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    level = 1 + step * (((np.arange(n)[:, None] + np.arange(n)[None, :]) % 3) - 1)
    bottom = np.column_stack([x.ravel(), y.ravel(), level.ravel()])
    top = np.column_stack([x.ravel(), y.ravel(), np.full(n * n, 2.0)])
    quads = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1) for i in range(n - 1) for j in range(n - 1)]
    tri_b = [[q[0], q[2], q[1]] for q in quads] + [[q[0], q[3], q[2]] for q in quads]
    tri_t = [[q[0] + n * n, q[1] + n * n, q[2] + n * n] for q in quads] + [[q[0] + n * n, q[2] + n * n, q[3] + n * n] for q in quads]
    rim = [i * n for i in range(n)] + [(n - 1) * n + j for j in range(1, n)] + \
          [i * n + n - 1 for i in range(n - 2, -1, -1)] + [j for j in range(n - 2, 0, -1)]
    sides = []
    for a, b in zip(rim, rim[1:] + rim[:1], strict=True):
        sides += [[a, b, b + n * n], [a, b + n * n, a + n * n]]
    plate = (np.vstack([bottom, top]), np.array(tri_b + tri_t + sides, np.int64))
    if _volume(*plate) < 0:
        plate = (plate[0], plate[1][:, ::-1])
    return join(base, plate)


def test_resolve_plates_stacked_a_float32_step_apart_with_the_file_resolution() -> None:
    step = float(np.spacing(np.float32(100.0)))  # at the largest coordinate
    v, f = _stacked(step)
    r = resolve_intersections(v, f, resolution=step)
    assert r.report.closed, r.report.note
    assert r.report.tolerance >= step
    # one plane within the file's resolution: no edge grazes the other plate's top (Fig. 19's tolerance
    # errors, 50 of them at the float64 round-off tolerance, where the bottom is cut into slivers)
    assert not [x for x in r.report.flags if x.kind == "grazing_edge"]
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert point_to_surface(surface_samples(v, f, n=4000), r.vertices, r.faces).max() < 1e-4


def _box_with_sliver_on_top(width: float) -> tuple[np.ndarray, np.ndarray]:
    """A 10 x 10 x 1 box at (-100, -100, 5) whose top is cut through three inner points into seven
    triangles, one of them a sliver ``width`` wide: no face sharing no corner with it is near it."""
    corners = [(-100, -100), (-90, -100), (-90, -90), (-100, -90)]
    inner = [(-97, -95), (-93, -95), (-95, -95 + width)]  # a, b, x
    top = np.array([(x, y, 6.0) for x, y in corners + inner])
    bottom = np.array([(x, y, 5.0) for x, y in corners])
    c0, c1, c2, c3, a, b, x = range(7)
    lid = [[c0, c1, b], [c0, b, a], [c0, a, c3], [c1, c2, b], [a, b, x], [b, c2, x], [x, c2, c3], [a, x, c3]]
    floor = [[7, 9, 8], [7, 10, 9]]
    sides = []
    for i in range(4):
        j = (i + 1) % 4
        sides += [[7 + i, 7 + j, j], [7 + i, j, i]]
    return np.vstack([top, bottom]), np.array(lid + floor + sides, np.int64)


def test_tolerance_beside_a_sliver_that_meets_nothing() -> None:
    # the stacked plates and, away from them, a box whose top has a sliver 3e-4 wide: 40 float32 steps,
    # under the 100 the resolution tolerance asks of a face. It holds the first choice at round-off
    # (where the plates close, grazing: kept); it meets no face but its neighbours (as nebulacloud's
    # thin strips on leg caps inside the bed), so the retry where round-off does not close is the step
    step = float(np.spacing(np.float32(100.0)))
    lonely = _box_with_sliver_on_top(3e-4)
    assert volume(*lonely) > 0
    v, f = join(_stacked(step), lonely)
    tri, area2 = v[f], face_planes(v, f)[2]
    first = face_tolerances(v, f, tri, area2, None, step)[0].vertex
    assert first < 1e-6
    assert face_tolerances(v, f, tri, area2, None, step, meeting_only=True)[0].vertex >= step
    # moved under the plates, its sliver on the bottom plate's underside: it meets a face, and holds
    # the retry's tolerance down as well
    v2, f2 = join(_stacked(step), (lonely[0] + np.array([100.0, 100.0, -6.0]), lonely[1]))
    tri2, area22 = v2[f2], face_planes(v2, f2)[2]
    assert face_tolerances(v2, f2, tri2, area22, None, step, meeting_only=True)[0].vertex < 1e-6


def _filleted_box_stitched() -> tuple[np.ndarray, np.ndarray, float]:
    # a generated filleted box (make_cracked seed 1) after gap filling, at the union's door: one shell
    # whose crack stitches fold over by a few float32 steps (102 crossing pairs)
    fixture = np.load(Path(__file__).parents[1] / "fixtures" / "filleted_box_stitched.npz")
    return fixture["vertices"], fixture["faces"].astype(np.int64), float(fixture["resolution"])


def test_resolve_filleted_box_closes_at_the_file_resolution() -> None:
    # at one float32 step the stitches' nearly coplanar folds made a triple point that one face took for
    # a T-contact and two for a crossing, and the edge there pinched (test_triple_contact.py); with the
    # contact's point taken by all three it closes at the step as at round-off, to the same solid
    v, f, step = _filleted_box_stitched()
    r = resolve_intersections(v, f, resolution=step)
    assert r.report.closed, r.report.note
    assert r.report.tolerance == step
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert abs(volume(r.vertices, r.faces) - volume(v, f)) < 1e-6 * volume(v, f)


def test_resolve_falls_back_to_round_off_where_the_file_resolution_does_not_close(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # where the file's resolution gives no closed result (here: made so), round-off may: a float32 file
    # is not left crossing there
    from worker.repair.intersections import engine

    resolve_at = engine._resolve

    def not_at_the_step(v: np.ndarray, f: np.ndarray, tolerance: float | None, budget: object,
                        resolution: float | None = None, made: np.ndarray | None = None) -> object:
        got = resolve_at(v, f, tolerance, budget, resolution, made)  # type: ignore[arg-type]
        if resolution is not None:
            got.report.closed = False
            got.report.note = "not closed (made so by the test)"
        return got

    monkeypatch.setattr(engine, "_resolve", not_at_the_step)
    v, f, step = _filleted_box_stitched()
    r = resolve_intersections(v, f, resolution=step)
    assert r.report.closed, r.report.note
    assert r.report.tolerance < step / 10
    assert "round-off" in (r.report.note or "")
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert abs(volume(r.vertices, r.faces) - volume(v, f)) < 1e-6 * volume(v, f)


def _tented_box_with_sheet_on_its_top(h: float, delta: float, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """The unit box, its top a tent over a centre c raised by h, c delta from the edge x = 1 (the thin
    face F = c, (1,0,1), (1,1,1) there). A double-sided triangle (both orientations, listed first) on
    F's edge, one corner the box's own vertex (1,1,1), the other a copy of (1,0,1), its third corner at
    x = 0: it dips below F at the angle gap / delta, c gap off its plane (not coplanar), so it is cut
    by the tent's other faces into a thin piece along F's edge, inside the box, whose point lies within
    the face slab of F (gap / 2 off it), and pieces above the tent."""
    s = (h - gap) / delta
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1),
                  (1 - delta, 0.5, 1 + h), (1, 0, 1), (0, 0.5, 1 + s)], float)
    box_faces = [(0, 2, 1), (0, 3, 2), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6),
                 (3, 0, 4), (3, 4, 7), (8, 4, 5), (8, 5, 6), (8, 6, 7), (8, 7, 4)]
    return v, np.array([(9, 6, 10), (6, 9, 10)] + box_faces)


def test_resolve_double_sided_sheet_at_a_tiny_angle_on_a_face_is_the_box() -> None:
    # coincidence is a property of the face pair (Table 1), not of each piece's point: the sheet's
    # thin piece along F and its neighbours are all summed with F's solid angle, so the inside pieces
    # are inside on both sides and go, and the sheet's pieces above the tent go as layers of each
    # other. Deciding per point made the thin piece a layer on F, kept on one side only: edges of 1
    # and 3 faces.
    tol = 1e-9 * np.sqrt(3.0)  # the derived vertex tolerance of this data (derive_tolerance)
    h = 1e-6
    for delta in (0.01, 0.1):
        v, f = _tented_box_with_sheet_on_its_top(h, delta, 3.0 * tol)
        r = resolve_intersections(v, f)
        assert r.report.closed
        assert_solid(r.vertices, r.faces)
        assert abs(_volume(r.vertices, r.faces) - (1.0 + h / 3.0)) < 1e-9
        box = (v, f[2:])
        assert point_to_surface(surface_samples(*box, n=2000), r.vertices, r.faces).max() < 1e-7
        assert crossing_face_pairs(r.vertices, r.faces) == 0


def _tilted_tops_and_posts(delta: float) -> tuple[np.ndarray, np.ndarray]:
    """A box, a second box whose top crosses the first one's at 1e-5 rad along y = 5 (z = 10, its
    vertices 40000 tolerances off that plane), and two posts through both tops whose sides cross
    them ``delta`` from that line (at ±0.5 rad about z): the posts cut both tops along lines that
    nearly coincide, so the cut gives the two tops identical pieces facing the same way there."""
    a = trimesh.creation.box(bounds=[[0, 0, 0], [10, 10, 10]])
    b = trimesh.creation.box(bounds=[[2, 1, 0], [12, 9, 10]])
    b.apply_transform(trimesh.transformations.rotation_matrix(1e-5, (1, 0, 0), point=(0, 5, 10)))
    parts = [a, b]
    for turn in (0.5, -0.5):
        post = trimesh.creation.box(bounds=[[0, 0, 5], [4, 4, 15]])
        post.apply_transform(trimesh.transformations.rotation_matrix(turn, (0, 0, 1)))
        post.apply_translation((5, 5 + delta, 0))
        parts.append(post)
    return join(*((np.asarray(p.vertices, float), np.asarray(p.faces, np.int64)) for p in parts))


def test_resolve_tops_crossing_at_a_tiny_angle_keeps_one_of_their_identical_pieces():
    # each identical piece's winding numbers missed the other top's jump (the narrow phase found the tops
    # crossing, not coplanar), so both or neither were kept: a hole or an edge of three faces. Table 1's
    # "keep one", decided by the winding number just off the piece, closes the union
    v, f = _tilted_tops_and_posts(1e-3)
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    shells = [(v[8 * k:8 * k + 8], f[12 * k:12 * k + 12] - 8 * k) for k in range(4)]
    union = to_manifold64(*shells[0])
    for s in shells[1:]:
        union = union + to_manifold64(*s)
    assert abs(volume(r.vertices, r.faces) - union.volume()) < 1e-9 * union.volume()


def test_rounds_of_the_other_pairing_order_each_busy_edge_once(monkeypatch) -> None:
    """The tented box's busy edges are ordered about once per pairing (swapped or not) in each split:
    the rounds that give an edge left busy its other pairing differ only at that edge (counted work)."""
    from worker.repair.intersections import pockets, touching

    calls: list[tuple] = []
    splits = [0]
    wedge_pairs, split_touching = touching._wedge_pairs, touching.split_touching

    def counted(vertices, faces, edge, fs, across, swap=False):
        calls.append((splits[0], tuple(edge.tolist()), tuple(fs.tolist()), across, swap))
        return wedge_pairs(vertices, faces, edge, fs, across, swap)

    def split(*args, **kwargs):
        splits[0] += 1
        return split_touching(*args, **kwargs)

    monkeypatch.setattr(touching, "_wedge_pairs", counted)
    monkeypatch.setattr(pockets, "split_touching", split)
    h = 1e-6
    v, f = _tented_box_with_sheet_on_its_top(h, 0.01, 3.0 * 1e-9 * np.sqrt(3.0))
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert abs(_volume(r.vertices, r.faces) - (1.0 + h / 3.0)) < 1e-9
    assert calls and len(calls) == len(set(calls))  # main: 15 calls, 4 of them repeated
