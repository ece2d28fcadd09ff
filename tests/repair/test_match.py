"""Matching border portions (§5.1–5.2) on hand-made cracked solids.

The generators here are shared with test_stitch.py and test_select.py: every patch of a
solid is tessellated on its own (own point counts), its border pulled inward and
jittered, as CAD exporters and the corpus generator do.
"""

from __future__ import annotations

import numpy as np
import pytest

from worker.repair.match.epsilon import estimate_epsilon
from worker.repair.match.footprints import discretize_loops
from worker.repair.match.match import match_border_portions
from worker.repair.topology.borders import find_border_loops
from worker.repair.topology.orient import orient_faces

# ---------------------------------------------------------------- generators


def grid_patch(origin, eu, ev, nu, nv, *, shrink=0.0, jitter=0.0, rng=None, uv=None):
    """A (nu × nv)-cell grid on the parallelogram origin + u·eu + v·ev, oriented along
    eu × ev. Border vertices move inward by ``shrink`` and by up to ``jitter`` (random,
    in the plane). uv : optional (u (nu+1,), v (nv+1,)) parameter values in [0, 1].
    Returns vertices (k, 3) and faces (2·nu·nv, 3)."""
    eu, ev, origin = (np.asarray(x, dtype=float) for x in (eu, ev, origin))
    u, v = uv if uv is not None else (np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1))
    U, V = np.meshgrid(u, v, indexing="ij")
    p = origin + U[..., None] * eu + V[..., None] * ev
    du, dv = eu / np.linalg.norm(eu), ev / np.linalg.norm(ev)
    on_u0, on_u1, on_v0, on_v1 = U == 0, U == 1, V == 0, V == 1
    border = on_u0 | on_u1 | on_v0 | on_v1
    inward = (on_u0.astype(float) - on_u1)[..., None] * du + (on_v0.astype(float) - on_v1)[..., None] * dv
    p = p + shrink * inward
    if jitter > 0:
        rng = rng or np.random.default_rng(0)
        t = rng.uniform(-1, 1, size=U.shape + (2,)) * jitter
        p = p + border[..., None] * (t[..., :1] * du + t[..., 1:] * dv)
    idx = np.arange(p.shape[0] * p.shape[1]).reshape(p.shape[:2])
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return p.reshape(-1, 3), faces


def assemble(patches):
    """Concatenate (vertices, faces) patches; returns vertices, faces, patch id per face."""
    vs, fs, pid, off = [], [], [], 0
    for k, (v, f) in enumerate(patches):
        vs.append(v)
        fs.append(f + off)
        pid.append(np.full(len(f), k))
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs).astype(np.int64), np.concatenate(pid)


def weld_exact(vertices, faces):
    """Merge bit-identical vertices (what the pipeline's weld stage does)."""
    u, inv = np.unique(vertices, axis=0, return_inverse=True)
    return u, inv.reshape(-1)[faces]


# the six faces of the box [0, L]^3 as (origin, eu, ev), eu × ev outward
def _box_frames(L):
    return [
        ((0, 0, 0), (0, L, 0), (L, 0, 0)),  # z = 0
        ((0, 0, L), (L, 0, 0), (0, L, 0)),  # z = L
        ((0, 0, 0), (L, 0, 0), (0, 0, L)),  # y = 0
        ((0, L, 0), (0, 0, L), (L, 0, 0)),  # y = L
        ((0, 0, 0), (0, 0, L), (0, L, 0)),  # x = 0
        ((L, 0, 0), (0, L, 0), (0, 0, L)),  # x = L
    ]


CUBE_COUNTS = [(7, 9), (11, 8), (13, 10), (9, 12), (8, 14), (10, 7)]
# distinct primes: the two sides of every edge share only its end points (T-junctions)
TJUNCTION_COUNTS = [(5, 7), (11, 13), (17, 19), (23, 29), (31, 37), (41, 43)]


def cracked_box(L=20.0, counts=CUBE_COUNTS, *, shrink=0.01, jitter=0.03, seed=0):
    """Box [0, L]^3 with six independently tessellated faces (different point counts per
    side), borders pulled in by ``shrink`` and jittered by up to ``jitter``."""
    rng = np.random.default_rng(seed)
    patches = [grid_patch(o, eu, ev, nu, nv, shrink=shrink, jitter=jitter, rng=rng)
               for (o, eu, ev), (nu, nv) in zip(_box_frames(L), counts, strict=True)]
    v, f, pid = assemble(patches)
    v, f = weld_exact(v, f)
    return v, f, pid


def octant_cube(L=20.0, counts=(6, 8, 10, 12, 14, 16, 18, 20), *, shrink=0.02):
    """The paper's Fig 5: a cube broken into 8 non-planar components (its octants), each
    tessellated at its own resolution; each piece's border pulled back from the cutting
    planes by ``shrink``."""
    h = L / 2
    patches = []
    for k, n in enumerate(counts):
        sign = np.array([(k >> b) & 1 for b in range(3)]) * 2 - 1  # octant signs
        vs, fs = [], []
        for o, eu, ev in _box_frames(L):
            v, f = grid_patch(np.array(o) - h, eu, ev, n, n)
            c = v[f].mean(axis=1)
            keep = np.all(c * sign > 0, axis=1)
            vs.append(v)
            fs.append(f[keep] + sum(len(x) for x in vs[:-1]))
        v = np.concatenate(vs)
        f = np.concatenate(fs)
        v, f = weld_exact(v, f)
        used = np.unique(f)
        remap = np.full(len(v), -1)
        remap[used] = np.arange(len(used))
        v, f = v[used], remap[f]
        # pull back from the three cutting planes: move along the octant's sign
        on_plane = np.isclose(v, 0.0, atol=1e-9)
        v = v + on_plane * sign * shrink
        patches.append((v, f))
    v, f, pid = assemble(patches)
    return v, f, pid


def slit_cylinder(R=10.0, H=30.0, n_theta=48, n_z=30, slit=0.05):
    """A closed cylinder (side grid + fan caps, one component) with a long axial slit of
    width ``slit`` cut into its side: one border loop whose two long sides face each
    other (the paper's Fig 9, one long gap bounded by a single border)."""
    dtheta = slit / R
    theta = np.r_[0.0, np.linspace(dtheta, 2 * np.pi, n_theta, endpoint=False)[0:]]
    theta = np.unique(np.r_[0.0, dtheta, np.linspace(dtheta, 2 * np.pi, n_theta + 1)[1:-1]])
    nt = len(theta)
    z = np.linspace(0, H, n_z + 1)
    T, Z = np.meshgrid(theta, z, indexing="ij")
    side = np.stack([R * np.cos(T), R * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(nt * (n_z + 1)).reshape(nt, n_z + 1)
    faces = []
    for i in range(nt):
        i2 = (i + 1) % nt
        for k in range(n_z):
            if i == 0 and 3 <= k < n_z - 3:
                continue  # the slit: column between theta=0 and theta=dtheta
            a, b, c, d = idx[i, k], idx[i2, k], idx[i2, k + 1], idx[i, k + 1]
            faces += [(a, b, c), (a, c, d)]
    bottom_c, top_c = len(side), len(side) + 1
    verts = np.vstack([side, [[0, 0, 0], [0, 0, H]]])
    for i in range(nt):
        i2 = (i + 1) % nt
        faces.append((bottom_c, idx[i2, 0], idx[i, 0]))
        faces.append((top_c, idx[i, n_z], idx[i2, n_z]))
    return verts, np.array(faces, dtype=np.int64)


def split_cylinder(R=10.0, H=20.0, n_side=(40, 12), n_caps=(29, 35), shrink=0.01):
    """A cylinder whose side and two caps are tessellated separately: each cap circle is a
    whole loop matched end to end with a whole side loop (cyclic matches)."""
    nt, nz = n_side
    t = np.linspace(0, 2 * np.pi, nt, endpoint=False)
    z = np.linspace(shrink, H - shrink, nz + 1)
    T, Z = np.meshgrid(t, z, indexing="ij")
    side = np.stack([R * np.cos(T), R * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(nt * (nz + 1)).reshape(nt, nz + 1)
    i2 = np.roll(np.arange(nt), -1)
    a, b = idx[:, :-1], idx[i2][:, :-1]
    c, d = idx[i2][:, 1:], idx[:, 1:]
    sf = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    patches = [(side, sf)]
    for zc, n, up in ((0.0, n_caps[0], False), (H, n_caps[1], True)):
        tt = np.linspace(0, 2 * np.pi, n, endpoint=False) + 0.3
        ring = np.stack([(R - shrink) * np.cos(tt), (R - shrink) * np.sin(tt), np.full(n, zc)], -1)
        v = np.vstack([ring, [[0, 0, zc]]])
        k = np.arange(n)
        f = np.stack([np.full(n, n), k, (k + 1) % n], -1) if up else np.stack([np.full(n, n), (k + 1) % n, k], -1)
        patches.append((v, f))
    return assemble(patches)


def borders(vertices, faces):
    o = orient_faces(faces)
    bl = find_border_loops(o.faces, o.component)
    return o, bl


def _match(vertices, faces, eps=0.15, s=0.1, **kw):
    o, bl = borders(vertices, faces)
    r = match_border_portions(vertices, bl.loops, bl.loop_component, epsilon=eps, discretization=s,
                              faces=o.faces, **kw)
    return o, bl, r


# ---------------------------------------------------------------- tests


def test_discretize_loops_equal_steps_close_the_cycle():
    v = np.array([[0, 0, 0], [3, 0, 0], [3, 1, 0], [0, 1, 0]], float)
    fp = discretize_loops(v, [np.arange(4)], 0.1)
    assert fp.count[0] == 80 and np.isclose(fp.step[0], 0.1)
    steps = np.linalg.norm(np.diff(np.r_[fp.points, fp.points[:1]], axis=0), axis=1)
    # equal arc steps; chords shorter only where a step turns a corner
    assert np.all(steps <= 0.1 + 1e-12) and np.sum(steps < 0.1 - 1e-9) <= 4
    assert fp.points[0].tolist() == [0, 0, 0]


def test_match_cracked_cube_finds_the_twelve_edges_inverted():
    v, f, pid = cracked_box()
    o, bl, r = _match(v, f)
    assert len(bl.loops) == 6
    pairs = {tuple(sorted((m.component_a, m.component_b))) for m in r.candidates}
    assert len(r.candidates) == 12 and len(pairs) == 12
    assert all(m.inverted and not m.cyclic for m in r.candidates)
    for m in r.candidates:
        # the two chains run alongside: their ends are close, far less than an edge apart
        assert np.linalg.norm(v[m.chain_a[0]] - v[m.chain_b[0]]) < 3.0
        assert np.linalg.norm(v[m.chain_a[-1]] - v[m.chain_b[-1]]) < 3.0
        assert 14.0 < m.length < 20.5 and m.max_gap <= 0.15
        # chain_a follows loop a, chain_b follows loop b backwards (inverted)
        la, lb = bl.loops[m.loop_a], bl.loops[m.loop_b]
        pa = {x: k for k, x in enumerate(la.tolist())}
        pb = {x: k for k, x in enumerate(lb.tolist())}
        assert all((pa[y] - pa[x]) % len(la) == 1 for x, y in zip(m.chain_a[:-1], m.chain_a[1:], strict=True))
        assert all((pb[x] - pb[y]) % len(lb) == 1 for x, y in zip(m.chain_b[:-1], m.chain_b[1:], strict=True))
    assert all(rep.accepted for rep in r.reports[: len(r.candidates)])


def test_match_reversed_component_gives_direct_matches():
    v, f, pid = cracked_box()
    f = f.copy()
    f[pid == 2] = f[pid == 2][:, ::-1]  # the y = 0 face reversed: consistent in itself
    o, bl, r = _match(v, f)
    comp_y0 = int(o.component[np.flatnonzero(pid == 2)[0]])
    assert len(r.candidates) == 12
    for m in r.candidates:
        touches = comp_y0 in (m.component_a, m.component_b)
        assert m.inverted != touches  # exactly the four matches of that face are direct


def test_match_tjunction_zero_gap():
    v, f, pid = cracked_box(counts=TJUNCTION_COUNTS, shrink=0.0, jitter=0.0)
    o, bl, r = _match(v, f)
    assert len(r.candidates) == 12 and all(m.inverted for m in r.candidates)
    # the gap is zero: footprint pairs are offset along the edge by < s/2, ≤ s at the corners
    assert max(m.mean_gap for m in r.candidates) < 0.03
    assert max(m.max_gap for m in r.candidates) <= 0.1 + 1e-9


def test_match_slit_is_one_border_matched_with_itself():
    v, f = slit_cylinder()
    o, bl, r = _match(v, f)
    assert len(bl.loops) == 1
    assert len(r.candidates) == 1
    m = r.candidates[0]
    assert m.loop_a == m.loop_b == 0 and m.inverted
    assert m.length > 20.0  # the slit is 30 mm minus 6 rows: ~24 mm
    assert set(m.chain_a.tolist()).isdisjoint(m.chain_b.tolist())


def test_match_side_test_keeps_a_thin_strip_open():
    # a single 10 × 0.05 mm strip: its two long border edges are within ε and anti-parallel,
    # but the face lies between them — no crack to sew
    v, f = grid_patch((0, 0, 0), (10, 0, 0), (0, 0.05, 0), 60, 1)
    o, bl = borders(v, f)
    r = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces)
    assert r.candidates == ()
    r_no_faces = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1)
    assert len(r_no_faces.candidates) >= 1  # without faces the strip looks like a slit


def test_match_split_cylinder_caps_are_cyclic():
    v, f, pid = split_cylinder()
    o, bl, r = _match(v, f)
    assert len(r.candidates) == 2
    for m in r.candidates:
        assert m.cyclic and m.inverted
        assert len(m.chain_a) == len(bl.loops[m.loop_a]) and len(m.chain_b) == len(bl.loops[m.loop_b])


@pytest.mark.parametrize("shift", [1, 7, 33])
def test_match_invariant_to_where_loops_start(shift):
    v, f, pid = cracked_box()
    o, bl = borders(v, f)
    rolled = [np.roll(lp, shift * (k + 1)) for k, lp in enumerate(bl.loops)]
    r0 = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces)
    r1 = match_border_portions(v, rolled, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces)

    def covered(r):
        return sorted(tuple(sorted(set(m.chain_a.tolist()) | set(m.chain_b.tolist()))) for m in r.candidates)

    assert len(r1.candidates) == 12
    a, b = covered(r0), covered(r1)
    # the same portions, up to one vertex at a match end (footprints moved with the start)
    for x, y in zip(a, b, strict=True):
        assert len(set(x) ^ set(y)) <= 4


def test_match_invariant_under_rigid_motion():
    v, f, pid = cracked_box()
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    v2 = v @ q.T + np.array([100.0, -40.0, 7.0])
    _, _, r0 = _match(v, f)
    _, _, r1 = _match(v2, f)
    k0 = sorted((m.loop_a, m.loop_b, m.inverted, len(m.chain_a), len(m.chain_b)) for m in r0.candidates)
    k1 = sorted((m.loop_a, m.loop_b, m.inverted, len(m.chain_a), len(m.chain_b)) for m in r1.candidates)
    assert k0 == k1


def test_match_thresholds_reject_short_portions():
    v, f, pid = cracked_box()
    _, _, r = _match(v, f, min_votes=250)  # every edge is < 200 footprints long
    assert r.candidates == ()
    assert r.n_small > 0


@pytest.mark.parametrize(("shrink", "jitter", "lo", "hi"), [
    (0.0, 0.0, 0.15, 0.15),  # T-junctions: the floor 1.5 s
    (0.01, 0.01, 0.15, 0.15),  # tiny cracks: the floor
    (0.08, 0.04, 0.2, 0.5),  # 0.2–0.25 mm cracks: above the widest gap, below the cap
    (0.5, 0.2, 0.5, 0.5),  # wider than the paper's ε: the cap 5 s
])
def test_estimate_epsilon_follows_the_crack_width(shrink, jitter, lo, hi):
    v, f, pid = cracked_box(shrink=shrink, jitter=jitter)
    o, bl = borders(v, f)
    est = estimate_epsilon(v, bl.loops, discretization=0.1, loop_component=bl.loop_component, faces=o.faces)
    assert lo - 1e-9 <= est.value <= hi + 1e-9
    assert est.samples > 0 and "p95" in est.method
    assert est.detail["floor"] == pytest.approx(0.15) and est.detail["cap"] == pytest.approx(0.5)


def test_match_tiny_or_no_border_returns_nothing():
    v = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], float)
    f = np.array([[0, 1, 2]])
    o, bl = borders(v, f)
    r = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces)
    assert r.candidates == () and r.n_points == 1 and r.epsilon_wide == 0.15
    r = match_border_portions(v, [], np.zeros(0, np.int64), epsilon=0.15, discretization=0.1)
    assert r.candidates == () and r.n_points == 0
    est = estimate_epsilon(v, [], discretization=0.1)
    assert est.value == pytest.approx(0.15) and est.samples == 0


def test_inface_directions_from_loop_edges_equal_the_searched_ones():
    from tests.meshes import cracked_cube
    from worker.repair.match.footprints import inface_directions

    v, f = cracked_cube(flip=(2,))
    oriented = orient_faces(f)
    borders = find_border_loops(oriented.faces, oriented.component)
    loops = list(borders.loops)
    fp = discretize_loops(v, loops, 0.5)
    searched = inface_directions(v, oriented.faces, loops, fp)
    given = inface_directions(v, oriented.faces, loops, fp, borders.loop_edges)
    assert np.abs(np.linalg.norm(given, axis=1) - 1.0).max() < 1e-9  # every footprint got its face
    np.testing.assert_array_equal(given, searched)


def test_covers_cycles_all_runs_at_once_as_one_by_one() -> None:
    from worker.repair.match.runs import covers_cycles

    rng = np.random.default_rng(5)
    modulus = rng.integers(2, 40, 300)
    lengths = rng.integers(1, 60, 300)
    runs = [rng.integers(0, m, n) for m, n in zip(modulus, lengths, strict=True)]
    runs[:5] = [np.arange(m) for m in modulus[:5]]  # whole cycles, every gap 1
    runs[5:10] = [np.arange(0, m, 3) for m in modulus[5:10]]  # gaps of 3, the last one up to 3
    j = np.concatenate(runs)
    stops = np.cumsum([len(r) for r in runs])
    starts = stops - np.array([len(r) for r in runs])
    for max_gap in (1, 2, 3, 8):
        want = []
        for r, m in zip(runs, modulus, strict=True):
            u = np.unique(r)
            want.append(len(u) >= 2 and int(np.diff(np.r_[u, u[0] + m]).max()) <= max_gap)
        assert covers_cycles(j, starts, stops, modulus, max_gap).tolist() == want


def test_border_samples_made_once_give_what_each_stage_makes_alone():
    # the pipeline discretizes the borders once for the ε estimate, matching and the region count
    from worker.repair.match.footprints import sample_borders
    from worker.repair.topology.regions import count_crack_regions

    v, f, pid = octant_cube()
    o, bl = borders(v, f)
    loop_edges = bl.loop_edges
    samples = sample_borders(v, bl.loops, 0.1, o.faces, loop_edges)
    kw = dict(discretization=0.1, loop_component=bl.loop_component, faces=o.faces, loop_edges=loop_edges)
    assert estimate_epsilon(v, bl.loops, samples=samples, **kw) == estimate_epsilon(v, bl.loops, **kw)
    alone = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces,
                                  loop_edges=loop_edges)
    shared = match_border_portions(v, bl.loops, bl.loop_component, epsilon=0.15, discretization=0.1, faces=o.faces,
                                   loop_edges=loop_edges, samples=samples)
    assert len(alone.candidates) == len(shared.candidates) > 0 and alone.reports == shared.reports
    for a, b in zip(alone.candidates, shared.candidates, strict=True):
        assert np.array_equal(a.chain_a, b.chain_a) and np.array_equal(a.chain_b, b.chain_b)
    n = int(bl.loop_component.max()) + 1
    assert count_crack_regions(v, bl.loops, bl.loop_component, n, reach=0.5, discretization=0.1, samples=samples) \
        == count_crack_regions(v, bl.loops, bl.loop_component, n, reach=0.5, discretization=0.1) == 1
    # samples at another spacing, or without in-face directions where faces are given, are not taken
    assert sample_borders(v, bl.loops, 0.2, given=samples) is not samples
    assert sample_borders(v, bl.loops, 0.1, o.faces, loop_edges, given=sample_borders(v, bl.loops, 0.1)).inward \
        is not None
    assert sample_borders(v, bl.loops, 0.1, given=samples) is samples


def test_side_ok_matches_both_sides_tested_for_every_pair():
    """The side test asks the second footprint only where the first faces it: the same verdicts as
    testing both sides of every pair (random points, tangents and in-face directions)."""
    from worker.repair.match.footprints import side_ok
    from worker.repair.tolerances import SIDE_COS, SIDE_TOL_STEPS

    rng = np.random.default_rng(7)
    ring = np.c_[np.cos(np.linspace(0, 2 * np.pi, 40, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 40,
                                                                                             endpoint=False)), np.zeros(40)]
    fp = discretize_loops(ring, [np.arange(40)], 0.05)
    n = len(fp.points)
    inward = rng.normal(size=(n, 3))
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    p, q = rng.integers(0, n, 5000), rng.integers(0, n, 5000)
    s = 0.05

    def facing(x, t, w):
        x = x - np.einsum("ij,ij->i", x, t)[:, None] * t
        return np.einsum("ij,ij->i", x, w) > np.maximum(SIDE_TOL_STEPS * s, SIDE_COS * np.linalg.norm(x, axis=1))

    d = fp.points[q] - fp.points[p]
    both = facing(d, fp.tangent[p], inward[p]) & facing(-d, fp.tangent[q], inward[q])
    got = side_ok(fp, inward, p, q, s)
    assert np.array_equal(got, ~both)
    assert 0 < both.sum() < len(p)  # both verdicts occur


def test_best_per_i_keeps_lexsorts_first_closest_pair_among_ties():
    """One sort by (peak, i) and the smallest distance of each run keep the pair a lexsort by
    (peak, i, distance) puts first — the earliest of equally close ones — in (peak, i) order."""
    from worker.repair.match.runs import Entries

    rng = np.random.default_rng(11)
    for n in (1, 7, 5000):
        peak, i = rng.integers(0, 40, n), rng.integers(0, 25, n)
        d = rng.integers(0, 4, n) * 0.25  # many equal distances
        key = peak * (int(i.max()) + 1) + i
        order = np.lexsort((d, key))
        expected = order[np.r_[True, key[order][1:] != key[order][:-1]]]
        ids = np.arange(n)
        got = Entries.best_per_i(peak, ids, ids, np.zeros(n, bool), i, ids, d)
        assert np.array_equal(got.j, expected)
        assert np.array_equal(got.d, d[expected])


def test_footprints_tree_built_once_gives_the_pairs_of_a_fresh_one():
    """The ε estimate, matching's first round and the region count search one k-d tree of all the
    footprints: built once, and the pairs it gives are a fresh tree's, with and without widening."""
    from worker.repair.match.chord import pairs_within

    rng = np.random.default_rng(2)
    t = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    rings = [np.c_[np.cos(t) + 0.01 * k, np.sin(t), np.full(300, 0.02 * k)] for k in range(4)]
    fp = discretize_loops(np.concatenate(rings), [np.arange(300) + 300 * k for k in range(4)], 0.01)
    assert fp.tree is fp.tree
    extra = np.where(rng.random(len(fp.points)) < 0.3, rng.random(len(fp.points)) * 0.02, 0.0)
    for widen in (None, extra):
        shared = pairs_within(fp.points, 0.03, widen, fp.tree)
        fresh = pairs_within(fp.points.copy(), 0.03, widen)
        assert len(shared) > len(fp.points)
        assert np.array_equal(np.unique(shared, axis=0), np.unique(fresh, axis=0))
