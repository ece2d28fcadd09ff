"""Classes of failure seen on the corpus's pipeline outputs, rebuilt from primitives.

Touching solids (an edge of four faces after a union), coincident duplicate shells, sheets with no
volume, folds of one shell at a tiny angle, slivers, pathological pair counts and internal errors:
resolve never raises, and its result is a valid solid or says it is not (closed=False, flagged),
in which case the pipeline keeps its input.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.repair.intersections.helpers import Mesh, assert_solid, crossing_face_pairs, reference, volume
from tests.repair.intersections.shapes import box, join, moved, rotation, uv_sphere
from worker.repair.intersections import IntersectionResult, arrangement, budget, engine, resolve_intersections
from worker.repair.intersections.geometry import solid_angles
from worker.repair.intersections.point_winding import winding_at_points
from worker.repair.intersections.tolerances import Tolerances


def edge_uses(f: np.ndarray) -> np.ndarray:
    e = np.sort(np.stack([f, np.roll(f, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


def assert_closed_or_flagged(r: IntersectionResult) -> None:
    """The contract the pipeline relies on."""
    if r.report.closed:
        assert_solid(r.vertices, r.faces)
        assert crossing_face_pairs(r.vertices, r.faces) == 0
    else:
        assert r.report.status == "flagged"
        assert r.report.flags


@pytest.mark.parametrize("other", [box((1, 1, 0), (2, 2, 1)), box((1, 1, 0.25), (2, 2, 0.75))],
                         ids=["whole_edge", "part_of_edge"])
def test_resolve_touching_cubes_along_an_edge_split_per_solid(other: Mesh) -> None:
    v, f = join(box(), other)
    r = resolve_intersections(v, f)
    assert r.report.closed and r.report.status == "done"
    assert (edge_uses(r.faces) == 2).all()  # each solid keeps its own copy of the touching edge
    assert r.report.note and "split" in r.report.note
    assert abs(volume(r.vertices, r.faces) - (1 + volume(*other))) < 1e-9
    # the copies coincide (the pipeline's separate stage pushes them apart)
    _, counts = np.unique(r.vertices[np.unique(r.faces)], axis=0, return_counts=True)
    assert (counts == 2).sum() == 2


@pytest.mark.parametrize("shift", [0.0, 1e-12], ids=["identical", "within_tolerance"])
def test_resolve_duplicate_coincident_shells_keep_one(shift: float) -> None:
    v, f = join(box(), moved(box(), shift=(shift, 0, 0)))
    r = resolve_intersections(v, f)
    assert_solid(r.vertices, r.faces)
    assert r.report.shells_out == 1
    assert abs(volume(r.vertices, r.faces) - 1.0) < 1e-9
    assert r.report.coplanar_patches_dropped > 0


def test_resolve_keeps_sheet_without_volume() -> None:
    """A double-sided triangle (two faces, zero volume) outside a cube: it encloses nothing, but
    dropping it would lose input surface, so it is kept as it is."""
    sheet_v = np.array([[3.0, 0, 0], [4, 0, 0], [3, 1, 0]])
    sheet_f = np.array([[0, 1, 2], [0, 2, 1]])
    v, f = join(box(), (sheet_v, sheet_f))
    r = resolve_intersections(v, f)
    assert len(r.faces) == len(f)
    assert r.report.faces_removed_interior == 0


def fold_box(angle_lift: float, overhang: float) -> Mesh:
    """A unit box whose top is a fan around a centre pulled past one edge and lifted slightly: the
    fan's triangles fold over each other at a tiny angle (a stitched crack's crossing chords)."""
    v, f = box()
    top = [4, 5, 6, 7]
    keep = [i for i, tri in enumerate(f.tolist()) if not set(tri) <= set(top)]
    c = len(v)
    v = np.vstack([v, [[1.0 + overhang, 0.5, 1.0 + angle_lift]]])
    fan = [[c, top[k], top[(k + 1) % 4]] for k in range(4)]
    return v, np.vstack([f[keep], np.array(fan, np.int64)])


@pytest.mark.parametrize("lift,overhang", [(1e-4, 0.05), (1e-7, 1e-3), (0.0, 0.2)])
def test_resolve_fold_at_tiny_angle_closed_or_flagged(lift: float, overhang: float) -> None:
    v, f = fold_box(lift, overhang)
    assert crossing_face_pairs(v, f) >= 0
    assert_closed_or_flagged(resolve_intersections(v, f))


@pytest.mark.parametrize("thickness", [1e-3, 1e-6, 1e-9])
def test_resolve_sliver_through_a_face_closed_or_flagged(thickness: float) -> None:
    """A tetrahedron thinner than any feature piercing a cube's top face."""
    t = np.array([[0.2, 0.2, 0.5], [0.8, 0.3, 0.5], [0.5, 0.8, 1.5], [0.5, 0.5 + thickness, 0.5]])
    tf = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], np.int64)
    if volume(t, tf) < 0:
        tf = tf[:, ::-1]
    v, f = join(box(), (t, tf))
    r = resolve_intersections(v, f)
    assert_closed_or_flagged(r)
    if r.report.closed:
        assert volume(r.vertices, r.faces) >= 1.0 - 1e-9


def test_resolve_gives_up_on_too_many_pairs(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(budget, "PAIRS_PER_FACE", 0)
    monkeypatch.setattr(budget, "PAIRS_FLOOR", 1)
    v, f = join(box(), moved(box(), rotation(np.array([1.0, 1, 0]), 20), (0.4, 0.3, 0.2)))
    r = resolve_intersections(v, f)
    assert not r.report.closed and r.report.status == "flagged"
    assert r.report.flags[0].kind == "not_resolved" and "not resolved" in (r.report.note or "")
    assert np.array_equal(r.faces, f) and np.array_equal(r.vertices, v)


def test_resolve_never_raises_returns_input(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise IndexError("boom")

    monkeypatch.setattr(arrangement, "cut_faces", broken)
    v, f = join(box(), moved(box(), shift=(0.5, 0.5, 0.5)))
    r = resolve_intersections(v, f)
    assert not r.report.closed and "IndexError: boom" in (r.report.note or "")
    assert np.array_equal(r.faces, f)
    with pytest.raises(ValueError):
        resolve_intersections(np.array([[np.nan, 0, 0]] * 3), np.array([[0, 1, 2]]))


def test_fast_winding_number_matches_exact_solid_angles() -> None:
    v, f = join(uv_sphere(1.0, (0, 0, 0), 24), uv_sphere(0.5, (1.2, 0, 0), 12))
    itri = v[f]
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.6, 2.0, (300, 3))
    solid = np.zeros(len(f), np.int64)
    base, _, _, _ = winding_at_points(q, np.tile([0.0, 0, 1], (len(q), 1)), np.zeros(len(q), np.int64), itri, solid, solid,
                          1, Tolerances.from_length(1e-9), [])
    exact = solid_angles(q, itri).sum(axis=1) / (4 * np.pi)
    assert np.abs(base[:, 0] - exact).max() < 0.05
    assert np.array_equal(np.round(base[:, 0]), np.round(exact))


def test_single_chord_fast_path_matches_general_cut() -> None:
    """Two spheres: most cut faces take the bulk single-chord path; the union is still exact."""
    from tests.repair.intersections.helpers import reference
    from worker.repair.intersections import boolean_meshes

    a, b = uv_sphere(1.0, (0, 0, 0), 20), uv_sphere(1.0, (0.7, 0.3, 0.2), 20)
    r = boolean_meshes([a, b], "union")
    assert_solid(r.vertices, r.faces)
    want = reference([a, b], "union")
    assert abs(volume(r.vertices, r.faces) - volume(*want)) < 1e-9 * volume(*want)


def _slender_fan(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n long thin triangles through one region in random directions: every pair's boxes overlap."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    side = np.cross(d, rng.normal(size=(n, 3)))
    side *= 1e-3 / np.linalg.norm(side, axis=1)[:, None]
    v = np.concatenate([-d, d, d + side]).reshape(3, n, 3).transpose(1, 0, 2).reshape(-1, 3)
    return v, np.arange(3 * n, dtype=np.int64).reshape(-1, 3)


def test_budget_gives_up_fast_on_a_pathological_input() -> None:
    v, f = _slender_fan(4000)  # about 8M candidate pairs, none of them adjacent
    t0 = time.perf_counter()
    r = resolve_intersections(v, f)
    assert time.perf_counter() - t0 < 3.0
    assert not r.report.closed and r.report.status == "flagged"
    # given up on at the first needles probed (each crossed by ~2,000 others: cut_probe.py), or at the
    # broad phase's candidate count
    note = r.report.note or ""
    assert r.report.flags[0].kind == "not_resolved"
    assert "candidate face pairs" in note or "segments in one face at least" in note
    assert np.array_equal(r.faces, f)


@pytest.mark.parametrize("what", ["faces", "coplanar pairs", "intersecting pairs", "cut work", "near field",
                                  "far field"])
def test_budget_each_limit_gives_up_with_its_reason(monkeypatch: pytest.MonkeyPatch, what: str) -> None:
    names = {"faces": ["MAX_FACES"], "coplanar pairs": ["SEGMENTS_PER_FACE", "SEGMENTS_FLOOR"],
             "intersecting pairs": ["SEGMENTS_PER_FACE", "SEGMENTS_FLOOR"],
             "cut work": ["CUT_WORK_PER_FACE", "CUT_WORK_FLOOR"], "near field": ["NEAR_PER_FACE", "NEAR_FLOOR"],
             "far field": ["FAR_PER_FACE", "FAR_FLOOR"]}[what]
    for name in names:
        monkeypatch.setattr(budget, name, 0)
    if what == "intersecting pairs":
        monkeypatch.setattr(budget, "COPLANAR_PER_SEGMENT", float("inf"))  # the flat neighbours pass
    v, f = join(box(), moved(box(), rotation(np.array([1.0, 1, 0]), 20), (0.4, 0.3, 0.2)))
    r = resolve_intersections(v, f)
    assert not r.report.closed and r.report.flags[0].kind == "not_resolved"
    assert "work budget: " in (r.report.note or "") and what in (r.report.note or "")


def test_budget_is_deterministic_and_records_its_counts() -> None:
    v, f = join(box(), moved(box(), rotation(np.array([1.0, 1, 0]), 20), (0.4, 0.3, 0.2)))
    used = []
    for _ in range(2):
        b = budget.WorkBudget(len(f))
        r = engine._resolve(v, f, None, b)
        assert r.report.closed
        used.append(b.used)
    assert used[0] == used[1] and {"faces", "pairs", "intersecting pairs", "winding-number near field"} <= set(used[0])


def _needle_box() -> Mesh:
    """The unit cube with a zero-area face along its top front edge (collinear corners, as stitching
    leaves them): the top triangle there is split at the edge's midpoint, the needle closes the gap."""
    v, f = box()
    v = np.vstack([v, [[0.5, 0.0, 1.0]]])
    rows = [list(x) for x in f.tolist() if list(x) != [4, 5, 6]] + [[4, 8, 6], [8, 5, 6], [4, 5, 8]]
    return v, np.array(rows, np.int64)


def test_resolve_cuts_a_zero_area_face_split_on_its_edges() -> None:
    # the other box crosses the needle's edges where they run together: its edge points merge and the
    # needle's boundary walks back over itself (no region for the loop triangulation: cut_failed before)
    other = moved(box((0.3, -0.3, 0.7), (1.3, 0.3, 1.3)), rotation(np.array([0.2, 0.3, 1.0]), 7))
    v, f = join(_needle_box(), other)
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert not [fl for fl in r.report.flags if fl.kind == "cut_failed"]
    assert abs(volume(r.vertices, r.faces) - volume(*reference([box(), other], "union"))) < 1e-9
    assert crossing_face_pairs(r.vertices, r.faces) == 0


def _coords_at(pts: dict[int, list[float]]) -> np.ndarray:
    """(max id + 1, 3) coordinates with each point of pts at its vertex id, zero elsewhere."""
    coords = np.zeros((max(pts) + 1, 3))
    for k, x in pts.items():
        coords[k] = x
    return coords


def test_cut_sliver_region_between_a_segment_and_an_edge() -> None:
    # a face of syn_s0_015_box_tjunction: a segment ends on the face's edge 1987-1956 and runs back to
    # corner 1987 through a point (5054) within tolerance of that edge: the region between them is a
    # sliver whose loop area rounds negative; it must still be triangulated (fanned), not taken for a hole
    from worker.repair.intersections.triangulate import _tri_areas, triangulate_face

    pts = {1956: [23.373811721801758, 107.96411895751953, 102.6596908569336],
           1987: [23.71230125427246, 107.01408386230469, 101.86473083496094],
           2102: [25.046281814575195, 106.84761047363281, 102.63168334960938],
           5045: [23.50920701871932, 107.58410652072727, 102.34170822677486],
           5048: [23.50920762272265, 107.5841048254843, 102.34170680824965],
           5054: [23.64495036599062, 107.20311899125159, 102.02291011923244]}
    coords = _coords_at(pts)
    edges = {(1956, 2102), (1956, 5045), (1987, 2102), (1987, 5048), (1987, 5054), (5045, 5048), (5048, 5054)}
    corners = [1987, 1956, 2102]
    flags: list = []
    tol = Tolerances.from_length(1.7792195558297796e-07)
    t = triangulate_face(coords, 779, corners, [coords[c] for c in corners], edges, tol, flags, (2, 0))
    assert t is not None and not [fl for fl in flags if fl.kind == "cut_failed"]
    xy = coords[:, [2, 0]]
    face = _tri_areas(xy, np.array([corners]))[0]
    assert abs(_tri_areas(xy, t).sum() - face) < tol.vertex * 4.0  # points within tolerance of the edge
    used = {tuple(sorted((int(a), int(b)))) for tri in t for a, b in zip(tri, np.roll(tri, -1), strict=True)}
    assert edges <= used


def test_cut_straight_run_of_points_between_two_regions() -> None:
    # a face of prusa_extruder_idler_quads: a fan of coplanar faces crosses it along one straight line
    # (3948, 3858, 3859, 3857, collinear within 1e-11) that bounds a region on either side; each region's
    # triangulation had needles along the run, the two sets sharing their edges (four triangles on an
    # edge inside one face, two of them the others reversed): each region flips its own needles away
    from worker.repair.intersections.geometry import edge_table
    from worker.repair.intersections.triangulate import _tri_areas, triangulate_face

    pts = {276: [46.8458251953125, 34.057674407958984, 10.393714904785156],
           2036: [56.11304473876953, 34.11515426635742, 8.548442840576172],
           2038: [56.045982360839844, 34.18605041503906, 8.484376907348633],
           3857: [56.05526362202044, 34.17264283635447, 8.497147140444222],
           3858: [56.055264129821175, 34.172642331046966, 8.497147591333274],
           3859: [56.05526388129605, 34.17264257834611, 8.497147370667816],
           3889: [46.84582637312024, 34.05767441526433, 10.3937146702622],
           3948: [56.0552643914241, 34.17264207081209, 8.49714782352632]}
    coords = _coords_at(pts)
    edges = {(276, 3889), (2036, 2038), (2036, 3889), (2036, 3948), (2038, 3857), (2038, 3889), (3857, 3859),
             (3858, 3859), (3858, 3948)}
    corners = [2036, 276, 2038]
    flags: list = []
    tol = Tolerances.from_length(5.300670516002587e-08)
    t = triangulate_face(coords, 4811, corners, [coords[c] for c in corners], edges, tol, flags, (0, 2))
    assert t is not None and not [fl for fl in flags if fl.kind == "cut_failed"]
    xy = coords[:, [0, 2]]
    area = _tri_areas(xy, t)
    assert (area > 0).all()  # no needle of either orientation
    perimeter = sum(np.linalg.norm(xy[a] - xy[b]) for a, b in zip(corners, np.roll(corners, -1), strict=True))
    assert abs(area.sum() - _tri_areas(xy, np.array([corners]))[0]) < tol.vertex * perimeter  # 3889: on an edge
    e, fe = edge_table(t)
    assert np.bincount(fe.ravel()).max() <= 2  # one triangulation of the face: no edge with three or more
    used = {tuple(sorted((int(a), int(b)))) for tri in t for a, b in zip(tri, np.roll(tri, -1), strict=True)}
    assert edges - {(276, 3889)} <= used  # 3889 lies on both edges at corner 276: 276-3889 bounds no region
