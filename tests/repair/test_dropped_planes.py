"""Planes of a CAD part dropped with a face beside them (issue 11 item 3): a loop over two planes
whose rim runs along coarse arcs (a CAD tessellation's 30° a segment), a plane dropped with the
fillet around it. Every solid is built here from primitives, face by face."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.surface import point_surface_distance
from tests.repair.test_bands import _circle, _square, ring_solid
from tests.repair.test_holes import assert_closed_consistent, border_loops, volume
from tests.repair.test_multiface import assert_rebuilt, extruded, filled, genus_and_shells
from worker.repair.holes.fill import fill_holes
from worker.repair.holes.meeting import corners


def rounded_rectangle(w: float, h: float, r: float, m: int, k: int) -> np.ndarray:
    """The rectangle [0, w] × [0, h], anticlockwise, all four corners rounded to radius r in k arc
    steps each, each straight side in m steps."""
    t = np.linspace(0.0, 1.0, m + 1)[:-1]
    angle = np.linspace(0.0, np.pi / 2, k + 1)[:-1]
    sides = [((r, 0.0), (w - r, 0.0)), ((w, r), (w, h - r)), ((w - r, h), (r, h)), ((0.0, h - r), (0.0, r))]
    centres = [(w - r, r), (w - r, h - r), (r, h - r), (r, r)]
    parts = []
    for q, ((a, b), centre) in enumerate(zip(sides, centres, strict=True)):
        parts.append(np.array(a) + np.outer(t, np.subtract(b, a)))
        turn = angle + (q - 1) * np.pi / 2  # the arc after side q, from its end round to the next side
        parts.append(np.array(centre) + r * np.column_stack([np.cos(turn), np.sin(turn)]))
    return np.concatenate(parts)


def test_vertices_along_a_coarse_arc_are_no_corners():
    phi = 2 * np.pi * np.arange(12) / 12  # 30° a segment
    circle = np.column_stack([5 * np.cos(phi), 5 * np.sin(phi), np.zeros(12)])
    assert len(corners(circle)) == 0
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])  # its vertices turn alike, but sharply
    assert corners(square).tolist() == [0, 1, 2, 3]
    profile = rounded_rectangle(10.0, 6.0, 2.0, 3, 3)
    found = corners(np.column_stack([profile, np.zeros(len(profile))]))
    # each arc's two ends (where the straight side runs on into it), none of its inner vertices
    arc_starts = np.arange(4) * 6 + 3
    assert sorted(found.tolist()) == sorted([*arc_starts.tolist(), *((arc_starts + 3) % 24).tolist()])


def test_end_and_side_of_a_coarsely_rounded_bar_are_rebuilt_as_planes():
    # a 12-long bar of a 10 × 6 profile with its four long edges rounded (r 2, 30° a segment): its
    # end (x = 12) and top (z = 6) dropped. The end's rim runs along four coarse arcs; every
    # vertex on them counted as a corner, more than a chain of a few CAD edges has, and the loop
    # was faired instead of rebuilt as two planes
    v, f = extruded(rounded_rectangle(10.0, 6.0, 2.0, 3, 3), 12.0, 4)
    c = v[f].mean(axis=1)
    end = (f == len(v) - 1).any(axis=1)
    top = ~(f >= len(v) - 2).any(axis=1) & (np.abs(c[:, 2] - 6.0) < 1e-9)
    dropped = end | top
    assert len(border_loops(f[~dropped])) == 1

    r, _ = filled(v, f, dropped)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and rep.note.startswith("2 faces across the loop: plane")
    assert_rebuilt(r, v, f, int((~dropped).sum()))
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-9)


def round_topped_tube(n_wall: int, n_hole: int, fillet: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tube of radius 6 and height 4 around a hole of radius 2, its top's outer edge rounded
    (the quarter circle of radius ``fillet`` tangent to the wall and to the top, in 6 rows), its
    wall in three rows, each face with its own chord counts. Returns (v, f, mask of the top plane's and the fillet's faces)."""
    phi = np.linspace(0.0, np.pi / 2, 7)  # from the wall (φ = 0) up to the top
    arc = [(_circle(6.0 - fillet + fillet * np.cos(a), n_wall), 4.0 - fillet + fillet * np.sin(a)) for a in phi]
    wall = [(_circle(6.0, n_wall), z) for z in np.linspace(0.0, 4.0 - fillet, 4)[:-1]]  # three rows up to the arc
    rings = [*wall, *arc, (_circle(2.0, n_hole), 4.0), (_circle(2.0, n_hole), 2.0),
             (_circle(2.0, n_hole), 0.0)]
    v, f, label = ring_solid(rings)
    return v, f, (label >= 3) & (label <= 9)


def test_dropped_top_and_its_rounded_edge_are_rebuilt_round_with_the_hole_kept():
    # the top of a tube and the fillet around it dropped: the wall's top circle, 1.5 below the
    # top, and the hole's rim in it are left. The blend runs in from the outer circle to the inner
    # loop's plane (on main: a disc over each, the hole closed and the top 1.5 too low)
    v, f, dropped = round_topped_tube(24, 16, 1.5)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [16, 24]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    outer, inner = sorted(r.reports, key=lambda rep: -rep.triangles_added)
    assert outer.method == inner.method == "dp_refined_faces"
    assert "blend out and down to an outer circle" in outer.note and inner.triangles_added == 0
    # the truth's chords round the axis, and the rebuilt arc's: a row about every loop edge (two)
    sag = 6.0 * (1 - np.cos(np.pi / 24)) + 1.5 * (1 - np.cos(np.pi / 8))
    assert_rebuilt(r, v, f, len(kept), sag=sag, genus=1)
    new = r.vertices[len(v):]
    top = new[np.abs(new[:, 2] - 4.0) < 1e-9]
    assert np.hypot(top[:, 0], top[:, 1]).max() == pytest.approx(4.5, rel=1e-6)  # the fillet's edge
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=2e-2)  # the two rows' chords cut 1.4 %


def elliptic_rounded_rectangle(w: float, h: float, a: float, b: float, m: int, k: int) -> np.ndarray:
    """The rectangle [0, w] × [0, h], anticlockwise, each side in m steps, its (w, h) corner
    rounded by the quarter ellipse of semi-axes a (along the first axis) and b, in k steps: a
    round that no circle, hence no cylinder, fits."""
    t = np.linspace(0.0, 1.0, m + 1)[:-1]
    angle = np.linspace(0.0, np.pi / 2, k + 1)[:-1]
    arc = np.column_stack([w - a + a * np.cos(angle), h - b + b * np.sin(angle)])
    return np.concatenate([np.column_stack([w * t, 0 * t]), np.column_stack([w + 0 * t, (h - b) * t]), arc,
                           np.column_stack([w - a - (w - a) * t, h + 0 * t]), np.column_stack([0 * t, h * (1 - t)])])


def test_plane_dropped_with_a_free_form_round_beside_it_is_closed_on_the_plane():
    # a 12-long bar of a 10 × 6 profile, one long edge rounded by a quarter ellipse (1.5 across,
    # 1 down): its top and the round dropped. The loop runs on the top's plane but for the
    # round's rim, which fits no surface. Fairing bulged the patch over the plane (on main 1.9
    # off the bar, 14 % more volume); the plane, sloping to the round's rim at its edge, stays
    # within the round's depth of the bar
    v, f = extruded(elliptic_rounded_rectangle(10.0, 6.0, 1.5, 1.0, 4, 6), 12.0, 6)
    c = v[f].mean(axis=1)
    side = ~(f >= len(v) - 2).any(axis=1)
    top = side & (np.abs(c[:, 2] - 6.0) < 1e-9)
    rounded = side & (c[:, 1] > 8.5 + 1e-9) & (c[:, 2] > 5.0 + 1e-9)
    dropped = top | rounded
    kept = f[~dropped]
    assert len(border_loops(kept)) == 1

    r, _ = filled(v, f, dropped)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and rep.note.startswith("plane through")
    assert_closed_consistent(r.faces)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    new = r.vertices[len(v):]
    assert np.abs(new[:, 2] - 6.0).max() < 1e-9  # on the plane
    added = r.vertices[r.faces[len(kept):]].mean(axis=1)
    truth = np.concatenate([v[f].mean(axis=1), v[np.unique(f)]])
    assert point_surface_distance(np.concatenate([new, added]), v, f).max() <= 0.6  # the round is 1 deep
    assert point_surface_distance(truth, r.vertices, r.faces).max() <= 0.6
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=2e-2)


def plate_with_round_hole(n: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 12 × 12 × 4 plate with a hole of radius 2 whose top edge is rounded by a quarter
    ellipse (from radius 3.5 on the top down to the wall at z = 3: 1.5 across, 1 down) in k rows,
    each ring of n chords. Returns (v, f, mask of the top's faces and of the round's half over
    angles 0°–180°)."""
    t = np.linspace(0.0, np.pi / 2, k + 1)
    rounded = [(_circle(3.5 - 1.5 * np.sin(a), n), 3.0 + np.cos(a)) for a in t]
    v, f, label = ring_solid([(_square(4), 0.0), (_square(4), 4.0), *rounded, (_circle(2.0, n), 1.5), (_circle(2.0, n), 0.0)])
    c = v[f].mean(axis=1)
    half = (label >= 2) & (label <= k + 1) & (c[:, 1] > 0)
    return v, f, (label == 1) | half


def test_plane_dropped_with_half_a_free_form_round_into_its_hole_keeps_the_hole():
    # the plate's top and the half of its hole's round over 0°–180° dropped: the outer loop on the
    # top's plane, the inner one on it where the round is kept and 1 below it where it is not.
    # A disc over the outer loop closed the hole (on main: genus 0, 1.96 off the plate); the
    # plane with the inner loop as its hole slopes to the round's rim at its edge
    v, f, dropped = plate_with_round_hole(24, 4)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [16, 32]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    outer, inner = sorted(r.reports, key=lambda rep: -rep.triangles_added)
    assert outer.method == inner.method == "dp_refined_faces"
    assert outer.note.startswith("plane with an inner loop up to 1 off it") and inner.triangles_added == 0
    assert_closed_consistent(r.faces)
    assert genus_and_shells(r.faces) == (1, 1)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    new = r.vertices[len(v):]
    assert np.abs(new[:, 2] - 4.0).max() < 1e-9  # on the plane
    added = r.vertices[r.faces[len(kept):]].mean(axis=1)
    truth = np.concatenate([v[f].mean(axis=1), v[np.unique(f)]])
    assert point_surface_distance(np.concatenate([new, added]), v, f).max() <= 0.5  # the round is 1 deep
    assert point_surface_distance(truth, r.vertices, r.faces).max() <= 0.5
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-2)
