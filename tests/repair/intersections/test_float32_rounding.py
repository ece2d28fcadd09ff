"""Thin cut pieces stay uncrossed once the result is written as float32 STL.

Two tessellated spheres far from the origin (float32 steps of ~2.4e-4 at 3000) overlap at a
slight turn: the float64 union has no crossing faces, but rounding its thin cut pieces to
float32 folds some over their neighbours unless the rounding pass undoes it.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests import meshes
from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import assert_solid, crossing_face_pairs, reference, volume
from tests.repair.intersections.shapes import join, moved, rotation, tetrahedron
from worker.repair.finish.crossings import faces_cross
from worker.repair.finish.rounding import round_to_float32
from worker.repair.io.stl import read_stl
from worker.repair.pipeline import repair_file
from worker.repair.report import RepairReport
from worker.repair.topology.weld import weld_vertices

FAR = 3000.0
# (turn in degrees, axis of the turn, shift of the second sphere): overlaps whose float64 union
# rounds to crossing faces in float32 without the pass
OVERLAPS = [
    (3.7827345244279926, (0.04132598, -2.32503077, -0.21879166), (4.17449997, 5.7402897, 5.26341422)),
    (3.783449508934748, (0.41163054, 1.04251337, -0.12853466), (2.70262248, 5.45271569, 4.16584488)),
]


def _two_spheres(turn: float, axis: tuple[float, float, float], shift: tuple[float, float, float]):
    v, f = meshes.uv_sphere(24, 12, 10.0)
    a = (v + FAR, f)
    b = moved((v + FAR + np.asarray(shift), f), rotation(np.asarray(axis), turn))
    as_stored = [(x.astype(np.float32).astype(np.float64), y) for x, y in (a, b)]  # what an STL holds
    return as_stored


@pytest.fixture
def roundoff_tolerance(monkeypatch):
    """The union at float64 round-off, as for float64 input: at the float32 file's own resolution it
    cuts no pieces thin enough to cross once rounded (bench/README.md), and the pass has nothing to do."""
    from worker.repair.intersections import tolerances

    monkeypatch.setattr(tolerances, "RESOLUTION_STEPS", 0.0)


def _repair_written(tmp_path, solids) -> tuple[np.ndarray, np.ndarray, RepairReport]:
    v = np.vstack([s[0] for s in solids])
    f = np.vstack([solids[0][1], solids[1][1] + len(solids[0][0])])
    source, written = tmp_path / "in.stl", tmp_path / "out.stl"
    source.write_bytes(meshes.stl_bytes(v, f))
    report = repair_file(source, {"stl": written})
    read = read_stl(written.read_bytes())
    weld = weld_vertices(read.vertices, read.faces)
    return weld.vertices, weld.faces, report


@pytest.mark.parametrize("turn, axis, shift", OVERLAPS)
def test_repair_written_stl_of_overlapping_spheres_far_out_has_no_crossing_faces(tmp_path, turn, axis, shift,
                                                                                  roundoff_tolerance):
    solids = _two_spheres(turn, axis, shift)
    v, f, report = _repair_written(tmp_path, solids)
    assert_solid(v, f)
    assert len(crossing_pairs(v, f)) == 0
    assert crossing_face_pairs(v, f) == 0
    want = volume(*reference(solids, "union"))
    assert abs(volume(v, f) - want) <= 1e-4 * want
    assert report.intersections.float32_crossings_fixed > 0
    assert report.intersections.float32_crossings_left == 0



def test_more_crossings_than_the_fix_budget_are_left_and_reported(tmp_path, monkeypatch, roundoff_tolerance):
    from worker.repair.finish import rounding

    _, _, every = _repair_written(tmp_path, _two_spheres(*OVERLAPS[0]))
    monkeypatch.setattr(rounding, "ROUNDING_MAX_PAIRS", 0)
    monkeypatch.setattr(rounding, "CHECK_BLOCK", 8)
    _, _, report = _repair_written(tmp_path, _two_spheres(*OVERLAPS[0]))
    assert report.intersections.float32_crossings_fixed == 0
    assert report.intersections.float32_crossings_left > 0
    assert any("float32" in w and "cross" in w and "none mended" in w for w in report.warnings)
    # the search stops at the first block with a crossing: not every face is checked
    assert report.intersections.float32_faces_checked % 8 == 0
    assert report.intersections.float32_faces_checked < every.intersections.float32_faces_checked

def test_round_to_float32_of_float32_points_changes_nothing():
    v, f = meshes.uv_sphere(24, 12, 10.0)
    v = (v + FAR).astype(np.float32).astype(np.float64)
    rounded = round_to_float32(v, f)
    assert rounded.checked_faces == 0
    assert np.array_equal(rounded.faces, f) and np.array_equal(rounded.vertices, v)


_CROSSING_CASES = [
    # (vertices, faces, touching, expected)
    ([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, -1], [0.5, 0.5, 1], [3, 3, 0]], [[0, 1, 2], [3, 4, 5]], False, True),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], [[0, 1, 2], [0, 3, 4]], True, False),  # flat fan
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.3, 0]], [[0, 1, 2], [1, 0, 3]], True, True),  # folded onto it
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, -0.3, 0.1]], [[0, 1, 2], [1, 0, 3]], True, False),  # a crease
    ([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, -1], [0.6, 0.5, 1]], [[0, 1, 2], [0, 3, 4]], True, True),
]


@pytest.mark.parametrize("vertices, faces, touching, expected", _CROSSING_CASES)
def test_faces_cross_small_cases(vertices, faces, touching, expected):
    got = faces_cross(np.asarray(vertices, float), np.asarray(faces, np.int64), np.array([[0, 1]]), touching=touching)
    assert bool(got[0]) is expected


def test_no_rounding_fixes_when_the_union_gives_up_and_the_crossings_stay(tmp_path, monkeypatch):
    """A mesh kept with its crossing faces gets no float32 mending: it would mend nothing it keeps."""
    from worker.repair.intersections import budget

    v, f = meshes.uv_sphere(24, 12, 10.0)
    turned, _ = moved((v + 4.0, f), rotation(np.asarray([0.3, 1.0, 0.2]), 3.7))
    both_v, both_f = np.vstack([v, turned]) + FAR, np.vstack([f, f + len(v)])  # float64 points
    source = tmp_path / "in.obj"
    source.write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in both_v)
                      + "".join(f"f {i + 1} {j + 1} {k + 1}\n" for i, j, k in both_f))
    resolved = repair_file(source, {"stl": tmp_path / "resolved.stl"})
    monkeypatch.setattr(budget, "COPLANAR_PER_SEGMENT", float("inf"))
    monkeypatch.setattr(budget, "SEGMENTS_PER_FACE", 0.0)
    monkeypatch.setattr(budget, "SEGMENTS_FLOOR", 0)  # resolve gives up once it has found the crossings
    kept = repair_file(source, {"stl": tmp_path / "kept.stl"})
    assert resolved.intersections.faces_removed_interior > 0
    assert resolved.intersections.float32_faces_checked > 0  # float64 input: every rounded face is checked
    assert kept.intersections.faces_removed_interior == 0, kept.intersections.note
    assert kept.intersections.pairs_intersecting == resolved.intersections.pairs_intersecting > 0
    assert kept.intersections.float32_faces_checked == 0
    assert kept.intersections.float32_crossings_fixed == 0


def test_an_edge_within_a_rounding_of_a_face_keeps_both_ends_on_its_side():
    """A body's edge a quarter of a float32 step above another's sloping face (two solids pushed apart
    along their contact) crosses it once both ends round down; moving one end alone leaves the other
    under it, so both move."""
    # a step is 2**-12 here, and the slope's height at x = 2 and 7 lies 0.2 step past a float32 value
    step = float(np.spacing(np.float32(FAR)))
    below = [(FAR, FAR, FAR), (FAR + 10, FAR, FAR + 1), (FAR, FAR + 10, FAR), (FAR + 3, FAR + 3, FAR - 5)]
    on_slope = [(FAR + x, FAR + 2.5, FAR + x / 10 + step / 4) for x in (2.0, 7.0)]
    above = [*on_slope, (FAR + 4.5, FAR + 4, FAR + 3), (FAR + 4.5, FAR + 1, FAR + 3)]
    v, f = join(tetrahedron(np.array(below)), tetrahedron(np.array(above)))
    assert len(crossing_pairs(v, f)) == 0
    assert len(crossing_pairs(v.astype(np.float32).astype(np.float64), f)) > 0  # plain rounding crosses

    rounded = round_to_float32(v, f)

    assert rounded.left == 0 and rounded.rerounded == 2
    assert len(crossing_pairs(rounded.vertices, rounded.faces)) == 0
    assert np.array_equal(rounded.vertices, rounded.vertices.astype(np.float32).astype(np.float64))
    assert np.abs(rounded.vertices - v).max() <= step  # every corner within a step of its own


def test_the_fixer_stops_when_its_checks_are_spent_and_reports_the_pairs_left(monkeypatch):
    """The edge above a sloping face again, with no checks to spend: nothing is moved, and the
    crossing pairs are left and counted, not mended at any cost (an unseen CAD part spent 330 s of
    CPU on 124 pairs that stayed crossing either way)."""
    from worker.repair.finish import rounding_fixes

    step = float(np.spacing(np.float32(FAR)))
    below = [(FAR, FAR, FAR), (FAR + 10, FAR, FAR + 1), (FAR, FAR + 10, FAR), (FAR + 3, FAR + 3, FAR - 5)]
    on_slope = [(FAR + x, FAR + 2.5, FAR + x / 10 + step / 4) for x in (2.0, 7.0)]
    above = [*on_slope, (FAR + 4.5, FAR + 4, FAR + 3), (FAR + 4.5, FAR + 1, FAR + 3)]
    v, f = join(tetrahedron(np.array(below)), tetrahedron(np.array(above)))
    monkeypatch.setattr(rounding_fixes, "ROUNDING_CHECKS", 0)

    rounded = round_to_float32(v, f)

    assert rounded.crossings > 0 and rounded.left == rounded.crossings
    assert rounded.rerounded == 0 and rounded.collapsed == 0
    assert len(crossing_pairs(rounded.vertices, rounded.faces)) > 0


def _boxes_on_a_slab(count: int) -> tuple[np.ndarray, np.ndarray]:
    """A slab whose top is at a float32 value, and count small boxes resting 0.3 step above it, their
    bottoms strictly inside one triangle of the slab's top and their corners off the float32 grid:
    rounded, each bottom lies on the slab's top, and no other float32 point of its corners or edges
    lifts it clear (touching solids face to face, as on printer beds)."""
    step = float(np.spacing(np.float32(FAR)))
    cube_v, cube_f = meshes.cube(1.0)
    parts = [cube_v * [20, 20, 5] + [FAR, FAR, FAR - 5]]
    for i, (x, y) in enumerate([(4, 1), (7, 1), (10, 1)][:count]):
        box = cube_v * 2 + [FAR + x, FAR + y, FAR + 0.3 * step]
        box[:, :2] += (0.1 + 0.03 * i) * step
        parts.append(box)
    return np.vstack(parts), np.vstack([cube_f + 8 * i for i in range(len(parts))])


def test_crossings_no_placement_clears_cost_a_bounded_number_of_checks(monkeypatch):
    """Each pair the rounding cannot mend costs a few checks, not one per float32 placement of its
    corners and edges tried (up to 7 per corner, 49 per edge): every placement starts from the same
    mesh, so whether the pair still crosses there is found for all of them at once."""
    from worker.repair.finish import crossings, rounding_fixes

    calls = []

    def counted(*args, **kwargs):
        calls.append(len(args[2]))
        return faces_cross(*args, **kwargs)

    monkeypatch.setattr(rounding_fixes, "faces_cross", counted)
    monkeypatch.setattr(crossings, "faces_cross", counted)
    v, f = _boxes_on_a_slab(1)
    assert len(crossing_pairs(v, f)) == 0

    rounded = round_to_float32(v, f)

    assert rounded.crossings >= 8 and rounded.left == rounded.crossings and rounded.rerounded == 0
    step = float(np.spacing(np.float32(FAR)))
    assert np.abs(rounded.vertices - v).max() <= step
    assert np.array_equal(rounded.vertices, rounded.vertices.astype(np.float32).astype(np.float64))
    assert len(calls) <= 100 * rounded.crossings  # main: 3,706 calls for 10 pairs


def test_a_cut_vertex_no_bracket_clears_moves_a_few_steps_farther():
    """25 faces of prusa_extruder_idler_quads' union (float64, as handed to the rounding): a cut vertex
    2.3e-6 (0.6 float32 steps) off the input edge that its thin faces run along; every float32 point
    around it, and every pair for the ends of its edges, leaves a face through another, so main
    leaves 3 crossing pairs. A point up to ROUNDING_WIDE_STEPS farther out clears them."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parents[1] / "fixtures" / "rounding_wide_idler.json").read_text())
    v, f = np.array(data["vertices"]), np.array(data["faces"], np.int64)
    assert len(crossing_pairs(v, f)) == 0

    rounded = round_to_float32(v, f, distinct=True)

    assert rounded.crossings > 0 and rounded.left == 0
    assert len(crossing_pairs(rounded.vertices, rounded.faces)) == 0
    assert np.array_equal(rounded.vertices, rounded.vertices.astype(np.float32).astype(np.float64))
    step = float(np.spacing(np.float32(np.abs(v).max())))
    assert len(rounded.vertices) == len(v) and np.abs(rounded.vertices - v).max() <= 4 * step
