"""Stitching matched border portions (Barequet & Sharir §6.1).

The two chains of a match are merged like sorted lists: at (u = a_i, v = b_j) the chain
whose advance makes the smaller-perimeter triangle advances, i.e. a advances when
|a_i a_{i+1}| + |b_j a_{i+1}| < |a_i b_{j+1}| + |b_j b_{j+1}|. Triangles join ORIGINAL
border vertices (none moved or added); zero-area triangles are kept, which is what closes
a T-junction (gap 0: a vertex lying on the other side's edge).

Orientation comes from the faces: each border edge x→y of a chain receives a new triangle
containing y→x. A triangle is skipped (and counted) when two of its vertex ids are equal
or when it would repeat a directed edge already in the mesh or in an earlier new triangle
(that would make an edge non-manifold or the surface inconsistently oriented), or when,
after those skips, it would hang at a vertex by a fan of new triangles apart from the
vertex's own faces (a pinch: later stages cannot tell it from a handle); its gap is left
to hole filling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from worker.repair.geometry import directed_edge_keys
from worker.repair.topology.adjacency import sorted_contains
from worker.repair.topology.components import connected_labels


class Stitchable(Protocol):
    """What stitching needs of a match (``match.Match`` satisfies it)."""

    @property
    def id(self) -> int: ...
    @property
    def chain_a(self) -> np.ndarray: ...
    @property
    def chain_b(self) -> np.ndarray: ...
    @property
    def cyclic(self) -> bool: ...


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class StitchResult:
    """faces : (m + t, 3) int64, the input faces unchanged then the t new triangles.

    match_face : (t,) int64 match id of each new triangle. triangles_per_match : id -> count.
    skipped_degenerate / skipped_duplicate_edge / skipped_pinch : triangles not added, by
    reason (pinch: they would hang at a vertex by a fan of their own, apart from its faces).
    skipped_matches : ids of matches not stitched at all because their chains do not run
    in opposite border directions in ``faces`` (an unapplied flip, or no border edge).
    """

    faces: np.ndarray
    match_face: np.ndarray
    triangles_per_match: dict[int, int]
    skipped_degenerate: int
    skipped_duplicate_edge: int
    skipped_matches: tuple[int, ...]
    skipped_pinch: int = 0


def stitch_matches(vertices: np.ndarray, faces: np.ndarray, matches: Sequence[Stitchable]) -> StitchResult:
    """Close each accepted match with a strip of triangles between its two chains (§6.1).

    vertices : (n, 3) float64. faces : (m, 3) int64, already flipped per the selection so
    the two chains of every match have opposite border directions. matches : accepted
    matches; chain_a (ka,), chain_b (kb,) int64 vertex ids running alongside each other.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    nv = max(len(vertices), int(faces.max()) + 1 if len(faces) else 0)
    # a new triangle joins chain vertices only, so only faces touching them can clash
    on_chain = np.zeros(nv, dtype=bool)
    for m in matches:
        on_chain[np.asarray(m.chain_a, dtype=np.int64)] = True
        on_chain[np.asarray(m.chain_b, dtype=np.int64)] = True
    near = on_chain[faces].any(axis=1) if len(faces) else np.zeros(0, dtype=bool)
    existing = np.sort(edge_codes(faces[near], nv))  # sorted is enough for sorted_contains

    tris: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    skipped_matches: list[int] = []
    for m in matches:
        a = np.asarray(m.chain_a, dtype=np.int64)
        b = np.asarray(m.chain_b, dtype=np.int64)
        if m.cyclic:
            a = np.r_[a, a[:1]]
            b = np.r_[b, b[:1]]
        sign = chain_direction(a, b, existing, nv)
        if sign == 0 or len(a) + len(b) < 3:
            skipped_matches.append(int(m.id))
            continue
        t = _merge(vertices, a, b)
        if sign < 0:
            t = t[:, ::-1]
        tris.append(t)
        owner.append(np.full(len(t), int(m.id), dtype=np.int64))

    if not tris:
        return StitchResult(faces.copy(), np.zeros(0, np.int64), {}, 0, 0, tuple(skipped_matches))
    new = np.concatenate(tris)
    own = np.concatenate(owner)
    degenerate = (new[:, 0] == new[:, 1]) | (new[:, 1] == new[:, 2]) | (new[:, 0] == new[:, 2])
    new, own = new[~degenerate], own[~degenerate]
    codes = edge_codes(new, nv).reshape(3, -1).T  # (t, 3) directed edge codes per triangle
    clash = sorted_contains(existing, codes).any(axis=1)
    keep = np.logical_not(clash)
    # a directed edge may be used once among the kept new triangles: first one wins
    kc = codes[keep].ravel()
    _, first = np.unique(kc, return_index=True)
    dup = np.ones(len(kc), dtype=bool)
    dup[first] = False
    kidx = np.nonzero(keep)[0]
    keep[kidx[dup.reshape(-1, 3).any(axis=1)]] = False
    new, own = new[keep], own[keep]
    # without skips every strip shares edges with both sides: no pinch can arise
    skipped = int(degenerate.sum()) + int((~keep).sum())
    hang = _hanging(faces[near], new) if skipped else np.zeros(len(new), dtype=bool)
    new, own = new[~hang], own[~hang]
    ids, counts = np.unique(own, return_counts=True)
    return StitchResult(
        faces=np.concatenate([faces, new]),
        match_face=own,
        triangles_per_match={int(i): int(c) for i, c in zip(ids, counts, strict=True)},
        skipped_degenerate=int(degenerate.sum()),
        skipped_duplicate_edge=int((~keep).sum()),
        skipped_matches=tuple(skipped_matches),
        skipped_pinch=int(hang.sum()),
    )


def _hanging(old: np.ndarray, new: np.ndarray, rounds: int = 4) -> np.ndarray:
    """(t,) bool: new triangles to drop because at one of their corners they belong to a fan
    (faces around the vertex joined through shared edges) with no old face, while the
    vertex has a fan of old faces. Repeated, as dropping can leave new pinches."""
    drop = np.zeros(len(new), dtype=bool)
    for _ in range(rounds):
        live = np.flatnonzero(~drop)
        f = np.concatenate([old, new[live]])
        if len(live) == 0:
            break
        fan = _corner_fans(f)
        corner_new = np.arange(3 * len(f)) >= 3 * len(old)
        has_old = np.bincount(fan[~corner_new], minlength=fan.max() + 1) > 0
        vert = f.reshape(-1)
        vertex_has_old = np.zeros(int(f.max()) + 1, dtype=bool)
        vertex_has_old[vert[~corner_new]] = True
        bad = corner_new & ~has_old[fan] & vertex_has_old[vert]
        if not bad.any():
            break
        faces_bad = np.unique(np.flatnonzero(bad) // 3) - len(old)
        drop[live[faces_bad]] = True
    return drop


def _corner_fans(f: np.ndarray) -> np.ndarray:
    """(3m,) fan label of every corner (face-major): corners of one vertex whose faces share
    an edge at that vertex get the same label."""
    m = len(f)
    n = int(f.max()) + 1
    cv = f.reshape(-1)
    nxt = f[:, [1, 2, 0]].reshape(-1)
    prv = f[:, [2, 0, 1]].reshape(-1)
    key = np.r_[directed_edge_keys(cv, nxt, n), directed_edge_keys(cv, prv, n)]  # the two edges at each corner, from its vertex
    corner = np.r_[np.arange(3 * m), np.arange(3 * m)]
    order = np.argsort(key, kind="stable")
    k, c = key[order], corner[order]
    same = k[1:] == k[:-1]
    return connected_labels(c[:-1][same], c[1:][same], 3 * m)[1]


def edge_codes(faces: np.ndarray, nv: int) -> np.ndarray:
    """(3m,) int64 directed edge codes u·nv + v, edge by edge (all first edges, then ...)."""
    u = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    v = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    return directed_edge_keys(u, v, nv)


def chain_direction(a: np.ndarray, b: np.ndarray, existing: np.ndarray, nv: int) -> int:
    """+1 when chain a runs along its border edges (and b against), −1 the other way round,
    0 when the faces do not say so consistently."""
    def votes(c: np.ndarray) -> tuple[int, int]:
        if len(c) < 2:
            return 0, 0
        fwd = sorted_contains(existing, directed_edge_keys(c[:-1], c[1:], nv))
        bwd = sorted_contains(existing, directed_edge_keys(c[1:], c[:-1], nv))
        return int((fwd & ~bwd).sum()), int((bwd & ~fwd).sum())

    fa, ba = votes(a)
    fb, bb = votes(b)
    plus, minus = fa + bb, ba + fb
    if plus > 0 and minus == 0 or plus > 3 * minus:
        return 1
    if minus > 0 and plus == 0 or minus > 3 * plus:
        return -1
    return 0


def _merge(vertices: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Merge-rule triangles (t, 3) for chains a, b in the "a runs along its border" sense:
    advancing a adds (a_{i+1}, a_i, b_j), advancing b adds (a_i, b_j, b_{j+1}). Only the
    walk itself is sequential; the triangles are built from its steps."""
    pa = vertices[a]
    pb = vertices[b]
    na, nb = len(a) - 1, len(b) - 1
    la = np.linalg.norm(np.diff(pa, axis=0), axis=1).tolist()
    lb = np.linalg.norm(np.diff(pb, axis=0), axis=1).tolist()
    qa, qb = pa.tolist(), pb.tolist()
    dist = math.dist
    steps: list[bool] = []  # True: advance a
    push = steps.append
    i = j = 0
    while i < na and j < nb:
        if la[i] + dist(qb[j], qa[i + 1]) < dist(qa[i], qb[j + 1]) + lb[j]:
            push(True)
            i += 1
        else:
            push(False)
            j += 1
    adv = np.r_[np.array(steps, dtype=bool), np.ones(na - i, dtype=bool), np.zeros(nb - j, dtype=bool)]
    ii = np.cumsum(adv) - adv  # position on a before each step
    jj = np.cumsum(~adv) - ~adv
    a_next = a[np.minimum(ii + 1, na)]
    b_next = b[np.minimum(jj + 1, nb)]
    by_a = np.stack([a_next, a[ii], b[jj]], axis=1)
    by_b = np.stack([a[ii], b[jj], b_next], axis=1)
    return np.asarray(np.where(adv[:, None], by_a, by_b), dtype=np.int64)
