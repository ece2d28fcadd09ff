"""Zipping matched border portions (match/zipper.py): the two sides of a crack end on one
shared polyline, no triangle crosses another, and the input surface stays where it was.

Fixtures are built from primitives: flat grids meeting with different vertex counts along
their seam, a cylinder whose caps and side cut their shared circles into different chords,
a cube whose separately meshed sides poke through each other at the edges.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.meshes import CUBE_SIDES, grid_patch
from tests.repair.crossings import crossing_pairs
from tests.repair.match_stub import StubMatch
from tests.repair.surface import point_surface_distance
from tests.repair.test_match import assemble
from worker.repair.match.zipper import zip_matches
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport
from worker.repair.topology.borders import find_border_loops


def _strip(x0: float, x1: float, ny: int, nx: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A flat grid [x0, x1] × [0, 1] in z = 0, faces up; (vertices, faces, left column ids, right column ids)."""
    xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(0.0, 1.0, ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    v = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    idx = np.arange(len(v)).reshape(nx + 1, ny + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f, idx[0], idx[-1]


def _two_strips(gap: float, n_left: int = 5, n_right: int = 8):
    vl, fl, _, right_of_left = _strip(0.0, 1.0, n_left)
    vr, fr, left_of_right, _ = _strip(1.0 + gap, 2.0, n_right)
    v, f, _ = assemble([(vl, fl), (vr, fr)])
    return v, f, right_of_left, left_of_right + len(vl)


def _crack_borders(faces: np.ndarray, lo: float, hi: float, v: np.ndarray) -> int:
    """Border edges with both ends strictly inside the band lo < x < hi (the seam)."""
    loops = find_border_loops(faces, np.zeros(len(faces), dtype=np.int64)).loops
    n = 0
    for loop in loops:
        e = np.stack([loop, np.roll(loop, -1)], axis=1)
        x = v[e, 0]
        y = v[e, 1]
        n += int(np.count_nonzero(np.all((x > lo) & (x < hi) & (y > 1e-9) & (y < 1 - 1e-9), axis=1)))
    return n


@pytest.mark.parametrize(("gap", "n_left", "n_right"), [(0.0, 5, 8), (0.01, 5, 8), (0.01, 7, 7), (0.02, 3, 11)])
def test_zip_matches_flat_seam_shares_one_polyline(gap, n_left, n_right):
    v, f, chain_a, chain_b = _two_strips(gap, n_left, n_right)
    z = zip_matches(v, f, [StubMatch(0, chain_a, chain_b, max_gap=max(gap, 1e-3))], epsilon=0.05)
    assert z.zipped == (0,) and z.unzipped == ()
    # input faces first, in their order; every appended piece names its match and source face
    assert len(z.faces) == len(f) + len(z.match_face) == len(f) + len(z.piece_source)
    assert set(z.match_face.tolist()) <= {0} and np.all(z.piece_source < len(f))
    # the seam is closed edge for edge: only the outer rectangle is left as border
    assert _crack_borders(z.faces, 0.5, 1.5, z.vertices) == 0
    loops = find_border_loops(z.faces, np.zeros(len(z.faces), dtype=np.int64)).loops
    assert len(loops) == 1
    # flat: nothing left the plane, nothing crosses, the area is the input's plus the gap
    assert np.allclose(z.vertices[:, 2], 0.0)
    assert len(crossing_pairs(z.vertices, z.faces)) == 0
    t = z.vertices[z.faces]
    area = 0.5 * np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])[:, 2]
    assert np.all(area > 0)  # every piece faces up, as its input face did
    assert area.sum() == pytest.approx(2.0, abs=1e-9)
    # vertices_out[vertex_map] is where each input vertex went: by at most the gap
    moved = np.linalg.norm(z.vertices[z.vertex_map] - v, axis=1)
    assert moved.max() <= gap + 1e-12


def test_zip_matches_chains_running_the_same_way_are_left_to_the_strip():
    v, f, chain_a, chain_b = _two_strips(0.01)
    z = zip_matches(v, f, [StubMatch(3, chain_a, chain_b[::-1])], epsilon=0.05)
    assert z.zipped == ()
    assert [m.id for m in z.unzipped] == [3]
    assert np.array_equal(z.faces, f) and np.array_equal(z.vertices[z.vertex_map], v)


def test_zip_matches_far_chains_are_left_to_the_strip():
    v, f, chain_a, chain_b = _two_strips(0.3)
    z = zip_matches(v, f, [StubMatch(1, chain_a, chain_b, max_gap=0.05)], epsilon=0.05)
    assert z.zipped == () and [m.id for m in z.unzipped] == [1]
    assert np.array_equal(z.faces, f)


def chorded_cylinder(R=30.0, H=20.0, n_around=92, n_rings=60, n_caps=(56, 63)):
    """A cylinder whose side and caps were meshed on their own, as a CAD exporter does: every
    vertex on the true surface, the side and each cap cutting their shared circle into
    different chords (the crack is the chords' sagitta), a vertex of each at angle 0."""
    t = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    T, Z = np.meshgrid(t, np.linspace(0, H, n_rings + 1), indexing="ij")
    side = np.stack([R * np.cos(T), R * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(len(side)).reshape(n_around, n_rings + 1)
    nxt = np.roll(np.arange(n_around), -1)
    a, b, c, d = idx[:, :-1], idx[nxt][:, :-1], idx[nxt][:, 1:], idx[:, 1:]
    patches = [(side, np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                                      np.stack([a, c, d], -1).reshape(-1, 3)]))]
    for z, n, up in ((0.0, n_caps[0], False), (H, n_caps[1], True)):
        tt = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.stack([R * np.cos(tt), R * np.sin(tt), np.full(n, z)], -1)
        k = np.arange(n)
        fan = np.stack([np.full(n, n), k, (k + 1) % n], -1)
        patches.append((np.vstack([ring, [[0, 0, z]]]), fan if up else fan[:, ::-1]))
    v, f, _ = assemble(patches)
    return v.astype(np.float32).astype(np.float64), f


def _off_cylinder(p: np.ndarray, R: float, H: float) -> np.ndarray:
    """Distance of points to the surface of the solid cylinder r ≤ R, 0 ≤ z ≤ H."""
    r = np.hypot(p[:, 0], p[:, 1])
    z = p[:, 2]
    outside = np.hypot(np.maximum(r - R, 0.0), np.maximum(np.maximum(-z, z - H), 0.0))
    inside = np.minimum(R - r, np.minimum(z, H - z))
    return np.where(outside > 0, outside, np.abs(inside))


def test_repair_chorded_cylinder_is_zipped_without_crossings():
    R, H = 30.0, 20.0
    v, f = chorded_cylinder(R, H)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    rep = out.report
    assert rep.status == "repaired" and rep.verification.shells == 1
    accepted = [m for m in rep.matches if m.accepted]
    assert len(accepted) == 2 and all(m.zipped and m.triangles_added == 0 for m in accepted)
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    corners = out.vertices[out.faces]
    assert _off_cylinder(out.vertices, R, H).max() <= 1e-4 * diag
    assert _off_cylinder(corners.mean(axis=1), R, H).max() <= 1e-3 * diag  # chord sagitta, as the input


def poking_cube(size=20.0, counts=(5, 7, 6, 8, 9, 4), poke=0.005, seed=3):
    """A cube whose six sides were meshed on their own with different counts, each border
    vertex moved off its side's plane by up to ±poke: at every edge the two sides' border
    rows cross through each other (a jittered export), the crack is that wide."""
    rng = np.random.default_rng(seed)
    patches = []
    for (origin, u, w), n in zip(CUBE_SIDES, counts, strict=True):
        params, faces, border = grid_patch(n, n)
        normal = np.cross(u, w)
        pts = (np.asarray(origin) + params[:, :1] * np.asarray(u) + params[:, 1:] * np.asarray(w)) * size
        pts = pts + np.where(border[:, None], rng.uniform(-poke, poke, (len(pts), 1)) * normal, 0.0)
        patches.append((pts, faces))
    v, f, _ = assemble(patches)
    return v.astype(np.float32).astype(np.float64), f


def test_repair_poking_cube_is_zipped_without_crossings():
    v, f = poking_cube()
    assert len(crossing_pairs(v, f)) > 0  # the input's sides cross at its edges
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired" and out.report.verification.shells == 1
    assert all(m.zipped for m in out.report.matches if m.accepted)
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    # every output vertex within the pokes of the true cube's surface (two at a corner)
    p = out.vertices
    inside = np.clip(p, 0.0, 20.0)
    to_face = np.minimum(inside, 20.0 - inside).min(axis=1) + np.linalg.norm(p - inside, axis=1)
    assert to_face.max() <= 2 * 0.005


def test_repair_warns_when_a_crack_is_closed_on_each_side():
    # no match can pass these thresholds: each circle of the crack is closed as a hole on its
    # own side, three shells where the part is one piece across its cracks
    v, f = chorded_cylinder(n_around=48, n_rings=8, n_caps=(29, 31))
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams(min_votes=10**6))
    assert not any(m.accepted for m in out.report.matches)
    assert out.report.verification.shells == 3
    assert any("3 closed shells" in w and "make 1 across its cracks" in w for w in out.report.warnings)
    healthy = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert healthy.report.verification.shells == 1
    assert not any("closed shells" in w for w in healthy.report.warnings)


def _rimmed_hole(r_hole=10.0, r_out=20.0, depth=10.0, n_rim=24, n_wall=60):
    """A flat ring z = 0, r_hole ≤ r ≤ r_out, facing up, and the wall of its hole going down,
    meshed on their own: the ring's inner rim cuts the hole's circle into n_rim chords, the
    wall's top into n_wall, every vertex on the circle. The rim is concave for the ring: its
    coarse chords cut across the hole, the wall's finer arc runs inside the ring's faces."""
    t = np.linspace(0, 2 * np.pi, n_rim, endpoint=False)
    inner = np.stack([r_hole * np.cos(t), r_hole * np.sin(t), np.zeros(n_rim)], -1)
    outer = np.stack([r_out * np.cos(t), r_out * np.sin(t), np.zeros(n_rim)], -1)
    k, k1 = np.arange(n_rim), (np.arange(n_rim) + 1) % n_rim
    ring_f = np.concatenate([np.stack([k, n_rim + k, n_rim + k1], -1), np.stack([k, n_rim + k1, k1], -1)])
    tw = np.linspace(0, 2 * np.pi, n_wall, endpoint=False)
    zs = np.linspace(0.0, -depth, 4)
    T, Z = np.meshgrid(tw, zs, indexing="ij")
    wall = np.stack([r_hole * np.cos(T), r_hole * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(len(wall)).reshape(n_wall, len(zs))
    nxt = np.roll(np.arange(n_wall), -1)
    a, b, c, d = idx[:, :-1], idx[nxt][:, :-1], idx[nxt][:, 1:], idx[:, 1:]
    wall_f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    v, f, _ = assemble([(np.vstack([inner, outer]), ring_f), (wall, wall_f)])
    return v, f, np.arange(n_rim), 2 * n_rim + idx[:, 0]


def test_zip_matches_concave_rim_keeps_the_ring_where_it_was():
    # rerouting the ring's coarse rim through the wall's arc would cut the sliver between
    # chord and arc out of the ring (in its plane, so no face leaves its plane): the input
    # surface would end a sagitta (0.086) away, 8× the zip tolerance (2.5e-4 of the diagonal)
    v, f, rim, top = _rimmed_hole()
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    sagitta = 10.0 * (1 - np.cos(np.pi / 24))
    lost = {}
    for chain_b in (top, top[::-1]):
        z = zip_matches(v, f, [StubMatch(0, rim, chain_b, cyclic=True, max_gap=sagitta)], epsilon=0.1)
        pts = _face_samples(v, f)
        lost[len(z.zipped)] = point_surface_distance(pts, z.vertices, z.faces).max()
    assert 1 not in lost  # not zipped either way
    assert max(lost.values()) <= 1e-9 * diag
    # the convex counterpart (a cap's coarse rim on a finer side) zips: ring and wall swap
    # roles when the wall's arc lies outside the rim, see test_repair_chorded_cylinder_...


def _face_samples(v: np.ndarray, f: np.ndarray, k: int = 6) -> np.ndarray:
    """Points of every face: barycentric grid of k steps per edge."""
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    ok = i + j <= k
    w = np.stack([i[ok], j[ok], k - i[ok] - j[ok]], -1) / k
    return np.einsum("pk,fkd->fpd", w, v[f]).reshape(-1, 3)


def test_zippable_all_matches_at_once_as_one_by_one() -> None:
    """The chains' border-edge votes (``chain_direction``), both sides long enough and sharing no
    vertex but a slit's common ends: decided for random chains along, against and across a grid's edges at once."""
    from worker.repair.match.stitch import chain_direction, edge_codes
    from worker.repair.match.zipper import _zippable

    v, f, left, right = _two_strips(0.01, 6, 9)
    n = len(v)
    existing = np.sort(edge_codes(f, n))
    rng = np.random.default_rng(2)
    pool = [left, right, left[::-1], right[::-1], np.arange(n), np.r_[left[:1], right[1:-1], left[-1:]]]
    matches = []
    for i in range(200):
        a, b = (pool[rng.integers(len(pool))] for _ in range(2))
        a = a[rng.integers(0, 3):][: rng.integers(0, len(a) + 1)]
        b = b[rng.integers(0, 3):][: rng.integers(0, len(b) + 1)]
        matches.append(StubMatch(i, a, b, cyclic=bool(rng.integers(2))))

    def one(m: StubMatch) -> bool:
        a, b = np.asarray(m.chain_a, np.int64), np.asarray(m.chain_b, np.int64)
        if len(a) < 2 or len(b) < 2:
            return False
        ends = [x for x, y in ((a[0], b[0]), (a[-1], b[-1])) if x == y] if min(len(a), len(b)) >= 3 \
            and not m.cyclic else []
        if np.setdiff1d(np.intersect1d(a, b), ends).size:  # shared but for a slit's common ends
            return False
        if m.cyclic:
            a, b = np.r_[a, a[:1]], np.r_[b, b[:1]]
        return chain_direction(a, b, existing, n) != 0

    want = [one(m) for m in matches]
    assert 20 < sum(want) < 180  # both verdicts among the cases
    assert _zippable(matches, existing, n).tolist() == want



def slit_square(n_left: int = 5, n_right: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unit square in z = 0, faces up, with a slit along x = 0.5 from y = 0.25 to 0.75: its
    two sides meshed with different counts, sharing only the slit's two ends (a T-junction seam
    inside one face). (vertices, faces, left side's ids, right side's ids), both sides from y = 0.25 up."""
    pieces = [((0.0, 1.0), (0.0, 0.25), 4, 1), ((0.0, 1.0), (0.75, 1.0), 4, 1),
              ((0.0, 0.5), (0.25, 0.75), 2, n_left), ((0.5, 1.0), (0.25, 0.75), 2, n_right)]
    pts, faces, piece = [], [], []
    for k, ((x0, x1), (y0, y1), nu, nv) in enumerate(pieces):
        params, f, _ = grid_patch(nu, nv)
        offset = sum(len(p) for p in pts)
        pts.append(np.column_stack([x0 + params[:, 0] * (x1 - x0), y0 + params[:, 1] * (y1 - y0),
                                    np.zeros(len(params))]))
        faces.append(f + offset)
        piece.append(np.full(len(f), k))
    v, inverse = np.unique(np.vstack(pts), axis=0, return_inverse=True)
    f, piece_of = inverse.ravel()[np.vstack(faces)], np.concatenate(piece)

    def side(k: int) -> np.ndarray:
        ids = np.unique(f[piece_of == k])
        ids = ids[v[ids, 0] == 0.5]
        return ids[np.argsort(v[ids, 1])]

    return v, f, side(2), side(3)


def test_zip_matches_closes_a_slit_whose_sides_share_their_ends():
    v, f, left, right = slit_square()
    assert left[0] == right[0] and left[-1] == right[-1] and len(np.intersect1d(left, right)) == 2
    z = zip_matches(v, f, [StubMatch(0, left, right, max_gap=1e-3)], epsilon=0.05)
    assert z.zipped == (0,) and z.unzipped == ()
    # the slit is gone: only the square's outline is left as border, flat, every face up, area 1
    loops = find_border_loops(z.faces, np.zeros(len(z.faces), dtype=np.int64)).loops
    assert len(loops) == 1 and np.all(np.isin(z.vertices[loops[0]][:, :2], [0.0, 1.0]).any(axis=1))
    assert np.allclose(z.vertices[:, 2], 0.0)
    t = z.vertices[z.faces]
    area = 0.5 * np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])[:, 2]
    assert np.all(area > 0) and area.sum() == pytest.approx(1.0, abs=1e-12)
    assert len(crossing_pairs(z.vertices, z.faces)) == 0


def test_repair_cube_with_a_slit_in_a_side_is_zipped_without_crossings():
    """A cube of separately meshed sides, turned and rounded to float32 (as an exporter writes
    it), one side slit: the slit's border matches itself and is zipped, not stitched with
    triangles of no width that stand out of the side's plane."""
    size, rotation = 20.0, Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()
    patches = []
    for i, ((origin, u, w), n) in enumerate(zip(CUBE_SIDES, (5, 6, 7, 5, 6, 8), strict=True)):
        if i == 1:
            sq, f, _, _ = slit_square()
            params = sq[:, :2]
        else:
            params, f, _ = grid_patch(n, n)
        pts = (np.asarray(origin) + params[:, :1] * np.asarray(u) + params[:, 1:] * np.asarray(w)) * size
        patches.append((pts @ rotation.T, f))
    v, f, _ = assemble(patches)
    v = v.astype(np.float32).astype(np.float64)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired" and out.report.verification.shells == 1
    assert out.report.verification.volume == pytest.approx(size**3, rel=1e-5)
    assert all(m.zipped for m in out.report.matches if m.accepted)
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    # every output vertex on the cube's surface, to float32 rounding
    p = out.vertices @ rotation
    inside = np.clip(p, 0.0, size)
    assert (np.minimum(inside, size - inside).min(axis=1) + np.linalg.norm(p - inside, axis=1)).max() <= 1e-4
