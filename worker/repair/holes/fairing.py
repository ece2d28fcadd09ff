"""Patch refinement and fairing for large holes (Liepa 2003, "Filling holes in meshes", §4–5).

Helpers of ``holes.fill_holes``; local vertex numbering: the hole's loop vertices come first
(0 … nb-1, never moved, loop edges never split), patch vertices follow.

``refine_patch`` — Liepa's refinement: every vertex carries a length scale σ (on the loop,
the mean of its two loop edges; new vertices average their triangle's); a triangle whose
centroid is farther than σ/α (α = √2) from each corner — against both the centroid's σ and
the corner's — is split at its centroid, then the edges around the splits are relaxed by
Lawson's Delaunay swaps; repeat until nothing splits. Two changes: slivers (area < 0.3·σ²)
are never split — the DP's long thin triangles along the loop would otherwise seed rows of
vertices next to it — and a vertex cap scales σ up front for very large holes.

``fair_vertices`` — moves the free vertices to solve the bi-Laplacian system Δ²x = 0
(cotangent Laplacian) with every other vertex fixed. Given the loop *and* its outer ring of
neighbours as fixed vertices, the patch meets the surrounding surface with matching slope.
"""

from __future__ import annotations

import warnings

import numpy as np

from worker.repair.geometry import corner_areas, cross_rows, directed_edge_keys, edge_keys
from worker.repair.topology.adjacency import sorted_contains

_KEY = np.int64(1) << np.int64(31)  # undirected edge key a·_KEY + b (a < b)
_ALPHA = np.sqrt(2.0)  # Liepa's density factor
# Expected new vertices per (area / σ²) of a flat patch refined with α = √2 (measured on discs).
_VERTICES_PER_SIGMA2 = 1.15
# A triangle is split only if its area exceeds this·σ² (an equilateral one at Liepa's threshold has 0.65).
_MIN_SPLIT_AREA = 0.3
# Swap passes after each split round (each pass only looks at edges next to the last swaps).
_ROUND_RELAX_PASSES = 100
# Aim σ-scaling at this share of the vertex cap: the transition at the loop adds some.
_BUDGET_FILL = 0.7


def refine_patch(
    boundary_points: np.ndarray,
    faces: np.ndarray,
    sigma: np.ndarray,
    boundary_edges: np.ndarray,
    *,
    max_new_vertices: int,
    max_rounds: int = 60,
    max_relax_passes: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """Refine a triangulated hole patch to its boundary's edge length (Liepa §4).

    boundary_points : (nb, 3) float64 — the loop vertices
    faces : (t, 3) int64 — the patch, local indices < nb
    sigma : (nb,) float64 — length scale at each loop vertex
    boundary_edges : (e, 2) int64 — edges between loop vertices that exist outside the patch;
        a swap never creates one of them again
    max_new_vertices : hard cap on added vertices; σ is scaled up front so a flat patch of the
        DP's area would need about this many
    returns : points (nb + p, 3) with ``points[:nb] == boundary_points``, faces (t', 3) int64;
        every loop edge of ``faces`` is still an edge of the result (no T-junction)
    """
    nb = len(boundary_points)
    pts = np.asarray(boundary_points, dtype=np.float64).copy()
    tris = np.asarray(faces, dtype=np.int64).copy()
    sig = np.asarray(sigma, dtype=np.float64).copy()
    fixed = np.sort(np.asarray(boundary_edges, dtype=np.int64).reshape(-1, 2), axis=1)
    fixed_keys = np.unique(directed_edge_keys(fixed[:, 0], fixed[:, 1], _KEY))

    area = corner_areas(pts[tris]).sum()
    scale = float(np.mean(sig)) if len(sig) else 0.0
    if scale <= 0 or area <= 0 or max_new_vertices <= 0:
        return pts, tris
    wanted = _VERTICES_PER_SIGMA2 * area / scale**2
    target = _BUDGET_FILL * max_new_vertices
    if wanted > target:
        sig *= np.sqrt(wanted / target)

    tris = _relax(pts, tris, fixed_keys, max_relax_passes)
    for _ in range(max_rounds):
        room = max_new_vertices - (len(pts) - nb)
        if room <= 0:
            break
        corner = pts[tris]  # (t, 3, 3)
        centroid = corner.mean(axis=1)
        sig_c = sig[tris].mean(axis=1)
        dist = np.linalg.norm(centroid[:, None, :] - corner, axis=2)
        area_t = corner_areas(pts[tris])
        # Liepa's test, plus: slivers along the loop are left to the swaps, not split
        split = (_ALPHA * dist > np.maximum(sig_c[:, None], sig[tris])).all(axis=1)
        split = np.nonzero(split & (area_t > _MIN_SPLIT_AREA * sig_c**2))[0]
        if len(split) == 0:
            break
        if len(split) > room:
            split = split[np.argsort(-area_t[split], kind="stable")[:room]]
        new = len(pts) + np.arange(len(split))
        a, b, c = tris[split].T
        keep = np.ones(len(tris), dtype=bool)
        keep[split] = False
        tris = np.concatenate(
            [tris[keep], np.stack([a, b, new], 1), np.stack([b, c, new], 1), np.stack([c, a, new], 1)]
        )
        pts = np.concatenate([pts, centroid[split]])
        sig = np.concatenate([sig, sig_c[split]])
        # Liepa relaxes the edges of the split triangles; swaps then spread from there
        tris = _relax(
            pts, tris, fixed_keys, _ROUND_RELAX_PASSES, faces=np.arange(len(tris) - 3 * len(split), len(tris))
        )
    return pts, _relax(pts, tris, fixed_keys, max_relax_passes)


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", u, v)


def _angle(at: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    u, v = p - at, q - at
    return np.arctan2(np.linalg.norm(cross_rows(u, v), axis=1), _dot(u, v))


def _twins(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-edge h = 3·face + slot runs tris[f, s] → tris[f, s+1]; twin[h] is the reverse, or -1.

    Also returns the sorted undirected edge keys (each interior edge twice).
    """
    a = tris.ravel()
    b = np.roll(tris, -1, axis=1).ravel()
    key = edge_keys(a, b, _KEY)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    pair = np.nonzero(sorted_key[1:] == sorted_key[:-1])[0]
    twin = np.full(len(a), -1, dtype=np.int64)
    twin[order[pair]] = order[pair + 1]
    twin[order[pair + 1]] = order[pair]
    return twin, sorted_key


def _retwin(tris: np.ndarray, twin: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> None:
    """Re-pair half-edges ``inner`` (of changed faces) among themselves and ``outer`` (their
    old partners outside the changed faces), in place."""
    h = np.concatenate([inner, outer])
    f, slot = np.divmod(h, 3)
    a, b = tris[f, slot], tris[f, (slot + 1) % 3]
    key = edge_keys(a, b, _KEY)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    twin[inner] = -1
    pair = np.nonzero(sk[1:] == sk[:-1])[0]
    twin[h[order[pair]]] = h[order[pair + 1]]
    twin[h[order[pair + 1]]] = h[order[pair]]


def _relax(
    pts: np.ndarray,
    tris: np.ndarray,
    fixed_keys: np.ndarray,
    max_passes: int,
    faces: np.ndarray | None = None,
) -> np.ndarray:
    """Swap interior edges whose opposite angles sum to more than π (Lawson's Delaunay flips).

    The first pass looks at every interior edge (or those of ``faces``), later ones only at the
    edges of the faces just changed and at swaps still waiting. A pass swaps edges whose
    quads are pairwise disjoint and re-pairs only the half-edges it touched. An edge is swapped only if
    the new edge does not exist yet and neither new triangle folds over.
    """
    tris = tris.copy()
    nt = len(tris)
    twin, tri_keys = _twins(tris)
    known = np.sort(np.concatenate([tri_keys, fixed_keys])) if len(fixed_keys) else tri_keys
    created = np.empty(0, dtype=np.int64)  # keys of edges made by swaps here
    mark = np.zeros(nt, dtype=bool)
    if faces is None:
        h1 = np.nonzero(twin > np.arange(len(twin)))[0]
    else:
        h = (3 * np.asarray(faces)[:, None] + np.arange(3)).ravel()
        h = h[twin[h] >= 0]
        h1 = np.unique(np.minimum(h, twin[h]))
    for _ in range(max_passes):
        if len(h1) == 0:
            break
        h2 = twin[h1]
        f1, s1 = np.divmod(h1, 3)
        f2, s2 = np.divmod(h2, 3)
        A, B, C = tris[f1, s1], tris[f1, (s1 + 1) % 3], tris[f1, (s1 + 2) % 3]
        D = tris[f2, (s2 + 2) % 3]
        pa, pb, pc, pd = pts[A], pts[B], pts[C], pts[D]
        excess = _angle(pc, pa, pb) + _angle(pd, pb, pa) - np.pi
        n_old = cross_rows(pb - pa, pc - pa) + cross_rows(pa - pb, pd - pb)
        new_key = edge_keys(C, D, _KEY)
        ok = (
            (excess > 1e-9)
            & (C != D)
            & (_dot(cross_rows(pb - pd, pc - pd), n_old) > 0)
            & (_dot(cross_rows(pa - pc, pd - pc), n_old) > 0)
        )
        sel = np.nonzero(ok)[0]
        new = new_key[sel]
        sel = sel[~(sorted_contains(known, new) | sorted_contains(created, new))]
        if len(sel) == 0:
            break
        # one swap per face and pass: take swaps by decreasing excess, skipping faces taken
        flippable = sel[np.argsort(-excess[sel], kind="stable")]
        rank = np.arange(len(flippable))
        first = np.full(nt, len(flippable))
        np.minimum.at(first, f1[flippable], rank)
        np.minimum.at(first, f2[flippable], rank)
        chosen = (first[f1[flippable]] == rank) & (first[f2[flippable]] == rank)
        taken = np.nonzero(chosen)[0]
        _, once = np.unique(new_key[flippable[taken]], return_index=True)
        twice = np.ones(len(taken), dtype=bool)
        twice[once] = False
        chosen[taken[twice]] = False  # two swaps making the same edge: keep the first
        sel = flippable[chosen]
        waiting = h1[flippable[~chosen]]  # still to swap; checked again next pass

        changed = np.concatenate([f1[sel], f2[sel]])
        inner = (3 * changed[:, None] + np.arange(3)).ravel()  # half-edges of the swapped faces
        outer = twin[inner]
        outer = outer[outer >= 0]
        mark[changed] = True
        outer = outer[~mark[outer // 3]]
        mark[changed] = False
        tris[f1[sel]] = np.stack([D[sel], B[sel], C[sel]], axis=1)
        tris[f2[sel]] = np.stack([C[sel], A[sel], D[sel]], axis=1)
        _retwin(tris, twin, inner, outer)
        created = np.sort(np.concatenate([created, new_key[sel]]))
        nxt = np.concatenate([inner, waiting])
        nxt = nxt[twin[nxt] >= 0]
        h1 = np.unique(np.minimum(nxt, twin[nxt]))
    return tris


def fair_vertices(points: np.ndarray, faces: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Solve Δ²x = 0 for the free vertices, all others fixed (Liepa §5).

    Δ is the cotangent Laplacian M⁻¹C (C: cotangent weights, clamped at 0 so that slivers
    cannot flip a weight's sign; M: barycentric vertex areas) of the given positions; unlike
    the uniform umbrella it does not depend on how densely each side is sampled, so the
    slope the outer ring imposes carries over to a patch of a different edge length.

    points : (N, 3) float64
    faces : (t, 3) int64 — must contain every face around the free vertices and around
        their neighbours (so those Laplacians are complete)
    free : (N,) bool
    returns : (N, 3) float64 — ``points`` with the free rows replaced (NaN if the system is singular)
    """
    import scipy.sparse as sp  # scipy only for a hole that is faired
    from scipy.sparse.linalg import MatrixRankWarning, spsolve

    n = len(points)
    free = np.asarray(free, dtype=bool)
    out = np.array(points, dtype=np.float64)
    if not free.any():
        return out
    tris = np.asarray(faces, dtype=np.int64)
    corner = out[tris]  # (t, 3, 3)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j = tris[:, (k + 1) % 3], tris[:, (k + 2) % 3]
        u = corner[:, (k + 1) % 3] - corner[:, k]
        v = corner[:, (k + 2) % 3] - corner[:, k]
        sin = np.linalg.norm(cross_rows(u, v), axis=1)
        cot = _dot(u, v) / np.maximum(sin, 1e-300)
        w = 0.5 * np.clip(cot, 0.0, 1e6)  # the angle at o faces edge (i, j)
        rows += [i, j]
        cols += [j, i]
        vals += [w, w]
    rows_a, cols_a, vals_a = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    weight = sp.csr_matrix((vals_a, (rows_a, cols_a)), shape=(n, n))
    area = np.zeros(n)
    tri_area = 0.5 * np.linalg.norm(cross_rows(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0]), axis=1)
    np.add.at(area, tris.ravel(), np.repeat(tri_area / 3.0, 3))
    inv_area = np.divide(1.0, area, out=np.zeros(n), where=area > 0)
    total = np.asarray(weight.sum(axis=1)).ravel()
    lap = sp.diags(inv_area) @ (weight - sp.diags(total))
    unknown = np.nonzero(free)[0]
    known = np.nonzero(~free)[0]
    m = (lap[unknown] @ lap).tocsc()
    rhs = -(m[:, known] @ out[known])
    with warnings.catch_warnings():
        warnings.simplefilter("error", MatrixRankWarning)
        try:
            sol = spsolve(m[:, unknown].tocsc(), rhs)
        except (MatrixRankWarning, RuntimeError):
            sol = np.full((len(unknown), 3), np.nan)
    out[unknown] = np.asarray(sol).reshape(len(unknown), 3)
    return out
