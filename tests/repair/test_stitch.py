"""Stitching (§6.1), end to end with matching and selection on hand-made cracked solids.

Assertions are geometric: remaining border edges and where they are, no edge with 3+
faces, every directed edge used once (consistent orientation), signed volume.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pytest

from tests.repair.match_stub import StubMatch
from tests.repair.test_match import (
    TJUNCTION_COUNTS,
    _box_frames,
    assemble,
    cracked_box,
    octant_cube,
    slit_cylinder,
    split_cylinder,
)
from worker.repair.match.epsilon import estimate_epsilon
from worker.repair.match.match import match_border_portions
from worker.repair.match.select import select_consistent_matches
from worker.repair.match.stitch import stitch_matches
from worker.repair.topology.borders import find_border_loops
from worker.repair.topology.orient import orient_faces


@dataclass
class Repaired:
    n_components: int
    n_loops: int
    candidates: tuple
    flip_component: np.ndarray
    component: np.ndarray
    faces_in: np.ndarray
    stitch: object
    epsilon: float


def repair_cracks(vertices, faces, *, epsilon=None, s=0.1):
    """orient → borders → (ε) → match → select → flip → stitch, as the pipeline does."""
    o = orient_faces(faces)
    bl = find_border_loops(o.faces, o.component)
    if epsilon is None:
        epsilon = estimate_epsilon(vertices, bl.loops, discretization=s, loop_component=bl.loop_component,
                                   faces=o.faces).value
    r = match_border_portions(vertices, bl.loops, bl.loop_component, epsilon=epsilon, discretization=s,
                              faces=o.faces)
    sel = select_consistent_matches(r.candidates, bl.loop_component, o.n_components,
                                    component_faces=np.bincount(o.component, minlength=o.n_components))
    f = o.faces.copy()
    flip = sel.flip_component[o.component]
    f[flip] = f[flip][:, ::-1]
    st = stitch_matches(vertices, f, [m for m, a in zip(r.candidates, sel.accepted, strict=True) if a])
    return Repaired(o.n_components, len(bl.loops), r.candidates, sel.flip_component, o.component, o.faces, st,
                    epsilon)


def edge_counts(faces):
    """(border edges, edges with 3+ faces, directed edges used twice)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, cnt = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    _, dcnt = np.unique(e, axis=0, return_counts=True)
    return int((cnt == 1).sum()), int((cnt > 2).sum()), int((dcnt > 1).sum())


def remaining_loops(faces):
    o = orient_faces(faces)
    return find_border_loops(o.faces, o.component).loops


def signed_volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def assert_clean(faces):
    _, nonmanifold, twice = edge_counts(faces)
    assert nonmanifold == 0, "an edge has 3+ faces"
    assert twice == 0, "a directed edge is used twice: inconsistent orientation"


def test_stitch_cracked_cube_leaves_only_corner_holes():
    v, f, pid = cracked_box()
    rep = repair_cracks(v, f)
    before = edge_counts(f)[0]
    after = edge_counts(rep.stitch.faces)[0]
    assert len(rep.candidates) == 12 and len(rep.stitch.triangles_per_match) == 12
    assert before > 200 and after <= 8 * 6  # a few edges at each corner
    assert_clean(rep.stitch.faces)
    corners = np.array([[x, y, z] for x in (0, 20) for y in (0, 20) for z in (0, 20)], float)
    loops = remaining_loops(rep.stitch.faces)
    assert 1 <= len(loops) <= 8
    near = set()
    for lp in loops:
        d = np.linalg.norm(v[lp][:, None, :] - corners[None], axis=2)  # (l, 8)
        k = int(np.argmin(d.min(axis=0)))
        assert d[:, k].max() < 1.0, "a hole away from the corners"
        near.add(k)
    assert len(near) == len(loops)  # one small hole per corner at most
    assert rep.stitch.faces[: len(f)].tolist() == rep.faces_in.tolist()  # input faces first, unchanged
    assert len(rep.stitch.match_face) == len(rep.stitch.faces) - len(f)
    assert signed_volume(v, rep.stitch.faces) == pytest.approx(8000.0, rel=0.01)


def test_stitch_reversed_component_is_flipped_and_glued():
    v, f, pid = cracked_box()
    f = f.copy()
    f[pid == 2] = f[pid == 2][:, ::-1]
    rep = repair_cracks(v, f)
    comp_y0 = int(rep.component[np.flatnonzero(pid == 2)[0]])
    assert np.flatnonzero(rep.flip_component).tolist() == [comp_y0]
    assert sum(not m.inverted for m in rep.candidates) == 4
    assert_clean(rep.stitch.faces)
    assert edge_counts(rep.stitch.faces)[0] <= 8 * 6
    assert signed_volume(v, rep.stitch.faces) == pytest.approx(8000.0, rel=0.01)  # outward, as the majority


def test_stitch_slit_closed_along_its_length():
    v, f = slit_cylinder()
    rep = repair_cracks(v, f, epsilon=0.15)
    assert len(rep.candidates) == 1 and rep.candidates[0].loop_a == rep.candidates[0].loop_b
    assert_clean(rep.stitch.faces)
    loops = remaining_loops(rep.stitch.faces)
    # what is left are the two ends of the slit (rows 3 and n_z - 3 of 30 mm / 30)
    for lp in loops:
        z = v[lp][:, 2]
        assert z.max() - z.min() < 1.5
        assert min(abs(z.mean() - 3.0), abs(z.mean() - 27.0)) < 1.0
    assert len(loops) <= 2


def test_stitch_octant_cube_leaves_holes_at_the_face_centres():
    # the paper's Fig 5: eight non-planar components; cracks meet in fours at the face centres
    v, f, pid = octant_cube()
    rep = repair_cracks(v, f)
    assert rep.n_components == 8
    assert len(rep.candidates) >= 12
    assert_clean(rep.stitch.faces)
    centres = np.array([[10, 0, 0], [-10, 0, 0], [0, 10, 0], [0, -10, 0], [0, 0, 10], [0, 0, -10]], float)
    loops = remaining_loops(rep.stitch.faces)
    assert 1 <= len(loops) <= 6
    for lp in loops:
        assert np.linalg.norm(v[lp][:, None, :] - centres[None], axis=2).min(axis=1).max() < 1.0
    before, after = edge_counts(f)[0], edge_counts(rep.stitch.faces)[0]
    assert before > 300 and after <= 6 * 8
    assert signed_volume(v, rep.stitch.faces) == pytest.approx(8000.0, rel=0.01)


def test_stitch_tjunction_closes_zero_width_cracks():
    v, f, pid = cracked_box(counts=TJUNCTION_COUNTS, shrink=0.0, jitter=0.0)
    rep = repair_cracks(v, f)
    assert rep.epsilon == pytest.approx(0.15)
    assert_clean(rep.stitch.faces)
    new = rep.stitch.faces[len(f):]
    area = np.linalg.norm(np.cross(v[new[:, 1]] - v[new[:, 0]], v[new[:, 2]] - v[new[:, 0]]), axis=1) / 2
    assert (area < 1e-9).mean() > 0.9  # the gap is zero: the new triangles are collinear slivers
    corners = np.array([[x, y, z] for x in (0, 20) for y in (0, 20) for z in (0, 20)], float)
    for lp in remaining_loops(rep.stitch.faces):
        assert np.linalg.norm(v[lp][:, None, :] - corners[None], axis=2).min(axis=1).max() < 1.0
    assert edge_counts(rep.stitch.faces)[0] <= 8 * 6


def test_stitch_cyclic_matches_close_the_cylinder():
    v, f, pid = split_cylinder()
    rep = repair_cracks(v, f)
    assert len(rep.candidates) == 2 and all(m.cyclic for m in rep.candidates)
    assert edge_counts(rep.stitch.faces) == (0, 0, 0)  # watertight, consistently oriented
    assert abs(signed_volume(v, rep.stitch.faces)) == pytest.approx(np.pi * 100 * 20, rel=0.02)




def _two_strips(n_a=4, n_b=6, gap=0.1):
    """Strip A along y = 0 (x from 0 to 3), faces below it; strip B along y = gap, faces
    above: A's border edges run +x, B's run −x (opposite, as a consistent crack)."""
    xa, xb = np.linspace(0, 3, n_a), np.linspace(0, 3, n_b)
    va = np.c_[xa, np.zeros(n_a), np.zeros(n_a)]
    va2 = va - [0, 1, 0]
    vb = np.c_[xb, np.full(n_b, gap), np.zeros(n_b)]
    vb2 = vb + [0, 1, 0]
    v = np.vstack([va, va2, vb, vb2])
    A, A2 = np.arange(n_a), n_a + np.arange(n_a)
    B, B2 = 2 * n_a + np.arange(n_b), 2 * n_a + n_b + np.arange(n_b)
    fa = [(A2[k], A[k + 1], A[k]) for k in range(n_a - 1)] + [(A2[k], A2[k + 1], A[k + 1]) for k in range(n_a - 1)]
    fb = [(B[k], B[k + 1], B2[k]) for k in range(n_b - 1)] + [(B[k + 1], B2[k + 1], B2[k]) for k in range(n_b - 1)]
    f = np.array(fa + fb, dtype=np.int64)
    return v, f, A, B


def test_stitch_merge_rule_orients_against_the_border_edges():
    v, f, A, B = _two_strips()
    e = set(map(tuple, np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).tolist()))
    assert (int(A[1]), int(A[0])) in e  # A's border edges run A[k+1] -> A[k] in its faces
    st = stitch_matches(v, f, [StubMatch(7, A, B)])
    new = st.faces[len(f):]
    assert len(new) == len(A) + len(B) - 2  # one triangle per border edge of the two chains
    assert st.match_face.tolist() == [7] * len(new) and st.triangles_per_match == {7: len(new)}
    ne = set(map(tuple, np.concatenate([new[:, [0, 1]], new[:, [1, 2]], new[:, [2, 0]]]).tolist()))
    for k in range(len(A) - 1):
        assert (int(A[k]), int(A[k + 1])) in ne  # the reverse of A's border edge
    for k in range(len(B) - 1):
        assert (int(B[k + 1]), int(B[k])) in ne
    assert_clean(st.faces)
    # the strip between the two chains is covered exactly: areas add up to 3 × gap
    area = np.linalg.norm(np.cross(v[new[:, 1]] - v[new[:, 0]], v[new[:, 2]] - v[new[:, 0]]), axis=1).sum() / 2
    assert area == pytest.approx(0.3)
    # merge rule: the new triangles are short ones, no edge much longer than the chain steps
    lens = np.linalg.norm(v[new] - v[np.roll(new, 1, axis=1)], axis=2)
    assert lens.max() < 1.1


def test_stitch_skips_degenerate_and_reused_edges():
    v, f, A, B = _two_strips()
    # chains sharing their first vertex: the first merge triangle repeats a vertex id
    shared = StubMatch(1, A, np.r_[A[0], B[1:]])
    st = stitch_matches(v, f, [shared])
    assert st.skipped_degenerate == 1
    assert_clean(st.faces)
    # the same match twice: the second adds nothing (its directed edges already exist)
    st2 = stitch_matches(v, f, [StubMatch(1, A, B), StubMatch(2, A, B)])
    assert st2.triangles_per_match == {1: len(A) + len(B) - 2}
    assert st2.skipped_duplicate_edge == len(A) + len(B) - 2
    assert_clean(st2.faces)
    # chains whose border edges run the same way cannot be glued as given: not stitched
    st3 = stitch_matches(v, f, [StubMatch(3, A, B[::-1])])
    assert st3.skipped_matches == (3,) and len(st3.faces) == len(f)


def ring_patch(origin, eu, ev, counts, *, inset=0.1, shrink=0.0, jitter=0.0, rng=None):
    """A face whose border is finely sampled (``counts`` points on each of its 4 sides) and
    whose inside is coarse: a strip from the border ring to an inset square, then the
    square as two triangles (a CAD-style tessellation: fine trimming curves, few inner
    points). Oriented along eu × ev; border pulled in by ``shrink``, jittered in-plane."""
    eu, ev, origin = (np.asarray(x, dtype=float) for x in (eu, ev, origin))
    du, dv = eu / np.linalg.norm(eu), ev / np.linalg.norm(ev)
    corners_uv = [(0, 0), (1, 0), (1, 1), (0, 1)]
    ring = []
    for k, n in enumerate(counts):
        (u0, v0), (u1, v1) = corners_uv[k], corners_uv[(k + 1) % 4]
        t = np.linspace(0, 1, n, endpoint=False)
        ring.append(np.c_[u0 + (u1 - u0) * t, v0 + (v1 - v0) * t])
    uv = np.concatenate(ring)
    inward = np.c_[(uv[:, 0] == 0).astype(float) - (uv[:, 0] == 1), (uv[:, 1] == 0).astype(float) - (uv[:, 1] == 1)]
    outer = origin + uv[:, :1] * eu + uv[:, 1:] * ev + shrink * (inward[:, :1] * du + inward[:, 1:] * dv)
    if jitter > 0:
        j = (rng or np.random.default_rng(0)).uniform(-1, 1, (len(uv), 2)) * jitter
        outer = outer + j[:, :1] * du + j[:, 1:] * dv
    quv = np.array(corners_uv, float) * (1 - 2 * inset) + inset
    inner = origin + quv[:, :1] * eu + quv[:, 1:] * ev
    n_o = len(outer)
    # strip: merge the ring and the square by their fraction of the way round
    ta = np.arange(n_o) / n_o
    tb = np.arange(4) / 4
    tri = []
    i = j = 0
    while i < n_o or j < 4:
        if j >= 4 or (i < n_o and ta[i] + 0.5 / n_o < tb[j] + 0.125):
            tri.append((i, (i + 1) % n_o, n_o + j % 4))
            i += 1
        else:
            tri.append((i % n_o, n_o + (j + 1) % 4, n_o + j % 4))
            j += 1
    tri += [(n_o, n_o + 2, n_o + 1), (n_o, n_o + 3, n_o + 2)]
    return np.vstack([outer, inner]), np.array(tri, dtype=np.int64)


def make_benchmark_box(L=416.0, spacing=0.1, seed=1):
    """A cracked box with finely sampled borders: every face on its own, ~L/spacing border
    points per side (the counts differ between faces), coarse inside. At spacing 0.1 and
    s = 0.1: ~100,000 border vertices and ~100,000 footprints."""
    rng = np.random.default_rng(seed)
    base = int(L / spacing)
    patches = []
    for k, (o, eu, ev) in enumerate(_box_frames(L)):
        counts = [base + 37 * k + 11 * e for e in range(4)]
        patches.append(ring_patch(o, eu, ev, counts, shrink=0.02, jitter=0.03, rng=rng))
    v, f, pid = assemble(patches)
    return v, f, pid


def bench(target_points=100_000):
    """Time match + select + stitch on the benchmark box; returns a dict of seconds."""
    v, f, _ = make_benchmark_box(spacing=416.0 / (target_points / 24))
    o = orient_faces(f)
    bl = find_border_loops(o.faces, o.component)
    t = {"border_vertices": float(sum(len(lp) for lp in bl.loops))}
    c0 = time.process_time()
    est = estimate_epsilon(v, bl.loops, discretization=0.1, loop_component=bl.loop_component, faces=o.faces)
    c1 = time.process_time()
    r = match_border_portions(v, bl.loops, bl.loop_component, epsilon=est.value, discretization=0.1,
                              faces=o.faces)
    c2 = time.process_time()
    sel = select_consistent_matches(r.candidates, bl.loop_component, o.n_components)
    c3 = time.process_time()
    st = stitch_matches(v, o.faces, [m for m, a in zip(r.candidates, sel.accepted, strict=True) if a])
    c4 = time.process_time()
    t.update(points=float(r.n_points), pairs=float(r.n_pairs), epsilon=est.value, estimate=c1 - c0,
             match=c2 - c1, select=c3 - c2, stitch=c4 - c3, match_select_stitch=c4 - c1,
             matches=float(len(r.candidates)), border_after=float(edge_counts(st.faces)[0]))
    return t


@pytest.mark.slow
def test_stitch_benchmark_100k_border_points():
    t = bench()
    assert 90_000 <= t["points"] <= 110_000
    assert 90_000 <= t["border_vertices"] <= 110_000
    assert t["matches"] == 12 and t["border_after"] <= 8 * 6
    assert t["match_select_stitch"] < 6.0  # the target is 2 s of CPU; generous on a loaded CI box
