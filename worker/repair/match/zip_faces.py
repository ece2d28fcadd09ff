"""Applying a zip plan (``zipper``): the faces along zipped chains split where the other
chain's vertices were inserted, identified vertices joined, and the checks that send a
match back to the merge rule (a face turned over or degenerate, an edge non-manifold).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worker.repair.geometry import corner_normals, directed_edge_keys, edge_keys, ranges
from worker.repair.tolerances import ZIP_FACE_COS


@dataclass(eq=False)
class ZipPlan:
    """What zipping the chosen matches does: moves, identifications and edge insertions.
    ins : per zipped chain, (u, v, t, w, match id): vertex w[k] goes at fraction t[k] along
    the edge u[k] → v[k] of that chain."""

    orig: np.ndarray  # (n, 3) input positions
    pos: np.ndarray  # (n, 3) positions after the moves
    rep: np.ndarray  # (n,) union-find parent: identified vertices point to their new vertex
    owner: np.ndarray  # (n,) match that moved, identified or inserted the vertex (−1: none)
    face_normal: np.ndarray  # (m, 3) unit normal of each input face
    incident: tuple[np.ndarray, np.ndarray]  # faces around each vertex: (start (n + 1,), face ids)
    faces: np.ndarray  # (m, 3) the input faces
    tolerance: float  # the most a zip may move the input surface off itself, model units
    retreat_tolerance: float  # the most a zip may leave of the input surface uncovered
    ins: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]]
    refused: set[int] = field(default_factory=set)  # matches left to the merge rule


def find_root(rep: np.ndarray, i: np.ndarray) -> np.ndarray:
    """The vertex each of i became: parents followed to the root (union-find)."""
    i = np.asarray(i, dtype=np.int64)
    while True:
        j = rep[i]
        if np.array_equal(j, i):
            return i
        i = j


def apply_plan(plan: ZipPlan, faces: np.ndarray) -> tuple[tuple[np.ndarray, ...], set[int]]:
    """The zipped mesh (vertices, faces, vertex_map, match and source face of each appended piece) and the
    ids of the matches whose zipping turned a face over, made one degenerate or an edge
    non-manifold."""
    n = len(plan.pos)
    root = find_root(plan.rep, np.arange(n))
    pos = plan.pos[root]
    parts = [p for p in plan.ins if len(p[3])]
    iu, iv, it, iw = (np.concatenate([p[c] for p in parts]) if parts else np.zeros(0) for c in range(4))
    im = np.concatenate([np.full(len(p[3]), p[4]) for p in parts]) if parts else np.zeros(0)
    iu, iv, iw, im = (x.astype(np.int64) for x in (iu, iv, iw, im))
    it = np.where(iu > iv, 1.0 - it, it)  # from the lower id, so a face reads it either way
    key = edge_keys(np.minimum(iu, iv), np.maximum(iu, iv), n)
    order = np.lexsort((it, key))
    key, iw, im = key[order], iw[order], im[order]
    ukey, start = np.unique(key, return_index=True)
    stop = np.r_[start[1:], len(key)]
    nxt = np.roll(faces, -1, axis=1)
    fkey = edge_keys(np.minimum(faces, nxt), np.maximum(faces, nxt), n)  # (m, 3) edge from corner c
    hit = np.minimum(np.searchsorted(ukey, fkey), max(len(ukey) - 1, 0))
    split = ukey[hit] == fkey if len(ukey) else np.zeros(fkey.shape, dtype=bool)
    out = faces.copy()
    face_match = plan.owner[faces].max(axis=1)
    one = np.flatnonzero(split.sum(axis=1) == 1)
    first, rest, rest_src = _fan_from_opposite(faces[one], split[one], hit[one], start, stop, iw)
    out[one] = first
    face_match[one] = im[start[hit[one, np.argmax(split[one], axis=1)]]]
    # the pieces beyond a face's first: the fans from the opposite corner (arrays), then the fans
    # from a centre (lists, few faces)
    fan: list[list[int]] = []
    fan_m: list[int] = []
    fan_src: list[int] = []
    centres: list[np.ndarray] = []
    for fi in np.flatnonzero(split.sum(axis=1) > 1).tolist():  # a fan from the face's centre
        ring: list[int] = []
        mids: list[int] = []
        for c in range(3):
            x, y = int(faces[fi, c]), int(faces[fi, (c + 1) % 3])
            ring.append(x)
            if split[fi, c]:
                h = int(hit[fi, c])
                w = iw[start[h]:stop[h]].tolist()
                ring.extend(w if x < y else w[::-1])
                mids.extend(im[start[h]:stop[h]].tolist())
        # the ring has collinear runs on two sides
        centres.append(pos[root[ring]].mean(axis=0))
        tris = [[n + len(centres) - 1, ring[i], ring[(i + 1) % len(ring)]] for i in range(len(ring))]
        out[fi] = tris[0]
        face_match[fi] = mids[0]
        fan += tris[1:]
        fan_m += [mids[0]] * (len(tris) - 1)
        fan_src += [fi] * (len(tris) - 1)
    extra_src = np.r_[one[rest_src], np.array(fan_src, dtype=np.int64)].astype(np.int64)
    by_face = np.argsort(extra_src, kind="stable")  # pieces in face order
    extra_f = np.r_[rest.reshape(-1, 3), np.array(fan, dtype=np.int64).reshape(-1, 3)].astype(np.int64)[by_face]
    extra_m = np.r_[face_match[one[rest_src]], np.array(fan_m, dtype=np.int64)].astype(np.int64)[by_face]
    extra_src = extra_src[by_face]
    remap = np.r_[root, np.arange(n, n + len(centres))]
    all_pos = np.r_[pos, np.array(centres).reshape(-1, 3)]
    new_f = remap[np.r_[out, extra_f]]
    blame = np.r_[face_match, extra_m]
    source = np.r_[np.arange(len(faces)), extra_src]
    blamed = np.flatnonzero(blame >= 0)
    bad = _faults(all_pos, new_f, blame, blamed, corner_normals(plan.orig[faces[source[blamed]]]))
    used = np.zeros(len(all_pos), dtype=bool)
    used[new_f.ravel()] = True
    new_id = np.cumsum(used) - 1
    vmap = np.where(used[root], new_id[root], -1)
    return (all_pos[used], new_id[new_f], vmap, extra_m, source[len(faces):]), bad


def _fan_from_opposite(faces: np.ndarray, split: np.ndarray, hit: np.ndarray, start: np.ndarray,
                       stop: np.ndarray, inserted: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Faces split on one edge x → y (corner c): the fan (z, x, w1), (z, w1, w2), …, (z, wk, y)
    from the opposite corner z over the vertices w inserted into that edge (listed from the
    lower id). returns : the first triangle of each face (f, 3), the others (t, 3), and the
    row of ``faces`` each of those came from (t,), in face order."""
    rows = np.arange(len(faces))
    c = np.argmax(split, axis=1)
    x, y, z = faces[rows, c], faces[rows, (c + 1) % 3], faces[rows, (c + 2) % 3]
    h = hit[rows, c]
    k = stop[h] - start[h]
    # the inserted vertices from x to y: w_j = inserted[start + j], or from the end when x > y
    j = ranges(np.zeros(len(k), dtype=np.int64), k)
    owner = np.repeat(rows, k)
    w = inserted[np.where(x[owner] < y[owner], start[h][owner] + j, stop[h][owner] - 1 - j)]
    # chain x, w1 … wk, y per face; triangle i is (z, chain[i], chain[i + 1])
    chain_start = np.cumsum(k + 2) - (k + 2)
    chain = np.empty(int((k + 2).sum()), dtype=np.int64)
    chain[chain_start] = x
    chain[chain_start + k + 1] = y
    chain[chain_start[owner] + 1 + j] = w
    tri_face = np.repeat(rows, k + 1)
    i = ranges(np.zeros(len(k), dtype=np.int64), k + 1)
    at = chain_start[tri_face] + i
    tris = np.stack([z[tri_face], chain[at], chain[at + 1]], axis=1)
    is_first = i == 0
    return tris[is_first], tris[~is_first], tri_face[~is_first]


def _faults(pos: np.ndarray, faces: np.ndarray, blame: np.ndarray, mine: np.ndarray, ref: np.ndarray) -> set[int]:
    """Matches (``blame`` ≥ 0, at the faces ``mine``) with a face that is degenerate, turned away from
    ``ref`` (len(mine), 3) (the normal of the input face it came from), or on an edge used twice in
    one direction or by more than two faces."""
    f = faces[mine]
    bad = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    new_n = corner_normals(pos[f])
    dot = np.einsum("ij,ij->i", new_n, ref)
    size = np.linalg.norm(new_n, axis=1) * np.linalg.norm(ref, axis=1)
    bad |= (size > 0) & (dot <= ZIP_FACE_COS * size) | (np.linalg.norm(new_n, axis=1) == 0)
    n = int(faces.max()) + 1 if len(faces) else 0
    nxt = np.roll(faces, -1, axis=1)
    directed = directed_edge_keys(faces, nxt, n).ravel()
    undirected = edge_keys(np.minimum(faces, nxt), np.maximum(faces, nxt), n).ravel()
    for keys, most in ((directed, 1), (undirected, 2)):
        _, inv, cnt = np.unique(keys, return_inverse=True, return_counts=True)
        over = np.asarray((cnt[inv] > most).reshape(-1, 3).any(axis=1), dtype=bool)
        bad |= over[mine]
    return {int(b) for b in np.unique(blame[mine[bad]])}
