"""Hole filling (Barequet & Sharir §6.2): the DP against brute force, orientation, watertightness,
volumes of filled solids, the refined + faired patch (Liepa 2003) and large-hole splitting."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.meshes import cube, sphere_without_cap, uv_sphere
from worker.repair.holes.fill import fill_holes
from worker.repair.holes.triangulate import triangulate_polygon_min_weight

PAPER_WEIGHTS = (0.85, 0.05, 0.10)
RATIO_CAP = 1e6


# ---------------------------------------------------------------- meshes built in code


def border_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Follow the border half-edges (those without a twin): each loop runs as its edges do."""
    half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    present = set(map(tuple, half.tolist()))
    nxt = {a: b for a, b in present if (b, a) not in present}
    loops = []
    while nxt:
        start, b = nxt.popitem()
        loop = [start]
        while b != start:
            loop.append(b)
            b = nxt.pop(b)
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def assert_closed_consistent(faces: np.ndarray) -> None:
    """Every directed edge exactly once and its reverse exactly once: watertight, one winding."""
    n = int(faces.max()) + 1
    half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(half[:, 0] * n + half[:, 1])
    assert (key[1:] != key[:-1]).all(), "a directed edge is used twice (inconsistent winding or non-manifold)"
    rev = half[:, 1] * n + half[:, 0]
    j = np.minimum(np.searchsorted(key, rev), len(key) - 1)
    missing = int((key[j] != rev).sum())
    assert missing == 0, f"{missing} border edges left"


def volume(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def weight(p: np.ndarray, tri, w=PAPER_WEIGHTS) -> float:
    a, b, c = (p[i] for i in tri)
    edges = [np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
    longest, shortest = max(edges), min(edges)
    ratio = longest / shortest if shortest > longest / RATIO_CAP else RATIO_CAP
    return w[0] * area + w[1] * sum(edges) + w[2] * ratio


def all_triangulations(i: int, k: int):
    if k - i < 2:
        yield []
        return
    for m in range(i + 1, k):
        for left in all_triangulations(i, m):
            for right in all_triangulations(m, k):
                yield [*left, (i, m, k), *right]


def assert_is_triangulation(tris: np.ndarray, n: int) -> None:
    assert tris.shape == (n - 2, 3)
    e = np.sort(tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    side = (uniq[:, 1] - uniq[:, 0] == 1) | ((uniq[:, 0] == 0) & (uniq[:, 1] == n - 1))
    assert side.sum() == n and (counts[side] == 1).all()
    assert (counts[~side] == 2).all()


# ---------------------------------------------------------------- the DP


coords = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(3, 8).flatmap(lambda n: st.lists(st.tuples(coords, coords, coords), min_size=n, max_size=n))
)
def test_triangulate_polygon_min_weight_matches_brute_force(points):
    p = np.array(points, dtype=np.float64)
    n = len(p)
    tris = triangulate_polygon_min_weight(p, PAPER_WEIGHTS)
    assert_is_triangulation(tris, n)
    assert (tris[:, 0] < tris[:, 1]).all() and (tris[:, 1] < tris[:, 2]).all()
    got = sum(weight(p, t) for t in tris)
    best = min(sum(weight(p, t) for t in tr) for tr in all_triangulations(0, n - 1))
    assert abs(got - best) <= 1e-9 * max(1.0, best)


def test_triangulate_polygon_min_weight_random_nonplanar_brute_force():
    rng = np.random.default_rng(7)
    for n in range(4, 9):
        for _ in range(5):
            p = rng.normal(size=(n, 3))
            got = sum(weight(p, t) for t in triangulate_polygon_min_weight(p, PAPER_WEIGHTS))
            best = min(sum(weight(p, t) for t in tr) for tr in all_triangulations(0, n - 1))
            assert abs(got - best) <= 1e-9 * best


@settings(max_examples=60, deadline=None)
@given(st.integers(4, 8), st.integers(0, 2**31), st.floats(0.1, 0.9))
def test_triangulate_polygon_min_weight_forbidden_chords_match_brute_force(n, seed, density):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    pairs = [(i, k) for i in range(n) for k in range(i + 2, n) if (i, k) != (0, n - 1)]
    forbidden = np.array([pq for pq in pairs if rng.random() < density], dtype=np.int64).reshape(-1, 2)
    bad = set(map(tuple, forbidden.tolist()))

    def clashes(tris):
        return sum((i, k) in bad for t in tris for i, k in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2])))

    tris = triangulate_polygon_min_weight(p, PAPER_WEIGHTS, forbidden=forbidden)
    assert_is_triangulation(tris, n)
    got = (clashes(tris.tolist()), sum(weight(p, t) for t in tris))
    best = min((clashes(tr), sum(weight(p, t) for t in tr)) for tr in all_triangulations(0, n - 1))
    assert got[0] == best[0]
    assert abs(got[1] - best[1]) <= 1e-9 * best[1]


@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), PAPER_WEIGHTS])
def test_triangulate_polygon_min_weight_planar_convex_area(weights):
    rng = np.random.default_rng(3)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 30))
    flat = np.c_[3 * np.cos(ang), 1.5 * np.sin(ang)]
    shoelace = 0.5 * abs(
        np.dot(flat[:, 0], np.roll(flat[:, 1], -1)) - np.dot(flat[:, 1], np.roll(flat[:, 0], -1))
    )
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # the plane, rotated into space
    p = np.c_[flat, np.zeros(len(flat))] @ q.T + [5.0, -2.0, 1.0]
    tris = triangulate_polygon_min_weight(p, weights)
    assert_is_triangulation(tris, len(p))
    t = p[tris]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    assert area == pytest.approx(shoelace, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(4, 9), st.integers(0, 8), st.integers(0, 2**31))
def test_triangulate_polygon_min_weight_invariant_under_rotation_and_rigid_motion(n, shift, seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = np.roll(p, shift % n, axis=0) @ q.T + rng.normal(size=3)
    w0 = sum(weight(p, t) for t in triangulate_polygon_min_weight(p))
    w1 = sum(weight(moved, t) for t in triangulate_polygon_min_weight(moved))
    assert w1 == pytest.approx(w0, rel=1e-9)


def test_triangulate_polygon_min_weight_small_and_degenerate():
    assert triangulate_polygon_min_weight(np.zeros((2, 3))).shape == (0, 3)
    assert triangulate_polygon_min_weight(np.eye(3)).tolist() == [[0, 1, 2]]
    # coincident points: zero-length edges, the ratio is capped, the result is still a triangulation
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    assert_is_triangulation(triangulate_polygon_min_weight(p), 5)


def test_triangulate_polygon_min_weight_400_vertices():
    # timing is the benchmark's (bench/), not the test's
    ang = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    p = np.c_[np.cos(ang), np.sin(ang), 0.2 * np.sin(3 * ang)]
    assert_is_triangulation(triangulate_polygon_min_weight(p), 400)


# ---------------------------------------------------------------- fill_holes


def test_fill_holes_cube_missing_face():
    v, f = cube(1.0)
    assert volume(v, f) == pytest.approx(1.0)
    top = (v[f][:, :, 2] == 1.0).all(axis=1)
    open_f = f[~top]
    loops = border_loops(open_f)
    assert [len(lp) for lp in loops] == [4]
    v_in, f_in = v.copy(), open_f.copy()

    r = fill_holes(v, open_f, loops)

    assert np.array_equal(v, v_in) and np.array_equal(open_f, f_in)  # inputs not mutated
    assert np.array_equal(r.vertices[: len(v)], v) and np.array_equal(r.faces[: len(open_f)], open_f)
    assert r.faces.dtype == np.int64 and r.vertices.dtype == np.float64
    assert len(r.faces) == 12 and r.hole_face.tolist() == [0, 0]
    assert_closed_consistent(r.faces)
    assert abs(volume(r.vertices, r.faces) - 1.0) < 1e-9
    (rep,) = r.reports
    assert (rep.id, rep.vertices, rep.triangles_added, rep.vertices_added, rep.method) == (0, 4, 2, 0, "dp")
    assert rep.perimeter == pytest.approx(4.0) and rep.fill_area == pytest.approx(1.0)
    assert rep.centroid == pytest.approx((0.5, 0.5, 1.0))
    assert rep.bbox_min == pytest.approx((0.0, 0.0, 1.0)) and rep.bbox_max == pytest.approx((1.0, 1.0, 1.0))


@pytest.mark.parametrize("fair_min_vertices", [24, 10**6])
def test_fill_holes_sphere_perforated_poles(fair_min_vertices):
    v, f = uv_sphere(32, 16, radius=1.0)
    intact = volume(v, f)
    poles = (f == 0).any(axis=1) | (f == len(v) - 1).any(axis=1)
    loops = border_loops(f[~poles])
    assert sorted(len(lp) for lp in loops) == [32, 32]

    r = fill_holes(v, f[~poles], loops, fair_min_vertices=fair_min_vertices)

    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(intact, rel=0.01)
    assert sorted(np.bincount(r.hole_face).tolist()) == sorted(rep.triangles_added for rep in r.reports)
    faired = fair_min_vertices <= 32
    for rep in r.reports:
        # the loop and its outer ring lie on the unit sphere, the faces around it tessellate it
        assert rep.method == ("dp_refined_sphere" if faired else "dp")
        assert rep.vertices == 32 and (rep.vertices_added > 0) == faired
        assert rep.triangles_added == 30 + 2 * rep.vertices_added  # Euler: disc with 32 border vertices
    assert len(r.vertices) == len(v) + sum(rep.vertices_added for rep in r.reports)
    if faired:  # the patch bulges like the sphere: less volume lost than the flat cone-less fill
        flat = fill_holes(v, f[~poles], loops, fair_min_vertices=10**6)
        assert abs(volume(r.vertices, r.faces) - intact) < abs(volume(flat.vertices, flat.faces) - intact)


def _patch_distance(r, n_faces_in: int) -> float:
    """Area-weighted mean distance of the fill triangles' centroids to the unit sphere."""
    t = r.vertices[r.faces[n_faces_in:]]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    dist = np.abs(np.linalg.norm(t.mean(axis=1), axis=1) - 1.0)
    return float((dist * area).sum() / area.sum())


# surface fits skip loops that must be split for the DP
@pytest.mark.parametrize(
    "n_lon, n_lat, max_dp, method",
    [(240, 60, 400, "dp_refined_sphere"), (2000, 12, 200, "dp_refined_faired")],
)
def test_fill_holes_large_cap_refined_follows_sphere(n_lon, n_lat, max_dp, method):
    v, f = sphere_without_cap(n_lon, n_lat)
    loops = border_loops(f)
    assert [len(lp) for lp in loops] == [n_lon]
    z_loop = float(v[loops[0], 2].max())
    r_loop = float(np.linalg.norm(v[loops[0], :2], axis=1).max())

    faired = fill_holes(v, f, loops, max_dp_vertices=max_dp)
    flat = fill_holes(v, f, loops, max_dp_vertices=max_dp, fair_min_vertices=10**9)

    (rep,) = faired.reports
    assert rep.method == method and rep.vertices_added > n_lon
    assert len(faired.vertices) == len(v) + rep.vertices_added
    assert rep.triangles_added == n_lon - 2 + 2 * rep.vertices_added
    assert flat.reports[0].method == ("dp_split" if n_lon > max_dp else "dp")
    for res in (faired, flat):
        assert_closed_consistent(res.faces)
        assert np.array_equal(res.vertices[: len(v)], v) and np.array_equal(res.faces[: len(f)], f)
    new = faired.vertices[len(v) :]
    # stays in the hole's region: inside the sphere's box, above the cut, inside the loop's cylinder
    assert (np.abs(new) <= 1.0).all()
    assert (new[:, 2] >= z_loop - 1e-9).all()
    assert (np.linalg.norm(new[:, :2], axis=1) <= r_loop + 1e-9).all()
    d_faired, d_flat = _patch_distance(faired, len(f)), _patch_distance(flat, len(f))
    assert d_faired < 0.5 * d_flat
    mean_new = float(np.abs(np.linalg.norm(new, axis=1) - 1.0).mean())
    assert mean_new < d_flat
    if method == "dp_refined_sphere":
        assert np.abs(np.linalg.norm(new, axis=1) - 1.0).max() < 1e-9
    assert abs(volume(faired.vertices, faired.faces) - 4 / 3 * np.pi) < abs(
        volume(flat.vertices, flat.faces) - 4 / 3 * np.pi
    )


def test_fill_holes_split_large_hole_without_fairing():
    v, f = sphere_without_cap(1000, 8)
    loops = border_loops(f)
    r = fill_holes(v, f, loops, max_dp_vertices=100, fair_min_vertices=10**9)
    (rep,) = r.reports
    assert rep.method == "dp_split" and rep.triangles_added == 998 and rep.vertices_added == 0
    assert "16 pieces" in rep.note
    assert_closed_consistent(r.faces)
    # the fill is flat (the loop is planar): its area is the loop polygon's
    n = 1000
    polygon_area = 0.5 * n * np.sin(2 * np.pi / n) * float(np.linalg.norm(v[loops[0][0], :2])) ** 2
    assert rep.fill_area == pytest.approx(polygon_area, rel=1e-9)


@pytest.mark.slow
def test_fill_holes_5000_vertex_hole_completes():
    v, f = sphere_without_cap(5000, 6)
    loops = border_loops(f)
    assert len(loops[0]) == 5000
    r = fill_holes(v, f, loops)
    (rep,) = r.reports
    assert_closed_consistent(r.faces)
    assert rep.method == "dp_refined_faired" and "split into 16 pieces" in rep.note


def test_fill_holes_avoids_existing_chord():
    # Two faces bent along the diagonal 0-2; their border is the rhombus 0-1-2-3. The rhombus'
    # short diagonal 0-2 is the cheaper chord but is already an edge: the fill must use 1-3.
    v = np.array([[0, 0, 0], [1, -2, 0.5], [2, 0, 0], [1, 2, 0.5]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    loops = border_loops(f)
    assert triangulate_polygon_min_weight(v[loops[0]]).shape == (2, 3)
    unconstrained = loops[0][triangulate_polygon_min_weight(v[loops[0]])]
    assert {0, 2} <= set(np.intersect1d(unconstrained[0], unconstrained[1]).tolist())  # would reuse 0-2
    r = fill_holes(v, f, loops)
    assert_closed_consistent(r.faces)  # a tetrahedron
    tet = abs(np.linalg.det(v[1:] - v[0])) / 6
    assert abs(volume(r.vertices, r.faces)) == pytest.approx(tet)
    assert r.reports[0].note is None


@pytest.mark.parametrize("seed", [0, 1, 3, 4, 9, 11])
def test_fill_holes_jagged_caps_closed(seed):
    """Caps cut by face centroids leave ragged borders: faces poking into the hole make many
    loop chords existing edges, which the fill must not reuse."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=4)
    v, f = np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(4, 3))
    centres /= np.linalg.norm(centres, axis=1)[:, None]
    radii = rng.uniform(0.05, 0.5, 4)
    centroid = v[f].mean(axis=1)
    drop = (np.linalg.norm(centroid[:, None, :] - centres[None], axis=2) < radii).any(axis=1)
    loops = border_loops(f[~drop])
    r = fill_holes(v, f[~drop], loops)
    assert_closed_consistent(r.faces)
    assert all(rep.note is None or "duplicate" not in rep.note for rep in r.reports)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=0.005)
    assert (np.linalg.norm(r.vertices[len(v) :], axis=1) <= 1.002).all()  # no excursion past the surface


def test_fill_holes_degenerate_loops():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    no_faces = np.empty((0, 3), dtype=np.int64)
    loops = [np.array([0, 1]), np.array([0, 1, 2, 0, 3, 4]), np.array([1, 1, 2, 3]), np.array([2, 1, 3])]
    r = fill_holes(v, no_faces, loops)
    doubled, figure_eight, repeated, triangle = r.reports
    assert doubled.method == "degenerate" and doubled.triangles_added == 0
    assert figure_eight.method == "degenerate" and figure_eight.triangles_added == 2
    assert "2 simple cycles" in figure_eight.note
    assert repeated.method == "dp" and repeated.vertices == 3 and repeated.triangles_added == 1
    assert triangle.method == "dp" and r.faces[r.hole_face == 3].tolist() == [[3, 1, 2]]
    # every fill runs against its loop: loop edge a→b appears as b→a in that hole's triangles
    for hole, loop in ((1, [0, 1, 2, 0, 3, 4]), (3, [2, 1, 3])):
        half = set(map(tuple, r.faces[r.hole_face == hole][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).tolist()))
        assert all((b, a) in half for a, b in zip(loop, loop[1:] + loop[:1], strict=True))


def test_fill_holes_rejects_bad_loop_index():
    from worker.repair.errors import InvalidMeshError

    with pytest.raises(InvalidMeshError):
        fill_holes(np.zeros((3, 3)), np.empty((0, 3), dtype=np.int64), [np.array([0, 1, 5])])


# ---------------------------------------------------------------- holes on analytic surfaces (CAD)


def revolved_solid(radii, heights, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed outward solid of revolution about z: rows of n vertices at (radii[i], heights[i]),
    the ends closed by fans to their centres (vertices -2: bottom, -1: top)."""
    radii, heights = np.asarray(radii, float), np.asarray(heights, float)
    phi = 2 * np.pi * np.arange(n) / n
    rows = len(radii)
    ring = np.stack([radii[:, None] * np.cos(phi), radii[:, None] * np.sin(phi)], -1)  # (rows, n, 2)
    side = np.concatenate([ring, np.broadcast_to(heights[:, None, None], (rows, n, 1))], -1).reshape(-1, 3)
    v = np.concatenate([side, [[0, 0, heights[0]], [0, 0, heights[-1]]]])
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(n), indexing="ij")
    a, b, c, d = i * n + j, i * n + (j + 1) % n, (i + 1) * n + (j + 1) % n, (i + 1) * n + j
    lateral = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    k = np.arange(n)
    bottom = np.stack([np.full(n, len(side)), (k + 1) % n, k], 1)
    top = np.stack([np.full(n, len(side) + 1), (rows - 1) * n + k, (rows - 1) * n + (k + 1) % n], 1)
    return v, np.concatenate([lateral, bottom, top]).astype(np.int64)


def lateral_window(v: np.ndarray, f: np.ndarray, angles: tuple[float, float], rows: tuple[float, float]):
    """The faces of ``f`` left after dropping the lateral faces whose centroid lies within the
    angle range (degrees) and the height range."""
    c = v[f].mean(axis=1)
    angle = np.degrees(np.arctan2(c[:, 1], c[:, 0])) % 360
    lateral = ~(f >= len(v) - 2).any(axis=1)
    drop = lateral & (angle > angles[0]) & (angle < angles[1]) & (c[:, 2] > rows[0]) & (c[:, 2] < rows[1])
    return f[~drop]


def _without_surface_fits(monkeypatch):
    import worker.repair.holes.fill as fill

    monkeypatch.setattr(fill, "fill_on_surface", lambda *args, **kwargs: None)
    monkeypatch.setattr(fill, "fill_across_faces", lambda *args, **kwargs: None)


def test_fill_holes_cylinder_window_lies_on_the_cylinder(monkeypatch):
    # A capped cylinder (r = 7.5) whose curved face is cut away over 150° and the whole height:
    # the loop runs along both cap circles (sharp 90° edges) and down two rulings, as the slot
    # end of a CAD part whose Cylinder face was dropped.
    heights = np.linspace(0.0, 15.0, 5)
    v, f = revolved_solid(np.full(5, 7.5), heights, 24)
    intact = volume(v, f)
    kept = lateral_window(v, f, (20.0, 170.0), (-1.0, 16.0))
    loops = border_loops(kept)
    assert len(loops) == 1

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_cylinder" and "radius 7.5" in rep.note
    assert rep.vertices_added > 0 and rep.triangles_added == len(loops[0]) - 2 + 2 * rep.vertices_added
    assert_closed_consistent(r.faces)
    new = r.vertices[len(v) :]
    assert np.abs(np.hypot(new[:, 0], new[:, 1]) - 7.5).max() < 1e-9
    assert (new[:, 2] > -1e-9).all() and (new[:, 2] < 15 + 1e-9).all()
    # between the intact 24-gon prism and the true cylinder over the window's share (150°)
    cylinder = np.pi * 7.5**2 * 15.0
    filled = volume(r.vertices, r.faces)
    assert intact - 1e-9 < filled < intact + 150 / 360 * (cylinder - intact)
    err = filled - intact
    flat = fill_holes(v, kept, loops, fair_min_vertices=10**9)
    _without_surface_fits(monkeypatch)
    faired = fill_holes(v, kept, loops, fair_min_vertices=12)
    assert faired.reports[0].method == "dp_refined_faired"
    for other in (flat, faired):
        assert 10 * err < abs(volume(other.vertices, other.faces) - intact)


def test_fill_holes_cone_window_lies_on_the_cone():
    heights = np.linspace(0.0, 10.0, 6)
    radii = 8.0 - 0.4 * heights  # apex at z = 20, half-angle atan(0.4)
    v, f = revolved_solid(radii, heights, 32)
    kept = lateral_window(v, f, (-1.0, 100.0), (1.0, 9.0))
    loops = border_loops(kept)

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_cone" and "half-angle 21.8°" in rep.note
    assert_closed_consistent(r.faces)
    new = r.vertices[len(v) :]
    assert len(new) > 0
    assert np.abs(np.hypot(new[:, 0], new[:, 1]) - (8.0 - 0.4 * new[:, 2])).max() < 1e-9


def test_fill_holes_planar_hole_gets_flat_patch(monkeypatch):
    # The top of a 32-gon prism dropped: a planar loop whose neighbours meet it at 90°. Fairing
    # takes the walls' slope and domes; the surface through the loop is its plane. (32 > the
    # SMALL_PLANAR_MAX_VERTICES filled unrefined in bulk: see the many-small-holes tests.)
    v, f = revolved_solid(np.full(3, 5.0), [0.0, 2.0, 4.0], 32)
    kept = f[~(f == len(v) - 1).any(axis=1)]
    loops = border_loops(kept)

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_plane" and rep.vertices_added > 0
    assert_closed_consistent(r.faces)
    assert np.abs(r.vertices[len(v) :, 2] - 4.0).max() < 1e-12
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-12)
    _without_surface_fits(monkeypatch)
    faired = fill_holes(v, kept, loops, fair_min_vertices=12)
    assert faired.vertices[len(v) :, 2].max() > 4.0 + 0.1  # what the plane fit avoids


def test_fill_holes_loop_on_no_simple_surface_is_faired():
    # a sphere with bumps: the loop and its surroundings fit no plane, sphere, cylinder or cone
    v, f = uv_sphere(48, 24, radius=1.0)
    lat = np.arccos(np.clip(v[:, 2], -1, 1))
    lon = np.arctan2(v[:, 1], v[:, 0])
    v = v * (1.0 + 0.05 * np.cos(3 * lon) * np.sin(2 * lat))[:, None]
    loops = border_loops(f[v[f][:, :, 2].max(axis=1) < 0.8])

    r = fill_holes(v, f[v[f][:, :, 2].max(axis=1) < 0.8], loops, fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_faired" and rep.vertices_added > 0
    assert_closed_consistent(r.faces)


@pytest.mark.parametrize(
    "radii, kind", [(np.full(4, 6.0), "dp_refined_cylinder"), (np.linspace(8.0, 4.0, 4), "dp_refined_cone")]
)
def test_fill_holes_whole_curved_face_dropped_becomes_a_band(radii, kind):
    # the whole curved face of a capped cylinder (or cone frustum) dropped: two loops, the caps'
    # rims, that only a band between them closes into the solid (caps over each would not)
    v, f = revolved_solid(radii, np.linspace(0.0, 12.0, 4), 24)
    lateral = ~(f >= len(v) - 2).any(axis=1)
    loops = border_loops(f[~lateral])
    assert sorted(len(lp) for lp in loops) == [24, 24]

    r = fill_holes(v, f[~lateral], loops, fair_min_vertices=12)

    first, second = r.reports
    assert first.method == second.method == kind
    assert "band of a" in first.note and "filled with its partner" in second.note
    assert second.triangles_added == 0 and set(np.unique(r.hole_face).tolist()) == {first.id}
    assert r.filled_with.tolist() == [first.id, first.id]
    assert first.triangles_added == 2 * 24 + 2 * first.vertices_added  # an annulus: χ = 0
    assert_closed_consistent(r.faces)
    new = r.vertices[len(v) :]
    assert np.abs(np.hypot(new[:, 0], new[:, 1]) - np.interp(new[:, 2], [0, 12], radii[[0, -1]])).max() < 1e-9
    assert volume(r.vertices, r.faces) >= volume(v, f) - 1e-9


def test_fill_holes_long_through_hole_whose_wall_was_dropped_becomes_a_band():
    # a 3 mm bolt hole through a 60 mm block, its wall dropped: the rims are 14 loop sizes apart
    # (past the old bound of 10), and two lids instead of the band would fill the hole in
    import manifold3d

    block = manifold3d.Manifold.cube([20.0, 20.0, 60.0])
    hole = manifold3d.Manifold.cylinder(62.0, 1.5, 1.5, 12).translate([10.0, 10.0, -1.0])
    mesh = (block - hole).to_mesh()
    v, f = np.asarray(mesh.vert_properties, float)[:, :3], np.asarray(mesh.tri_verts, np.int64)
    on_wall = np.abs(np.hypot(v[:, 0] - 10.0, v[:, 1] - 10.0) - 1.5) < 1e-6
    kept = f[~on_wall[f].all(axis=1)]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [12, 12]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_cylinder"] * 2
    assert_closed_consistent(r.faces)
    edges = np.unique(np.sort(r.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    assert len(np.unique(r.faces)) - len(edges) + len(r.faces) == 0  # genus 1: the hole is still there
    hole_volume = 24000.0 - volume(v, f)  # the 12-gon prism's
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), abs=0.25 * hole_volume)  # lids: +100%


def test_fill_holes_opposite_holes_in_a_sphere_are_capped_not_tunnelled():
    # the polar caps of a UV sphere: two equal coaxial circles that lie on one cylinder, but the
    # faces around each continue the sphere: each gets its own cap
    v, f = uv_sphere(32, 16, radius=1.0)
    poles = (f == 0).any(axis=1) | (f == len(v) - 1).any(axis=1) | (v[f][:, :, 2].max(axis=1) > 0.9)
    poles |= v[f][:, :, 2].min(axis=1) < -0.9
    loops = border_loops(f[~poles])
    r = fill_holes(v, f[~poles], loops, fair_min_vertices=12)
    assert [rep.method for rep in r.reports] == ["dp_refined_sphere"] * 2
    assert all(rep.triangles_added > 0 for rep in r.reports)
    assert_closed_consistent(r.faces)


def test_fill_holes_planar_face_with_an_inner_loop_is_filled_as_one_annulus():
    # a 20-gon prism whose top is an annulus (r 5 → 2) around a disc: the annulus dropped leaves
    # two coplanar loops running opposite ways; one flat patch between them closes the prism
    # (separate flat fills would cover the disc twice)
    v, f = revolved_solid([5.0, 5.0, 2.0], [0.0, 4.0, 4.0], 20)
    annulus = (np.abs(v[f][:, :, 2] - 4.0).max(axis=1) < 1e-12) & ~(f == len(v) - 1).any(axis=1)
    loops = border_loops(f[~annulus])
    assert sorted(len(lp) for lp in loops) == [20, 20]

    r = fill_holes(v, f[~annulus], loops, fair_min_vertices=12)

    outer, inner = sorted(r.reports, key=lambda rep: -rep.triangles_added)
    assert outer.method == inner.method == "dp_refined_plane"
    assert "1 inner loop" in outer.note and "filled with its outer loop" in inner.note
    assert inner.triangles_added == 0 and outer.triangles_added == 2 * 20 + 2 * outer.vertices_added
    assert_closed_consistent(r.faces)
    assert np.abs(r.vertices[len(v) :, 2] - 4.0).max() < 1e-12
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-12)


def washer(n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A closed outward washer: radius 5 outside, a through-hole of radius 2, height 4; the
    profile (5, 0) → (5, 4) → (2, 4) → (2, 0) revolved in n steps (row 2 → 3 is the hole)."""
    radii, heights = np.array([5.0, 5.0, 2.0, 2.0]), np.array([0.0, 4.0, 4.0, 0.0])
    phi = 2 * np.pi * np.arange(n) / n
    v = np.concatenate(
        [
            np.stack([r * np.cos(phi), r * np.sin(phi), np.full(n, h)], 1)
            for r, h in zip(radii, heights, strict=True)
        ]
    )
    i, j = np.meshgrid(np.arange(4), np.arange(n), indexing="ij")
    a, b, c, d = i * n + j, i * n + (j + 1) % n, (i + 1) % 4 * n + (j + 1) % n, (i + 1) % 4 * n + j
    return v, np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def test_fill_holes_dropped_through_hole_wall_keeps_the_hole():
    v, f = washer()
    wall = np.arange(len(f)) % (4 * 24) // 24 == 2  # faces of profile segment 2 → 3
    loops = border_loops(f[~wall])
    assert sorted(len(lp) for lp in loops) == [24, 24]

    r = fill_holes(v, f[~wall], loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_cylinder"] * 2
    assert_closed_consistent(r.faces)
    n_edges = len(np.unique(np.sort(r.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0))
    assert len(r.vertices) - n_edges + len(r.faces) == 0  # genus 1: the through-hole is still there
    new = r.vertices[len(v) :]
    assert np.abs(np.hypot(new[:, 0], new[:, 1]) - 2.0).max() < 1e-9


def test_repair_arrays_reports_the_cylinder_patch():
    from worker.repair.params import RepairParams
    from worker.repair.pipeline import repair_arrays
    from worker.repair.report import InputReport

    v, f = revolved_solid(np.full(5, 7.5), np.linspace(0.0, 15.0, 5), 24)
    kept = lateral_window(v, f, (20.0, 170.0), (-1.0, 16.0))
    out = repair_arrays(v, kept, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired" and out.report.verification.manifold3d_ok
    (hole,) = [h for h in out.report.holes if h.triangles_added > 0]
    assert hole.method == "dp_refined_cylinder"
    new = out.vertices[np.abs(np.hypot(out.vertices[:, 0], out.vertices[:, 1]) - 7.5) > 1e-3]
    assert len(new) == 2  # only the caps' centres are off the cylinder (float32 output)


def test_fill_holes_spike_of_a_loop_is_closed_with_zero_area():
    # a square loop of 16 vertices with a spike: out from corner 4 to a point q and back to a
    # second vertex at corner 4's place (an unstitched crack ending in the hole)
    side = np.linspace(0.0, 4.0, 5)[:-1]
    ring = np.concatenate(
        [np.stack([side, np.zeros(4)], 1), np.stack([np.full(4, 4.0), side], 1)]
        + [np.stack([4.0 - side, np.full(4, 4.0)], 1), np.stack([np.zeros(4), 4.0 - side], 1)]
    )
    v = np.concatenate([np.column_stack([ring, np.zeros(16)]), [[5.0, 0.5, 0.0], [4.0, 0.0, 0.0]]])
    loop = np.array([0, 1, 2, 3, 4, 16, 17, *range(5, 16)])  # 4 → q → copy of 4 → 5 …

    r = fill_holes(v, np.empty((0, 3), dtype=np.int64), [loop], fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "dp_refined_plane" and "1 zero-area triangle" in rep.note
    half = r.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).tolist()
    loop_edges = set(zip(loop.tolist(), np.roll(loop, -1).tolist(), strict=True))
    assert len(set(map(tuple, half))) == len(half)  # one winding, no edge used twice the same way
    assert all((b, a) in loop_edges or [b, a] in half for a, b in half)  # a disc bounded by the loop
    assert all([b, a] in half for a, b in loop_edges)
    assert rep.fill_area == pytest.approx(16.0, rel=1e-9)  # the spike adds no area


def test_fill_holes_jittered_planar_loop_is_faired_not_flat():
    # a sphere's polar cap cut off, its vertices jittered by ~1e-3 of the loop: not a CAD
    # tessellation (those lie on their surfaces to ~1e-6), so no plane is fitted and the hole
    # is faired into a dome
    v, f = sphere_without_cap(48, 24)
    v = v + 1e-3 * np.random.default_rng(5).uniform(-1, 1, v.shape)
    loops = border_loops(f)
    r = fill_holes(v, f, loops, fair_min_vertices=12)
    (rep,) = r.reports
    assert rep.method == "dp_refined_faired"
    assert r.vertices[len(v) :, 2].max() > v[loops[0], 2].max() + 0.1  # a dome, not a lid


def _prisms_on_a_box(count: int, sides: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A 100 mm box and ``count`` open-bottomed prisms of ``sides`` sides standing just above
    its top in a grid (a build's supports): as many small planar holes, each a prism's end."""
    v, f = cube(100.0)
    parts_v, parts_f, offset = [v], [f], len(v)
    pv, pf = revolved_solid(np.full(3, 1.5), [0.0, 2.5, 5.0], sides)
    pf = pf[~(pf == len(pv) - 2).any(axis=1)]  # the bottom fan dropped: open bottom
    side = int(np.ceil(np.sqrt(count)))
    for k in range(count):
        x, y = 5.0 + 90.0 * (k % side) / side, 5.0 + 90.0 * (k // side) / side
        parts_v.append(pv + [x, y, 100.5])
        parts_f.append(pf + offset)
        offset += len(pv)
    return np.concatenate(parts_v), np.concatenate(parts_f)


def test_fill_holes_many_small_planar_holes_in_bulk():
    import time

    v, f = _prisms_on_a_box(150)
    loops = border_loops(f)
    assert len(loops) == 150

    t0 = time.process_time()
    r = fill_holes(v, f, loops, fair_min_vertices=12)
    seconds = time.process_time() - t0

    assert {rep.method for rep in r.reports} == {"dp_plane"}
    assert all(rep.triangles_added == 14 and rep.vertices_added == 0 for rep in r.reports)
    assert len(r.vertices) == len(v)  # in the plane, unrefined: no new vertex
    assert_closed_consistent(r.faces)
    lids = r.vertices[r.faces[len(f) :]]
    assert np.abs(lids[:, :, 2] - 100.5).max() < 1e-12
    assert seconds < 2.0, seconds  # ~0.2 s; one by one (refined, surfaces tried) ~7 s


def test_repair_arrays_many_small_planar_holes_are_closed():
    from worker.repair.params import RepairParams
    from worker.repair.pipeline import repair_arrays
    from worker.repair.report import InputReport

    v, f = _prisms_on_a_box(60)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired" and out.report.verification.manifold3d_ok
    assert [h.method for h in out.report.holes] == ["dp_plane"] * 60


def _stacked_supports(columns: int, bands: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``columns`` columns of three open 16-gon prisms stacked along z, each 0.3 off the one below
    (a build's supports, broken): the lowest open at the top, the two above open at the bottom,
    so neighbours' open ends face each other across a gap, on no common axis; and ``bands``
    capped cylinders far from them with their whole curved face dropped. Returns the mesh,
    the volume of the intact solids and that of the true cylinders."""
    pv, pf = revolved_solid(np.full(3, 1.5), [0.0, 2.5, 5.0], 16)
    open_top, open_bottom = pf[~(pf == len(pv) - 1).any(axis=1)], pf[~(pf == len(pv) - 2).any(axis=1)]
    cv, cf = revolved_solid(np.full(4, 10.0), np.linspace(0.0, 12.0, 4), 24)
    parts = []
    for k in range(columns):
        base = np.array([8.0 * (k % 10), 8.0 * (k // 10), 0.0])
        for level, faces in enumerate((open_top, open_bottom, open_bottom)):
            parts.append((pv + base + [0.3 * level, 0.0, 6.0 * level], faces, pv, pf))
    for k in range(bands):
        parts.append((cv + [200.0 + 30.0 * k, 0.0, 0.0], cf[(cf >= len(cv) - 2).any(axis=1)], cv, cf))
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    v = np.concatenate([p[0] for p in parts])
    f = np.concatenate([p[1] + o for p, o in zip(parts, offsets, strict=True)])
    intact = sum(volume(p[2], p[3]) for p in parts)
    true_cylinders = bands * np.pi * 10.0**2 * 12.0
    return v, f, intact, intact - bands * volume(cv, cf) + true_cylinders


def test_fill_holes_hundreds_of_support_ends_get_flat_lids_without_band_fits(monkeypatch):
    # 240 small holes whose pairs look like the two rims of a dropped cylinder face (parallel,
    # facing each other, nearly in line) and 3 bands that are such rims: the pairs are settled
    # by the cheap tests (winding, the band's emptiness, off-axis circles) for all at once, so
    # only the 3 true bands reach a cylinder or cone fit
    import worker.repair.holes.band_fit as band_fit

    v, f, intact, true_cylinders = _stacked_supports(columns=80, bands=3)
    loops = border_loops(f)
    assert len(loops) == 240 + 2 * 3
    fits = []
    fit_surface = band_fit.fit_surface
    monkeypatch.setattr(band_fit, "fit_surface", lambda *a, **k: fits.append(1) or fit_surface(*a, **k))

    r = fill_holes(v, f, loops, fair_min_vertices=12)

    assert len(fits) == 3
    methods = [rep.method for rep in r.reports]
    assert methods.count("dp_plane") == 240 and methods.count("dp_refined_cylinder") == 2 * 3
    assert all(rep.triangles_added == 14 for rep in r.reports if rep.method == "dp_plane")
    assert_closed_consistent(r.faces)
    lids = r.vertices[r.faces[len(f) :][np.isin(r.hole_face, [rep.id for rep in r.reports if rep.vertices == 16])]]
    assert np.isin(np.ptp(lids[:, :, 2], axis=1), [0.0]).all()  # each lid flat, in its loop's plane
    assert intact - 1e-9 * intact <= volume(r.vertices, r.faces) <= true_cylinders + 1e-9 * intact


def test_loop_points_and_chords_leaving_many_agree_with_one_loop_at_a_time():
    from worker.repair.holes.loops import LoopPoints, pinched
    from worker.repair.holes.polygon2d import chords_leaving, chords_leaving_many

    rng = np.random.default_rng(4)
    v = rng.integers(0, 3, (30, 3)).astype(float)  # few positions: loops often pass one twice
    loops = [rng.integers(0, 30, rng.integers(0, 12)) for _ in range(300)]
    ring = LoopPoints.of(loops)
    assert ring.pinched(v).tolist() == [pinched(v[lp]) for lp in loops]
    assert ring.repeated().tolist() == [len(np.unique(lp)) < len(lp) for lp in loops]
    assert ring.pinched(v).any() and not ring.pinched(v).all()

    angle = np.sort(rng.uniform(0, 2 * np.pi, (200, 12)), axis=1)
    uv = rng.uniform(0.3, 1.0, (200, 12, 1)) * np.stack([np.cos(angle), np.sin(angle)], axis=2)
    uv[::4] = rng.uniform(-1, 1, (50, 12, 2))  # mostly self-crossing
    uv[1::8, 5] = uv[1::8, 2]  # touching itself
    simple, leaving = chords_leaving_many(uv)
    one_by_one = [chords_leaving(p) for p in uv]
    assert simple.tolist() == [c is not None for c in one_by_one]
    assert 0 < simple.sum() < len(uv)
    assert all(np.array_equal(leaving[k], c) for k, c in enumerate(one_by_one) if c is not None)


def _cut_prism(
    base: np.ndarray, axis: np.ndarray, cut_normal: np.ndarray, heights: tuple[float, float], caps: tuple[bool, bool],
    radius: float = 1.5, sides: int = 16,
) -> tuple[np.ndarray, np.ndarray]:
    """A ``sides``-gon prism on the cylinder of ``radius`` about the line through ``base`` along
    ``axis`` (in the xz plane), cut by the planes of normal ``cut_normal`` through the axis points
    at ``heights`` along it; ``caps`` (bottom, top): which ends keep their fan (the others open).
    Every vertex lies on the cylinder; rims in planes tilted off the axis are ellipses."""
    axis = axis / np.linalg.norm(axis)
    e2 = np.array([0.0, 1.0, 0.0])
    e1 = np.cross(e2, axis)
    t = 2 * np.pi * np.arange(sides) / sides
    around = radius * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
    rims = []
    for h in heights:
        centre = base + h * axis
        s = (around @ -cut_normal) / (axis @ cut_normal)  # along the axis to the cut plane
        rims.append(centre + around + s[:, None] * axis)
    v = np.concatenate([*rims, [base + heights[0] * axis, base + heights[1] * axis]])
    k, k1 = np.arange(sides), (np.arange(sides) + 1) % sides
    faces = [np.stack([k, k1, sides + k1], 1), np.stack([k, sides + k1, sides + k], 1)]
    if caps[0]:
        faces.append(np.stack([np.full(sides, 2 * sides), k1, k], 1))
    if caps[1]:
        faces.append(np.stack([np.full(sides, 2 * sides + 1), sides + k, sides + k1], 1))
    return v, np.concatenate(faces)


def _slanted_supports(columns: int) -> tuple[np.ndarray, np.ndarray]:
    """``columns`` columns of two open 16-gon prisms leaning 2° (a build's slanted supports, cut
    by horizontal planes: their rims ellipses within ~5e-4 of circles, ~3 fit tolerances), the
    lower open at its top, the upper at its bottom, 10 above it and 2.7 aside (the line between
    the open ends 15° off vertical); and one capped cylinder of radius 10 whose caps are cut 3° off
    its axis (loose circles too: ~7e-3), its whole curved face dropped."""
    lean = np.radians(2.0)
    axis, up = np.array([np.sin(lean), 0.0, np.cos(lean)]), np.array([0.0, 0.0, 1.0])
    parts = []
    for k in range(columns):
        base = np.array([8.0 * (k % 10), 8.0 * (k // 10), 0.0])
        parts.append(_cut_prism(base, axis, up, (0.0, 5.0), (True, False)))
        parts.append(_cut_prism(base + 5.0 * axis + [0.0, 2.7, 10.0], axis, up, (0.0, 5.0), (False, True)))
    tilt = np.radians(3.0)
    cut = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    cv, cf = _cut_prism(np.array([200.0, 0.0, 0.0]), up, cut, (0.0, 12.0), (True, True), radius=10.0, sides=24)
    parts.append((cv, cf[2 * 24:]))  # the caps only
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] + o for p, o in zip(parts, offsets, strict=True)])


def test_fill_holes_slanted_support_ends_get_no_band_fits(monkeypatch):
    # each column's two open ends face each other like the rims of a dropped cylinder face, but
    # they are circles only within a few fit tolerances (ellipses of a leaning tube), so the
    # square-to-the-axis test for exact circles does not apply; their planes are 15° off the line
    # between them, more than a cylinder or cone through two such near-circles allows: no fit.
    # The dropped band between the cylinder's slanted caps (3° off) is still fitted and filled.
    import worker.repair.holes.band_fit as band_fit

    v, f = _slanted_supports(columns=30)
    loops = border_loops(f)
    assert len(loops) == 2 * 30 + 2
    fits = []
    fit_surface = band_fit.fit_surface
    monkeypatch.setattr(band_fit, "fit_surface", lambda *a, **k: fits.append(1) or fit_surface(*a, **k))

    r = fill_holes(v, f, loops, fair_min_vertices=12)

    assert len(fits) == 1  # main: 31, one per column and the band
    methods = [rep.method for rep in r.reports]
    assert methods.count("dp_plane") == 2 * 30 and methods.count("dp_refined_cylinder") == 2
    assert_closed_consistent(r.faces)
    band = r.vertices[r.faces[len(f):][np.isin(r.hole_face, [rep.id for rep in r.reports if rep.vertices == 24])]]
    off = np.abs(np.linalg.norm(band[:, :, :2] - [200.0, 0.0], axis=2) - 10.0)
    assert off.max() < 1e-3  # on the cylinder
