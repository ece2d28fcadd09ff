"""Holes across two or more dropped CAD faces (issue 11 item 3): the loop split where the surface
changes, each face rebuilt on its own surface and the sharp edge where they meet; an annular
face dropped closed as a band, not two discs. Every solid is built here from primitives."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.surface import point_surface_distance
from tests.repair.test_holes import assert_closed_consistent, border_loops, revolved_solid, volume
from worker.repair.holes.fill import fill_holes


def extruded(profile: np.ndarray, length: float, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed outward prism of the convex profile (k, 2) in (y, z), along x over [0, length] in
    ``rows`` rows; the ends fans to the profile's centroid (the last two vertices)."""
    k = len(profile)
    xs = np.linspace(0.0, length, rows + 1)
    v = np.concatenate([np.column_stack([np.full(k, x), profile]) for x in xs])
    i, j = np.meshgrid(np.arange(rows), np.arange(k), indexing="ij")
    a, b = i * k + j, i * k + (j + 1) % k
    side = np.concatenate([np.stack([a, b, b + k], -1).reshape(-1, 3), np.stack([a, b + k, a + k], -1).reshape(-1, 3)])
    centre = profile.mean(axis=0)
    v = np.concatenate([v, [[0.0, *centre], [length, *centre]]])
    n = np.arange(k)
    ends = [np.stack([np.full(k, len(v) - 2), (n + 1) % k, n], 1), np.stack([np.full(k, len(v) - 1), rows * k + n, rows * k + (n + 1) % k], 1)]
    f = np.concatenate([side, *ends]).astype(np.int64)
    return v, (f if volume(v, f) > 0 else f[:, ::-1])


def rectangle(w: float, h: float, m: int) -> np.ndarray:
    """The rectangle [0, w] × [0, h], anticlockwise, each side in m steps."""
    t = np.linspace(0.0, 1.0, m + 1)[:-1]
    return np.concatenate([np.column_stack([w * t, 0 * t]), np.column_stack([w + 0 * t, h * t]),
                           np.column_stack([w * (1 - t), h + 0 * t]), np.column_stack([0 * t, h * (1 - t)])])


def filleted_rectangle(w: float, h: float, r: float, m: int, k: int) -> np.ndarray:
    """``rectangle`` with its (w, h) corner rounded to radius r in k arc steps."""
    t = np.linspace(0.0, 1.0, m + 1)[:-1]
    angle = np.linspace(0.0, np.pi / 2, k + 1)[:-1]
    arc = np.column_stack([w - r + r * np.cos(angle), h - r + r * np.sin(angle)])
    return np.concatenate([np.column_stack([w * t, 0 * t]), np.column_stack([w + 0 * t, (h - r) * t]), arc,
                           np.column_stack([w - r - (w - r) * t, h + 0 * t]), np.column_stack([0 * t, h * (1 - t)])])


def filled(v: np.ndarray, f: np.ndarray, dropped: np.ndarray):
    kept = f[~dropped]
    loops = border_loops(kept)
    return fill_holes(v, kept, loops, fair_min_vertices=12), loops


def genus_and_shells(faces: np.ndarray) -> tuple[int, int]:
    """(genus, shells) of a closed mesh, shells joined through edges."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    used = np.unique(faces)
    edges = np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    n = int(faces.max()) + 1
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    shells = connected_components(graph, directed=False)[0] - (n - len(used))
    chi = len(used) - len(edges) + len(faces)
    return (2 * shells - chi) // 2, shells


def assert_rebuilt(r, v: np.ndarray, f: np.ndarray, n_kept: int, *, sag: float = 0.0, genus: int = 0) -> None:
    """Closed, one shell of the truth's genus, no crossing faces, and within 1e-3 of the
    diagonal (plus the truth tessellation's own chordal ``sag``) of the truth (v, f) both ways."""
    assert_closed_consistent(r.faces)
    assert genus_and_shells(r.faces) == (genus, 1)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    added = r.faces[n_kept:]
    out = np.concatenate([r.vertices[len(v):], r.vertices[added].mean(axis=1)])
    truth = np.concatenate([v[f].mean(axis=1), v[np.unique(f)]])
    assert point_surface_distance(out, v, f).max() <= 1e-3 * diag + sag
    assert point_surface_distance(truth, r.vertices, r.faces).max() <= 1e-3 * diag + sag


def test_box_with_two_adjacent_faces_dropped_gets_both_planes_and_their_edge():
    # the top (z = 6) and front (y = 0) of a 8 × 10 × 6 box dropped: one loop over both planes,
    # turning at the two ends of the edge they shared
    v, f = extruded(rectangle(10.0, 6.0, 4), 8.0, 4)
    c = v[f].mean(axis=1)
    dropped = (np.abs(c[:, 2] - 6.0) < 1e-9) | (np.abs(c[:, 1]) < 1e-9)

    r, loops = filled(v, f, dropped)

    assert len(loops) == 1
    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and rep.note.startswith("2 faces across the loop: plane")
    assert_rebuilt(r, v, f, int((~dropped).sum()))
    assert volume(r.vertices, r.faces) == pytest.approx(8.0 * 10.0 * 6.0, rel=1e-9)
    edge = r.vertices[len(v):]
    edge = edge[(np.abs(edge[:, 1]) < 1e-9) & (np.abs(edge[:, 2] - 6.0) < 1e-9)]  # on the rebuilt sharp edge
    assert len(edge) >= 2 and np.ptp(edge[:, 0]) >= 0.5 * 8.0


def test_loop_with_a_repeated_position_is_still_split_across_its_faces():
    # as above, but one rim edge a→b split at a copy w of a (a stitch that moved a crack's end onto
    # the other side's leaves such a pair): the loop steps 0 from a to w, and its corners are still
    # found (on main the loop was faired, 0.01 of the diagonal off on a CAD part)
    v, f = extruded(rectangle(10.0, 6.0, 4), 8.0, 4)
    c = v[f].mean(axis=1)
    kept = f[~((np.abs(c[:, 2] - 6.0) < 1e-9) | (np.abs(c[:, 1]) < 1e-9))]
    (loop,) = border_loops(kept)
    a, b = int(loop[len(loop) // 8]), int(loop[len(loop) // 8 + 1])
    row = int(np.flatnonzero(((kept == a) | (kept == b)).sum(axis=1) == 2)[0])
    other = int(np.setdiff1d(kept[row], [a, b])[0])
    w = len(v)
    v = np.concatenate([v, v[[a]]])
    kept = np.concatenate([np.delete(kept, row, axis=0), _split_edge(kept[row], a, b, w, other)])

    r = fill_holes(v, kept, border_loops(kept), fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces"
    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(8.0 * 10.0 * 6.0, rel=1e-9)


def _split_edge(face: np.ndarray, a: int, b: int, w: int, other: int) -> np.ndarray:
    """The face (a, b, other) in its own order, split at w on its edge a–b: two faces."""
    order = list(face)
    while order[0] != other:
        order = order[1:] + order[:1]
    first, second = order[1], order[2]  # the edge first→second is a→b or b→a
    return np.array([[other, first, w], [other, w, second]], np.int64)


def test_box_corner_with_three_faces_dropped_gets_the_corner_back():
    # top, front and right (x = 8) of the box dropped: three planes meeting at a corner that is
    # no vertex of the loop; the loop is cut into three arcs, the edges rebuilt from the corner
    v, f = extruded(rectangle(10.0, 6.0, 4), 8.0, 4)
    c = v[f].mean(axis=1)
    dropped = (np.abs(c[:, 2] - 6.0) < 1e-9) | (np.abs(c[:, 1]) < 1e-9) | (np.abs(c[:, 0] - 8.0) < 1e-9)

    r, loops = filled(v, f, dropped)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and rep.note.startswith("3 faces across the loop")
    assert_rebuilt(r, v, f, int((~dropped).sum()))
    assert volume(r.vertices, r.faces) == pytest.approx(8.0 * 10.0 * 6.0, rel=1e-9)
    assert (np.abs(r.vertices[len(v):] - [8.0, 0.0, 6.0]).max(axis=1) < 1e-9).sum() == 1  # the corner


def test_cylinder_window_beside_its_dropped_cap_gets_the_cylinder_and_the_cap():
    # a capped 24-gon cylinder (r 7.5, h 15): the top cap and 150° of the side (whole quads,
    # rulings straight) dropped: the loop runs on the cylinder and on the cap's plane
    v, f = revolved_solid(np.full(5, 7.5), np.linspace(0.0, 15.0, 5), 24)
    angle = np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 360
    lateral = ~(f >= len(v) - 2).any(axis=1)
    window = lateral & ((angle[f] > 14.0) & (angle[f] < 166.0)).all(axis=1)
    dropped = window | (f == len(v) - 1).any(axis=1)

    r, loops = filled(v, f, dropped)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and "cylinder" in rep.note and "plane" in rep.note
    sag = 7.5 * (1 - np.cos(np.pi / 24))
    assert_rebuilt(r, v, f, int((~dropped).sum()), sag=sag)
    new = r.vertices[len(v):]
    on_cylinder = np.abs(np.hypot(new[:, 0], new[:, 1]) - 7.5) < 1e-9
    on_cap = np.abs(new[:, 2] - 15.0) < 1e-9
    assert (on_cylinder | on_cap).all() and (on_cylinder & on_cap).sum() >= 3  # the rim rebuilt
    cap_rim = new[on_cylinder & on_cap]
    assert ((np.degrees(np.arctan2(cap_rim[:, 1], cap_rim[:, 0])) % 360 > 15) & (np.degrees(np.arctan2(cap_rim[:, 1], cap_rim[:, 0])) % 360 < 165)).all()


def test_fillet_and_the_face_it_blends_into_dropped_are_rebuilt_tangent():
    # a 8 × 10 × 6 bar with one long edge rounded (r 2): the top face and the fillet dropped; the
    # loop passes from one to the other where a straight edge runs on into the fillet's arc
    r_fillet, steps = 2.0, 6
    v, f = extruded(filleted_rectangle(10.0, 6.0, r_fillet, 4, steps), 8.0, 4)
    c = v[f].mean(axis=1)
    ends = (f >= len(v) - 2).any(axis=1)
    top = ~ends & (np.abs(c[:, 2] - 6.0) < 1e-9)
    fillet = ~ends & (c[:, 1] > 8.0 - 1e-9) & (c[:, 2] > 4.0 - 1e-9) & ~top
    dropped = top | fillet

    r, loops = filled(v, f, dropped)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and "cylinder" in rep.note and "radius 2" in rep.note
    sag = r_fillet * (1 - np.cos(np.pi / 4 / steps))
    assert_rebuilt(r, v, f, int((~dropped).sum()), sag=sag)
    new = r.vertices[len(v):]
    on_top = np.abs(new[:, 2] - 6.0) < 1e-9
    on_fillet = np.abs(np.hypot(new[:, 1] - 8.0, new[:, 2] - 4.0) - r_fillet) < 1e-9
    assert (on_top | on_fillet).all()


def thick_ring(n: int, inner_top: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tube: radius 5 outside, 2 inside, z in [0, 4], its inner rim at ``inner_top`` (below 4: a
    countersink, the top face a cone). Returns (v, f, bool mask of the top face's triangles)."""
    phi = 2 * np.pi * np.arange(n) / n
    rings = [(5.0, 0.0), (5.0, 4.0), (2.0, inner_top), (2.0, 0.0)]  # the profile, outside → top → inside → bottom
    v = np.concatenate([np.stack([r * np.cos(phi), r * np.sin(phi), np.full(n, z)], 1) for r, z in rings])
    i, j = np.meshgrid(np.arange(4), np.arange(n), indexing="ij")
    a, b, c, d = i * n + j, i * n + (j + 1) % n, (i + 1) % 4 * n + (j + 1) % n, (i + 1) % 4 * n + j
    f = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=1).reshape(-1, 3)
    top = np.repeat(np.arange(4) == 1, 2 * n)
    return v, f.astype(np.int64), top


@pytest.mark.parametrize("inner_top", [4.0, 3.0])
def test_dropped_annular_face_of_a_tube_is_closed_as_a_band(inner_top):
    # the top of a tube dropped: two nested rims bounding one annulus (flat, or a countersink's
    # cone); a disc over each would close the through-hole (genus 1 → 0)
    v, f, top = thick_ring(24, inner_top)
    assert volume(v, f) > 0

    r, loops = filled(v, f, top)

    assert sorted(len(lp) for lp in loops) == [24, 24]
    sag = 5.0 * (1 - np.cos(np.pi / 24))
    assert_rebuilt(r, v, f, int((~top).sum()), sag=sag, genus=1)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-2)


def plate_with_hole(m: int, n_hole: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 10 × 10 × 3 plate centred on the z axis, each side of its square in m steps, with a
    round through-hole (radius 2, n_hole steps). Returns (v, f, mask of the top's triangles,
    mask of the front side's (y = -5))."""
    t = np.linspace(-5.0, 5.0, m + 1)[:-1]
    square = np.concatenate([np.column_stack([-t, np.full(m, 5.0)]), np.column_stack([np.full(m, -5.0), -t]),
                             np.column_stack([t, np.full(m, -5.0)]), np.column_stack([np.full(m, 5.0), t])])
    square = np.roll(square, -(3 * m + m // 2), axis=0)  # from (5, 0) anticlockwise, as the hole's circle
    phi = 2 * np.pi * np.arange(n_hole) / n_hole
    hole = 2.0 * np.column_stack([np.cos(phi), np.sin(phi)])
    rings = [(square, 0.0), (square, 3.0), (hole, 3.0), (hole, 0.0)]  # outside, top, inside, bottom
    v = np.concatenate([np.column_stack([xy, np.full(len(xy), z)]) for xy, z in rings])
    start = np.cumsum([0] + [len(xy) for xy, _ in rings])
    faces = []
    for k in range(4):
        faces.append(_band(start[k], len(rings[k][0]), start[(k + 1) % 4], len(rings[(k + 1) % 4][0]), v))
    f = np.concatenate(faces)
    f = f if volume(v, f) > 0 else f[:, ::-1]
    c = v[f].mean(axis=1)
    return v, f, np.abs(c[:, 2] - 3.0) < 1e-9, np.abs(c[:, 1] + 5.0) < 1e-9


def _band(a: int, na: int, b: int, nb: int, v: np.ndarray) -> np.ndarray:
    """Triangles between two closed rings of vertices (a…a+na-1, b…b+nb-1), both anticlockwise
    about z from angle 0, merged by angle."""
    angle = [np.unwrap(np.arctan2(v[s:s + k, 1], v[s:s + k, 0])) % (2 * np.pi) for s, k in ((a, na), (b, nb))]
    angle = [np.append(x, 2 * np.pi) for x in angle]
    out, i, j = [], 0, 0
    while i < na or j < nb:
        if j == nb or (i < na and angle[0][i + 1] <= angle[1][j + 1]):
            out.append([a + i % na, a + (i + 1) % na, b + j % nb])
            i += 1
        else:
            out.append([a + i % na, b + (j + 1) % nb, b + j % nb])
            j += 1
    return np.array(out, dtype=np.int64)


def test_plate_face_dropped_with_an_edge_face_keeps_its_through_hole():
    # a plate's top (around a through-hole) and its front side dropped: the outer loop runs over
    # both planes, the hole's rim is an inner loop of the top; a disc over the rim would close
    # the hole (genus 1 → 0)
    v, f, top, front = plate_with_hole(4, 16)
    assert_closed_consistent(f)
    assert volume(v, f) > 0 and len(crossing_pairs(v, f)) == 0
    dropped = top | front

    r, loops = filled(v, f, dropped)

    assert sorted(len(lp) for lp in loops) == [16, 18]
    outer, rim = sorted(r.reports, key=lambda rep: -rep.triangles_added)
    assert outer.method == "dp_refined_faces" and "1 inner loop" in outer.note
    assert rim.triangles_added == 0 and "filled with its outer loop" in rim.note
    assert_rebuilt(r, v, f, int((~dropped).sum()), genus=1)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-9)


def test_inner_loop_candidates_are_the_planar_loops_in_each_loops_own_box():
    from worker.repair.holes.inner_loops import across_with_inner

    v, f, top, front = plate_with_hole(4, 16)
    outer, rim = sorted(border_loops(f[~(top | front)]), key=len, reverse=True)
    n = len(v)
    phi = np.arange(6) * np.pi / 3
    hexagon = np.column_stack([50 + np.cos(phi), np.sin(phi), np.zeros(6)])  # planar, far outside
    v = np.concatenate([v, hexagon, [[100.0, 0, 0], [100, 1, 0], [101, 0, 0]]])
    far, short = n + np.arange(6), n + 6 + np.arange(3)  # short: too short to be a rim, skipped
    found = across_with_inner(v, [far, outer, short, rim], np.zeros(4, bool), 12, 400)
    assert found == [(1, [3])]
