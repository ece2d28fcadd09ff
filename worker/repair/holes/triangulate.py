"""Klincsek's minimum-weight triangulation (Barequet & Sharir §6.2), batched, and the §7 split of
large loops before it.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import (
    directed_edge_keys,
    edge_keys,
    loop_edge_lengths,
)
from worker.repair.holes.context import FillContext
from worker.repair.tolerances import (
    MAX_EDGE_RATIO,
)


def triangulate_polygon_min_weight(
    points: np.ndarray,
    weights: tuple[float, float, float] = (0.85, 0.05, 0.10),
    *,
    forbidden: np.ndarray | None = None,
) -> np.ndarray:
    """Minimum-weight triangulation of a closed 3-D polygon (Klincsek DP, §6.2).

    points : (n, 3) float64 — the polygon v_0 … v_{n-1} (closing edge v_{n-1} v_0)
    weights : (w_A, w_P, w_R) of F = w_A·Area + w_P·Perimeter + w_R·(longest / shortest edge)
    forbidden : (e, 2) int64 — optional chords (local index pairs) to avoid: the result has the
        fewest forbidden chords possible and, among those, the least total weight
    returns : (n - 2, 3) int64 — triangles (i, m, k) with i < m < k, i.e. oriented like the
        polygon; empty for n < 3
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        return np.empty((0, 3), dtype=np.int64)
    bad = None
    if forbidden is not None and len(forbidden):
        f = np.asarray(forbidden, dtype=np.int64).reshape(-1, 2)
        bad = np.zeros((1, n, n), dtype=np.int64)
        bad[0, f[:, 0], f[:, 1]] = 1
        bad[0, f[:, 1], f[:, 0]] = 1
        idx = np.arange(n)
        bad[0, idx, (idx + 1) % n] = 0  # loop edges are not chords
        bad[0, (idx + 1) % n, idx] = 0
        if not bad.any():
            bad = None
    return min_weight_batch(pts[None], weights, bad)[0]


def min_weight_batch(
    pts: np.ndarray, weights: tuple[float, float, float], bad: np.ndarray | None
) -> np.ndarray:
    """Klincsek's DP for h polygons of n vertices at once: pts (h, n, 3) → (h, n-2, 3) int64.

    W[i,k] = min_{i<m<k} W[i,m] + W[m,k] + F(v_i, v_m, v_k) (§6.2, steps 1-3). The min over m is
    taken for all polygons and all i of one span d = k - i at once, on (h, d-1, n-d) arrays,
    so the Python loop runs n times. bad (h, n, n) marks chords to avoid (counted first).
    """
    h, n, _ = pts.shape
    if n == 3:
        return np.tile(np.array([[0, 1, 2]], dtype=np.int64), (h, 1, 1))
    w_area, w_perimeter, w_ratio = weights
    # Span-major layout so that every per-span slice below is contiguous: for a pair quantity
    # X, X_start[:, s, i] = X(i, i+s) and X_end[:, s, k] = X(k-s, k).
    span = np.arange(n)[:, None]
    start = np.arange(n)[None, :]
    other = (start + span) % n  # wraps for i + s >= n; those entries are never read
    back = (start - span) % n
    delta = pts[:, other] - pts[:, start]  # (h, s, i, 3): v_{i+s} - v_i
    len_start = np.sqrt(np.einsum("...j,...j->...", delta, delta))
    len_end = len_start[:, span, back]
    # (v_m - v_i) × (v_k - v_i) = c(i,m) + c(m,k) - c(i,k) with c(p,q) = v_p × v_q, taken about
    # the centroid and pre-scaled so that the norm of the sum is w_A·Area.
    centred = (pts - pts.mean(axis=1, keepdims=True)) * np.sqrt(0.5 * w_area)
    cross = np.cross(centred[:, start], centred[:, other])  # (h, s, i, 3)
    comps = [np.ascontiguousarray(cross[..., a]) for a in range(3)]
    comps_end = [c[:, span, back] for c in comps]
    ratio_start = w_ratio * len_start
    ratio_end = w_ratio * len_end
    # The perimeter term is a sum over edges, so it is carried with the sub-polygon weights:
    # acc_*[:, s, ·] = W(i, i+s) + w_P·|v_i v_{i+s}|.
    acc_start = w_perimeter * len_start
    acc_end = w_perimeter * len_end
    arg = np.zeros((h, n, n), dtype=np.int64)  # arg[:, s, i]: m - i of the best apex for (i, i+s)
    if bad is not None:
        bad_start = bad[:, start, other]
        c_start = np.zeros((h, n, n), dtype=np.int64)
        c_end = np.zeros((h, n, n), dtype=np.int64)
    buf = np.empty(h * n * n)
    tmp = np.empty(h * n * n)
    rows_h, cols_n = np.arange(h)[:, None], np.arange(n)[None, :]
    # 0/0 edge ratios (coincident points) become the cap through fmin
    with np.errstate(divide="ignore", invalid="ignore"):
        for d in range(2, n):
            cols = n - d
            rows, rev = slice(1, d), slice(d - 1, 0, -1)
            shape = (h, d - 1, cols)
            area = buf[: h * (d - 1) * cols].reshape(shape)
            t = tmp[: h * (d - 1) * cols].reshape(shape)
            for a, (comp, comp_end) in enumerate(zip(comps, comps_end, strict=True)):
                out = area if a == 0 else t
                np.add(comp[:, rows, :cols], comp_end[:, rev, d:], out=out)
                out -= comp[:, d, None, :cols]
                np.square(out, out=out)
                if a:
                    area += t
            np.sqrt(area, out=area)
            longest = np.maximum(ratio_start[:, rows, :cols], ratio_end[:, rev, d:], out=t)
            np.maximum(longest, ratio_start[:, d, None, :cols], out=longest)
            shortest = np.minimum(len_start[:, rows, :cols], len_end[:, rev, d:])
            np.minimum(shortest, len_start[:, d, None, :cols], out=shortest)
            np.divide(longest, shortest, out=longest)
            cand = np.fmin(longest, w_ratio * MAX_EDGE_RATIO, out=longest)
            cand += area
            cand += acc_start[:, rows, :cols]
            cand += acc_end[:, rev, d:]
            if bad is not None:
                count = c_start[:, rows, :cols] + c_end[:, rev, d:]
                cmin = count.min(axis=1)
                cand[count != cmin[:, None, :]] = np.inf
                c_start[:, d, :cols] = c_end[:, d, d:] = cmin + bad_start[:, d, :cols]
            j = np.argmin(cand, axis=1)  # (h, cols)
            best = cand[rows_h, j, cols_n[:, :cols]]
            best += w_perimeter * len_start[:, d, :cols]
            acc_start[:, d, :cols] += best
            acc_end[:, d, d:] += best
            arg[:, d, :cols] = j + 1

    # Trace(0, n-1) (§6.2, step 4), level by level for all polygons instead of recursively.
    b = np.arange(h)
    lo = np.zeros(h, dtype=np.int64)
    hi = np.full(h, n - 1, dtype=np.int64)
    found = []
    while len(lo):
        o = lo + arg[b, hi - lo, lo]
        found.append(np.stack([b, lo, o, hi], axis=1))
        b, lo, hi = np.concatenate([b, b]), np.concatenate([lo, o]), np.concatenate([o, hi])
        keep = hi - lo >= 2
        b, lo, hi = b[keep], lo[keep], hi[keep]
    tris = np.concatenate(found)
    tris = tris[np.argsort(tris[:, 0], kind="stable")]
    return tris[:, 1:].reshape(h, n - 2, 3)


def triangulate_loop(ctx: FillContext, loop: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Triangulate one simple loop → (faces (l-2, 3) global, oriented against the loop; pieces; clashes)."""
    verts, mesh, weights, max_dp = ctx.vertices, ctx.mesh, ctx.weights, ctx.max_dp_vertices
    pts = verts[loop]
    existing = mesh.edges_among(loop)
    pieces = split_loop(pts, existing, max_dp)
    local = []
    for piece in pieces:
        pos = np.full(len(loop), -1, dtype=np.int64)
        pos[piece] = np.arange(len(piece))
        fp = pos[existing]
        fp = fp[(fp >= 0).all(axis=1)]
        t = triangulate_polygon_min_weight(pts[piece], weights, forbidden=fp)
        local.append(piece[t])
    tri_local = np.concatenate(local)
    # count chords that still duplicate an existing edge
    clashes = 0
    if len(existing):
        n = len(loop)
        key = np.sort(existing, axis=1)
        key = np.unique(directed_edge_keys(key[:, 0], key[:, 1], n))
        e = np.sort(tri_local[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        e = np.unique(directed_edge_keys(e[:, 0], e[:, 1], n))
        d = np.abs(e // n - e % n)
        chord = (d != 1) & (d != n - 1)
        clashes = int(np.isin(e[chord], key).sum())
    # (i, m, k) runs with the loop; the fill must run against it
    return loop[tri_local[:, ::-1]], len(pieces), clashes


def split_loop(pts: np.ndarray, existing: np.ndarray, max_dp: int) -> list[np.ndarray]:
    """Cut a polygon (positions 0..l-1) by chords until every piece has ≤ max_dp vertices (§7).

    Each cut joins two vertices about half the piece apart; among all starts and the offsets
    p/2, p/2 ± p/8 it takes the chord shortest relative to the shorter arc it cuts off, skipping
    chords that are already mesh edges.
    """
    n = len(pts)
    existing_keys = np.unique(np.sort(existing, axis=1) @ np.array([n, 1])) if len(existing) else None
    done = []
    todo = [np.arange(n)]
    while todo:
        piece = todo.pop()
        p = len(piece)
        if p <= max_dp:
            done.append(piece)
            continue
        q = pts[piece]
        seg = loop_edge_lengths(q)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        starts = np.arange(p)
        best = (np.inf, 0, p // 2)
        for h in sorted({p // 2, p // 2 - p // 8, p // 2 + p // 8}):
            ends = (starts + h) % p
            chord = np.linalg.norm(q[ends] - q, axis=1)
            arc = (cum[ends] - cum[starts]) % total if total > 0 else np.zeros(p)
            score = chord / np.maximum(np.minimum(arc, total - arc), 1e-300)
            if existing_keys is not None:
                a, b = piece[starts], piece[ends]
                key = edge_keys(a, b, n)
                score = np.where(np.isin(key, existing_keys), np.inf, score)
            j = int(np.argmin(score))
            if score[j] < best[0]:
                best = (float(score[j]), j, (j + h) % p)
        _, i, k = best
        i, k = min(i, k), max(i, k)
        todo.append(piece[i : k + 1])
        todo.append(np.concatenate([piece[k:], piece[: i + 1]]))
    # keep the pieces in loop order for reproducible output
    done.sort(key=lambda a: int(a.min()))
    return done
