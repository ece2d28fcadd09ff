"""Planes of a CAD part dropped with a face beside them (issue 11 item 3): a loop over two planes
whose rim runs along coarse arcs (a CAD tessellation's 30° a segment), a plane dropped with the
fillet around it. Every solid is built here from primitives, face by face."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.test_holes import border_loops, volume
from tests.repair.test_multiface import assert_rebuilt, extruded, filled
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
