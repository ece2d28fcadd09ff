"""The sides folds over a flattened plane rise to, and their edges in it split at raised midpoints
(``flange.py``): after the splits the only fold edges left in the plane are its own border edges.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import edge_keys


def spread_sides(f: np.ndarray, folds: np.ndarray, side: np.ndarray, side_of) -> np.ndarray:
    """Each fold's side from its own corners off the plane, else from those of a face across one of
    its edges (a wall, a fill), else from a fold it shares an edge with. side_of(vertex, fold) → ±1, 0."""
    side = side.copy()
    nv = int(f.max()) + 1
    key = edge_keys(f[:, [0, 1, 2]], f[:, [1, 2, 0]], nv)  # (m, 3)
    edges = key[folds]
    near = np.flatnonzero(np.isin(key, edges).any(axis=1))
    across: dict[int, list[int]] = {}
    for face, keys in zip(near.tolist(), key[near].tolist(), strict=True):
        for k in keys:
            across.setdefault(k, []).append(face)
    fold_of = {int(t): i for i, t in enumerate(folds.tolist())}
    for i in np.flatnonzero(side == 0).tolist():
        corners = [vid for k in edges[i].tolist() for o in across[k] if o not in fold_of for vid in f[o].tolist()]
        side[i] = next((s for s in (side_of(vid, i) for vid in corners) if s != 0), 0.0)
    for _ in range(len(folds)):
        changed = False
        for i in np.flatnonzero(side == 0).tolist():
            known = [side[fold_of[o]] for k in edges[i].tolist() for o in across[k] if o in fold_of]
            known = [s for s in known if s != 0]
            if known:
                side[i], changed = known[0], True
        if not changed:
            break
    return side


def split_plane_edges(v: np.ndarray, f: np.ndarray, inp: np.ndarray, folds: np.ndarray, fold_plane: np.ndarray,
                       side: np.ndarray, on_plane: list, planes: list,
                       lift: float) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints (s, 3) of the folds' edges in their plane but no input face's, raised lift to the
    fold's side; faces with every added face on such an edge split there (pieces appended)."""
    nv = len(v)
    input_edges = set(edge_keys(inp[:, [0, 1, 2]].ravel(), inp[:, [1, 2, 0]].ravel(), nv).tolist())
    mid_of: dict[int, int] = {}
    mids: list[np.ndarray] = []
    for ti, k, s in zip(folds.tolist(), fold_plane.tolist(), side.tolist(), strict=True):
        if s == 0:
            continue
        tri = f[ti].tolist()
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = min(a, b) * nv + max(a, b)
            if key in mid_of or key in input_edges or not (on_plane[k][a] and on_plane[k][b]):
                continue
            mid_of[key] = nv + len(mids)
            mids.append(0.5 * (v[a] + v[b]) + s * lift * planes[k][1])
    if not mids:
        return np.zeros((0, 3)), f
    n_input = len(inp)
    kept, extra = f.copy(), []
    for fi in range(n_input, len(f)):
        pieces = _split_face(f[fi].tolist(), mid_of, nv)
        if pieces is not None:
            kept[fi] = pieces[0]
            extra.extend(pieces[1:])
    return np.stack(mids), np.vstack([kept, np.array(extra, dtype=np.int64).reshape(-1, 3)])


def _split_face(tri: list[int], mid_of: dict[int, int], nv: int) -> list[list[int]] | None:
    """The pieces of triangle tri with its edges in mid_of split at their midpoints (None: none)."""
    m = [mid_of.get(min(a, b) * nv + max(a, b), -1) for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0]))]
    count = sum(x >= 0 for x in m)
    if count == 0:
        return None
    a, b, c = tri
    if count == 3:
        return [[a, m[0], m[2]], [m[0], b, m[1]], [m[2], m[1], c], [m[0], m[1], m[2]]]
    r = next(i for i in range(3) if m[i] >= 0 and (count == 1 or m[(i + 1) % 3] >= 0))
    a, b, c = tri[r], tri[(r + 1) % 3], tri[(r + 2) % 3]  # edge ab split, and bc when two are
    mab = m[r]
    if count == 1:
        return [[a, mab, c], [mab, b, c]]
    mbc = m[(r + 1) % 3]
    return [[mab, b, mbc], [a, mab, mbc], [a, mbc, c]]
