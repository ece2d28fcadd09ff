"""Folds over a plane flat only to its noise (a jittered export or a scan), flattened and tented.

``unfold.py`` opens the folds over an exact plane by lifting their corners off it. A plane whose
points are jittered (by a few 1e-5 of the diagonal) defeats it twice: its faces' planes do not
agree to PLANE_TOLERANCE, and a triangle on the plane's points lies above some of its faces and
below others, so no small lift keeps it off them; and a fill over the sliver between a curved
face's coarse chord and the plane's fine arc has triangles with every corner on the arc, which no
lift of a corner opens. The union then cancels fold and flange and cuts the plane back to the
chord (up to the sagitta, several 1e-3 of the diagonal, off the input).

Here each such plane (the connected input faces within FLAT of a plane fitted to them) has its
points projected onto that plane (each moves by its jitter, at most FLAT); each fold's corners off
it (the curved side's) are raised to at least LIFT above it, on their own faces' side; and every
edge of a fold that lies in the plane without being an edge of the plane (a diagonal between two
arc points) is split at its midpoint raised LIFT to that side. The only fold edges left in the
plane are then the plane's own border edges, and every fold piece rises off the plane: a thin
wedge over the flange, no longer coincident with it. Exact planes are left to ``unfold.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import corner_normals, edge_keys, norm3
from worker.repair.holes.edges import vertex_faces
from worker.repair.match.tent_edges import split_plane_edges, spread_sides
from worker.repair.match.unfold import LIFT, PLANE_TOLERANCE, angles_overlap, vertex_pairs
from worker.repair.report import RemovedItem

# A plane flat to its noise: its points within this fraction of the diagonal of the plane fitted
# to them (a tenth of the faithful gate, several times a jittered export's noise).
FLAT = 1e-4
# A fold over a noisy plane: its unit normal against the plane's, dot product below this.
NOISY_OPPOSITE = -0.99


@dataclass(frozen=True)
class Tented:
    """vertices (n', 3) float64: the planes' points projected, fold corners raised, the split edges'
    midpoints appended; faces (m', 3) int64: each split face's first piece in its place, the others
    appended; flattened, raised: how many points moved onto a plane and off it; folds, splits: how
    many added triangles lay folded over a noisy plane, how many of their edges were split."""

    vertices: np.ndarray
    faces: np.ndarray
    flattened: int = 0
    raised: int = 0
    folds: int = 0
    splits: int = 0

    @property
    def removed(self) -> RemovedItem | None:
        """The report's entry (None: no fold over a noisy plane)."""
        if not self.folds:
            return None
        return RemovedItem(
            kind="fold_vertices_lifted", count=self.flattened + self.raised + self.splits,
            reason=f"{self.folds} added triangles lay folded over a plane flat only to its noise: its "
                   f"{self.flattened} points moved onto the plane fitted to them (at most {FLAT:g} of the diagonal), "
                   f"{self.raised} fold corners off it raised {LIFT:g} of the diagonal to their faces' side, and "
                   f"{self.splits} fold edges lying in the plane split at a midpoint raised as much, a tent",
        )


def tent_noisy_folds(vertices: np.ndarray, faces: np.ndarray, n_input: int) -> Tented:
    """Flatten the noisy planes under folded added triangles (faces[n_input:]) and tent the folds."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    none = Tented(v, f)
    if n_input >= len(f) or n_input == 0:
        return none
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    inp = f[:n_input]
    vface, ptr = vertex_faces(inp, len(v))
    t, g, _ = vertex_pairs(f, np.arange(n_input, len(f)), vface, ptr)
    if len(t) == 0:
        return none
    seeds = np.unique(g[_loosely_folded(v, f[t], inp[g])])
    planes = _noisy_planes(v, inp, seeds, diag)
    if not planes:
        return none
    folds, fold_plane = _folds_over(_flatten(v, inp, planes), f, t, g, planes)
    if len(folds) == 0:
        return none
    used = np.unique(fold_plane)  # the planes with a fold on them, the only ones moved
    planes = [planes[k] for k in used.tolist()]
    fold_plane = np.searchsorted(used, fold_plane)
    out = _flatten(v, inp, planes)
    flattened = int(np.any(out != v, axis=1).sum())
    return _tent(out, f, inp, (vface, ptr), folds, fold_plane, planes, diag, flattened)


def _flatten(v: np.ndarray, inp: np.ndarray, planes: list) -> np.ndarray:
    """The planes' points each moved the least that puts it on every plane it is a point of (a
    point on two planes, on their line; on two nearly parallel ones, on their mean; one that would
    move farther than FLAT stays)."""
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    ids = np.concatenate([np.unique(inp[region]) for region, _, _ in planes])
    normal = np.concatenate([np.tile(n, (len(np.unique(inp[r])), 1)) for r, n, _ in planes])
    offset = np.concatenate([np.full(len(np.unique(inp[r])), o) for r, _, o in planes])
    out = v.copy()
    order = np.argsort(ids, kind="stable")
    ids, normal, offset = ids[order], normal[order], offset[order]
    start = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    count = np.diff(np.r_[start, len(ids)])
    single = start[count == 1]
    out[ids[single]] -= (np.einsum("ij,ij->i", v[ids[single]], normal[single]) - offset[single])[:, None] * normal[single]
    for s0, c in zip(start[count > 1].tolist(), count[count > 1].tolist(), strict=True):
        n, o, vid = normal[s0:s0 + c], offset[s0:s0 + c], ids[s0]
        move = np.linalg.pinv(n, rcond=0.1) @ (o - n @ v[vid])  # the least move onto them all
        if np.linalg.norm(move) <= FLAT * diag:
            out[vid] += move
    return out


def _unit_normals(corners: np.ndarray) -> np.ndarray:
    n = corner_normals(corners)
    return n / np.maximum(norm3(n), 1e-300)[:, None]


def _loosely_folded(v: np.ndarray, ft: np.ndarray, fg: np.ndarray) -> np.ndarray:
    """(p,) bool: added triangle ft faces input triangle fg's way reversed, near its plane."""
    nt, ng = _unit_normals(v[ft]), _unit_normals(v[fg])
    dist = np.abs(np.einsum("ijk,ik->ij", v[ft] - v[fg][:, :1], ng)).max(axis=1)
    size = norm3(np.ptp(v[ft], axis=1))
    return (np.einsum("ij,ij->i", nt, ng) < NOISY_OPPOSITE) & (dist <= 1e-2 * size)


def _noisy_planes(v: np.ndarray, inp: np.ndarray, seeds: np.ndarray,
                  diag: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The planes around the seed faces, each (its input faces (r,) int64, unit normal, offset),
    whose points are within FLAT of it but not all within PLANE_TOLERANCE: exact planes are left to
    unfold.py, noisier ones (or curved faces) alone."""
    adjacency = _face_adjacency(inp)
    unit = _unit_normals(v[inp])
    taken = np.zeros(len(inp), bool)
    planes = []
    for seed in seeds[np.argsort(-norm3(corner_normals(v[inp[seeds]])), kind="stable")].tolist():
        if taken[seed]:
            continue
        # connected to the seed through faces facing its way (a jittered sliver's plane tilts by
        # its noise over its width: such faces are bridged by their distance to the fitted plane)
        facing = ~taken & (unit @ unit[seed] > -NOISY_OPPOSITE)
        facing[seed] = True
        region = _component(adjacency, facing, seed)
        for _ in range(4):
            normal, offset = _fit(v, inp[region])
            near = facing | (~taken & (np.abs(v[inp] @ normal - offset).max(axis=1) <= FLAT * diag))
            grown = _component(adjacency, near, seed)
            if np.array_equal(grown, region):
                break
            region = grown
        normal, offset = _fit(v, inp[region])
        taken[region] = True
        misfit = np.abs(v[np.unique(inp[region])] @ normal - offset).max()
        if len(region) >= 2 and PLANE_TOLERANCE * diag < misfit <= FLAT * diag:
            planes.append((region, normal, offset))
    return planes


def _face_adjacency(faces: np.ndarray):
    """The input faces' edge adjacency, a sparse (m, m) matrix."""
    from scipy.sparse import coo_matrix  # only on a fold over a noisy plane: a closed mesh imports no scipy

    m = len(faces)
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = edge_keys(e[:, 0], e[:, 1], int(faces.max()) + 1)
    owner = np.repeat(np.arange(m), 3)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    a, b = owner[order][:-1][same], owner[order][1:][same]
    return coo_matrix((np.ones(len(a), bool), (a, b)), shape=(m, m)).tocsr()


def _component(adjacency, keep: np.ndarray, seed: int) -> np.ndarray:
    """The faces kept that are connected to seed through edges of kept faces."""
    from scipy.sparse.csgraph import connected_components

    ids = np.flatnonzero(keep)
    sub = adjacency[ids][:, ids]
    _, label = connected_components(sub, directed=False)
    return ids[label == label[np.searchsorted(ids, seed)]]


def _fit(v: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit normal (oriented as the faces' area-weighted normal) and offset of the least-squares
    plane through the faces' points."""
    pts = v[np.unique(faces)]
    centre = pts.mean(axis=0)
    summed = corner_normals(v[faces]).sum(axis=0)
    if len(pts) >= 3:
        normal = np.linalg.svd(pts - centre, full_matrices=False)[2][2]
        normal = normal if normal @ summed >= 0 else -normal
    else:
        normal = summed / max(float(np.linalg.norm(summed)), 1e-300)
    return normal, float(normal @ centre)


def _folds_over(v: np.ndarray, f: np.ndarray, t: np.ndarray, g: np.ndarray,
                planes: list) -> tuple[np.ndarray, np.ndarray]:
    """The added faces folded over a flattened plane (unique, (k,) int64) and which plane each."""
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    which = np.full(max(int(r.max()) for r, _, _ in planes) + 1, -1)
    for k, (region, _, _) in enumerate(planes):
        which[region] = k
    p = np.where(g < len(which), which[np.minimum(g, len(which) - 1)], -1)
    keep = p >= 0
    t, g, p = t[keep], g[keep], p[keep]
    if len(t) == 0:
        return t, p
    normal = np.stack([planes[k][1] for k in range(len(planes))])[p]
    offset = np.array([planes[k][2] for k in range(len(planes))])[p]
    tri = v[f[t]]
    dist = np.abs(np.einsum("ijk,ik->ij", tri, normal) - offset[:, None]).max(axis=1)
    ok = (np.einsum("ij,ij->i", _unit_normals(tri), normal) < NOISY_OPPOSITE) & (dist <= FLAT * diag)
    apex = f[t][np.arange(len(t)), np.argmax(np.isin(f[t], f[g]), axis=1)]
    idx = np.flatnonzero(ok)
    ok[idx] = angles_overlap(v, f[t[idx]], f[g[idx]], apex[idx], normal[idx])
    t, first = np.unique(t[ok], return_index=True)
    return t, p[ok][first]


def _tent(v: np.ndarray, f: np.ndarray, inp: np.ndarray, around: tuple[np.ndarray, np.ndarray],
          folds: np.ndarray, fold_plane: np.ndarray, planes: list, diag: float, flattened: int) -> Tented:
    """Raise the folds' corners off their plane to LIFT at least, and split their edges lying in it."""
    lift = LIFT * diag
    on_plane = [np.zeros(len(v), bool) for _ in planes]
    for k, (region, _, _) in enumerate(planes):
        on_plane[k][inp[region].ravel()] = True

    def side_of(vid: int, k: int) -> float:
        """The side of plane k vertex vid's input faces lie on (0: on it, or none)."""
        vface, ptr = around
        if on_plane[k][vid] or ptr[vid] == ptr[vid + 1]:
            return 0.0
        return float(np.sign((v[inp[vface[ptr[vid]:ptr[vid + 1]]]] @ planes[k][1] - planes[k][2]).sum()))

    target: dict[int, float] = {}
    refused: set[int] = set()
    side = np.zeros(len(folds))
    for i, (ti, k) in enumerate(zip(folds.tolist(), fold_plane.tolist(), strict=True)):
        for vid in f[ti].tolist():
            s = side_of(vid, k)
            side[i] = side[i] or s
            if s == 0 or vid in refused:
                continue
            goal = s * max(s * (float(v[vid] @ planes[k][1]) - planes[k][2]), lift)
            if vid in target and target[vid] != goal:
                refused.add(vid)
                del target[vid]
                continue
            target[vid] = goal
    side = spread_sides(f, folds, side, lambda vid, i: side_of(vid, int(fold_plane[i])))
    out = v.copy()
    for vid, goal in target.items():
        k = int(fold_plane[np.flatnonzero((f[folds] == vid).any(axis=1))[0]])
        normal, offset = planes[k][1], planes[k][2]
        out[vid] += (goal - (out[vid] @ normal - offset)) * normal
    raised = sum(1 for vid in target if not np.array_equal(out[vid], v[vid]))
    mids, new_faces = split_plane_edges(out, f, inp, folds, fold_plane, side, on_plane, planes, lift)
    return Tented(np.vstack([out, mids]) if len(mids) else out, new_faces, flattened, raised, len(folds),
                  len(mids))
