"""Shared checks for the intersection engine tests: manifold3d references, volume, Hausdorff, closedness."""

from __future__ import annotations

import manifold3d
import numpy as np
from scipy.spatial import cKDTree

Mesh = tuple[np.ndarray, np.ndarray]


def to_manifold(v: np.ndarray, f: np.ndarray) -> manifold3d.Manifold:
    mesh = manifold3d.Mesh(vert_properties=np.ascontiguousarray(v, np.float64).astype(np.float32),
                           tri_verts=np.ascontiguousarray(f, np.uint32))
    return manifold3d.Manifold(mesh)


def to_manifold64(v: np.ndarray, f: np.ndarray) -> manifold3d.Manifold:
    mesh = manifold3d.Mesh64(vert_properties=np.ascontiguousarray(v, np.float64),
                             tri_verts=np.ascontiguousarray(f, np.uint64)) if hasattr(manifold3d, "Mesh64") else None
    if mesh is None:
        return to_manifold(v, f)
    return manifold3d.Manifold(mesh)


def from_manifold(m: manifold3d.Manifold) -> Mesh:
    mesh = m.to_mesh64() if hasattr(m, "to_mesh64") else m.to_mesh()
    return np.asarray(mesh.vert_properties, np.float64)[:, :3], np.asarray(mesh.tri_verts, np.int64)


def reference(meshes: list[Mesh], op: str) -> Mesh:
    ms = [to_manifold64(v, f) for v, f in meshes]
    out = ms[0]
    for m in ms[1:]:
        if op == "union":
            out = out + m
        elif op == "intersection":
            out = out ^ m
        else:
            out = out - m
    return from_manifold(out)


def volume(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def surface_samples(v: np.ndarray, f: np.ndarray, n: int = 20000, seed: int = 0) -> np.ndarray:
    if len(f) == 0:
        return v[:0]
    rng = np.random.default_rng(seed)
    t = v[f]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    pick = rng.choice(len(f), size=n, p=area / area.sum())
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    tt = t[pick]
    pts = tt[:, 0] + r[:, :1] * (tt[:, 1] - tt[:, 0]) + r[:, 1:] * (tt[:, 2] - tt[:, 0])
    return np.vstack([pts, v[np.unique(f)]])


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared distance of points p (k,3) to triangles (k,3)x3 (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]
        # regions, from the most specific
        e_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        wbc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[e_bc] = (b + (c - b) * wbc[:, None])[e_bc]
        e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        wac = d2 / (d2 - d6)
        out[e_ac] = (a + ac * wac[:, None])[e_ac]
        e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        vab = d1 / (d1 - d3)
        out[e_ab] = (a + ab * vab[:, None])[e_ab]
        vc_ = (d6 >= 0) & (d5 <= d6)
        out[vc_] = c[vc_]
        vb_ = (d3 >= 0) & (d4 <= d3)
        out[vb_] = b[vb_]
        va_ = (d1 <= 0) & (d2 <= 0)
        out[va_] = a[va_]
    return np.einsum("ij,ij->i", out - p, out - p)


def _min_over(points: np.ndarray, t: np.ndarray) -> np.ndarray:
    best = np.full(len(points), np.inf)
    block = max(1, 2_000_000 // max(len(points), 1))
    for s0 in range(0, len(t), block):
        tt = t[s0:s0 + block]
        k = len(tt)
        p = np.repeat(points, k, axis=0)
        a, b, c = (np.tile(tt[:, i], (len(points), 1)) for i in range(3))
        best = np.minimum(best, _closest_on_triangles(p, a, b, c).reshape(len(points), k).min(axis=1))
    return best


def point_to_surface(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Exact distance of points to a triangle mesh: large triangles by brute force, small ones among
    those whose centroid lies within (an upper bound on the distance) + (their largest radius)."""
    t = v[f]
    cen = t.mean(axis=1)
    rad = np.linalg.norm(t - cen[:, None], axis=2).max(axis=1)
    big = rad > 3 * np.median(rad)
    best = _min_over(points, t[big]) if big.any() else np.full(len(points), np.inf)
    small = np.flatnonzero(~big)
    if len(small):
        ts, cs = t[small], cen[small]
        upper = np.minimum(np.sqrt(best), cKDTree(ts.reshape(-1, 3)).query(points)[0])
        lists = cKDTree(cs).query_ball_point(points, upper + rad[small].max() + 1e-12)
        owner = np.repeat(np.arange(len(points)), [len(x) for x in lists])
        cand = np.fromiter((c for x in lists for c in x), np.int64, len(owner))
        d = _closest_on_triangles(points[owner], ts[cand, 0], ts[cand, 1], ts[cand, 2])
        np.minimum.at(best, owner, d)
    return np.sqrt(best)


def hausdorff(a: Mesh, b: Mesh, n: int = 1500) -> float:
    """Symmetric Hausdorff from dense samples plus vertices of each mesh to the other's exact surface."""
    if len(a[1]) == 0 or len(b[1]) == 0:
        return 0.0 if len(a[1]) == len(b[1]) == 0 else np.inf
    da = point_to_surface(surface_samples(*a, n=n), *b)
    db = point_to_surface(surface_samples(*b, n=n), *a)
    return float(max(da.max(), db.max()))


def kdtree_hausdorff(a: Mesh, b: Mesh, n: int = 50000) -> float:
    sa, sb = surface_samples(*a, n=n), surface_samples(*b, n=n)
    return float(max(cKDTree(sb).query(sa)[0].max(), cKDTree(sa).query(sb)[0].max()))


def assert_solid(v: np.ndarray, f: np.ndarray, *, allow_empty: bool = False) -> None:
    """Watertight (every undirected edge in exactly two faces, once each way), positive volume, manifold3d ok."""
    if allow_empty and len(f) == 0:
        return
    assert len(f) > 0
    directed = np.stack([f, np.roll(f, -1, axis=1)], axis=2).reshape(-1, 2)
    und = np.sort(directed, axis=1)
    _, inv, cnt = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    assert (cnt == 2).all(), f"{int((cnt != 2).sum())} edges without exactly two faces"
    fw = np.bincount(inv.ravel(), weights=directed[:, 0] < directed[:, 1], minlength=len(cnt))
    assert (fw == 1).all(), "inconsistent winding"
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == len(f), "duplicate faces"
    t = v[f]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    assert (area > 0).all(), "degenerate faces"
    assert volume(v, f) > 0
    m = to_manifold64(v, f)
    assert m.status() == manifold3d.Error.NoError, m.status()


def assert_matches(got: Mesh, want: Mesh, *, vol_rel: float = 1e-6, haus_rel: float = 1e-6) -> None:
    vg, vw = volume(*got), volume(*want)
    if len(want[1]) == 0:
        assert len(got[1]) == 0, f"expected empty, got {len(got[1])} faces"
        return
    allv = np.vstack([x for x in (got[0], want[0]) if len(x)])
    diag = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0))) if len(allv) else 1.0
    assert abs(vg - vw) <= vol_rel * max(abs(vw), 1e-300) + 1e-12 * diag ** 3, (vg, vw)
    h = hausdorff(got, want)
    assert h <= haus_rel * diag, (h, diag)


def crossing_face_pairs(v: np.ndarray, f: np.ndarray, eps: float = 1e-9) -> int:
    """Pairs of faces sharing no vertex where an edge of one pierces the other's interior
    (Möller-style segment/triangle test, written here so it shares nothing with the engine)."""
    if len(f) < 2:
        return 0
    t = v[f]
    lo, hi = t.min(axis=1), t.max(axis=1)
    cen = (lo + hi) / 2
    rad = np.linalg.norm(hi - lo, axis=1) / 2
    tree = cKDTree(cen)
    pairs = tree.query_pairs(2 * rad.max() + eps, output_type="ndarray")
    if len(pairs) == 0:
        return 0
    a, b = pairs[:, 0], pairs[:, 1]
    ok = np.all(lo[a] <= hi[b] + eps, axis=1) & np.all(lo[b] <= hi[a] + eps, axis=1)
    ok &= ~(f[a][:, :, None] == f[b][:, None, :]).any(axis=(1, 2))
    a, b = a[ok], b[ok]
    scale = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    hit = np.zeros(len(a), bool)
    for x, y in ((a, b), (b, a)):
        tri = t[y]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1)[:, None]
        for k in range(3):
            p, q = t[x][:, k], t[x][:, (k + 1) % 3]
            dp = np.einsum("ij,ij->i", p - tri[:, 0], n)
            dq = np.einsum("ij,ij->i", q - tri[:, 0], n)
            cross = (dp * dq < 0) & (np.abs(dp) > eps * scale) & (np.abs(dq) > eps * scale)
            s = dp / np.where(cross, dp - dq, 1.0)
            x_ = p + (q - p) * s[:, None]
            inside = np.ones(len(a), bool)
            for j in range(3):
                e0, e1 = tri[:, j], tri[:, (j + 1) % 3]
                side = np.einsum("ij,ij->i", np.cross(e1 - e0, x_ - e0), n) / np.linalg.norm(e1 - e0, axis=1)
                inside &= side > eps * scale
            hit |= cross & inside
    return int(hit.sum())
