"""Classification: patches of the cut surface bounded by intersection edges, one point-in-solid
query per patch (generalized winding number of each input solid), coplanar patches by Table 1.

Paper, "Solid modeling": membership from the cuts propagated across shared edges is, here, the
patch (faces joined across edges that are not intersection edges); a patch's inside and outside
are evaluated once, at the incentre of its best triangle, from the winding numbers with the
patch's own plane counted as the ±1/2 jump it is. Coincident coplanar patches of two solids get
the same verdict; Table 1's "keep one" is then "keep the lowest shell's".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import F64, I64, B, edge_components, edge_table, solid_angles
from .narrow import Flag, pt
from .tolerances import Tolerances

# Query points x input triangles evaluated per block (bounds memory at ~ 10 arrays of this size).
WINDING_BLOCK = 1_000_000
# A winding number further than this from an integer means the solids are not closed there.
WINDING_SLACK = 0.05


@dataclass
class Patches:
    label: I64  # (t,) patch per output triangle
    count: int
    w_front: F64  # (p, k) winding number of each solid just in front of (normal side) each patch
    w_back: F64
    coincident_shell_min: I64  # (p,) lowest other shell coincident with the patch, or max int
    shell: I64  # (p,) shell of the patch's representative face


def find_patches(triangles: I64, source: I64, separators: I64, face_shell: I64) -> tuple[I64, int]:
    """Label triangles by patch: joined across edges with two faces of one shell that are not separators."""
    edges, fe = edge_table(triangles)
    count = np.bincount(fe.ravel(), minlength=len(edges))
    split = count != 2
    if len(separators):
        key = edges[:, 0] * (edges.max() + 1) + edges[:, 1]
        skey = separators[:, 0] * (edges.max() + 1) + separators[:, 1]
        split |= np.isin(key, skey)
    # faces of different input shells meeting at an edge are separate patches
    flat = fe.ravel()
    shells = face_shell[source][np.repeat(np.arange(len(triangles)), 3)]
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(len(edges)))
    s_sorted = shells[order]
    lo = np.minimum.reduceat(s_sorted, starts)
    hi = np.maximum.reduceat(s_sorted, starts)
    split |= lo != hi
    label = edge_components(triangles, split, fe)
    _, label = np.unique(label, return_inverse=True)
    return label.astype(np.int64), int(label.max()) + 1 if len(label) else 0


def classify_patches(
    coords: F64, triangles: I64, source: I64, label: I64, n_patches: int,
    in_vertices: F64, in_faces: I64, face_solid: I64, face_shell: I64, n_solids: int,
    tol: Tolerances, flags: list[Flag],
) -> Patches:
    """Winding numbers of every solid in front of and behind each patch."""
    tri = coords[triangles]
    e = np.linalg.norm(tri[:, [1, 2, 0]] - tri[:, [2, 0, 1]], axis=2)  # side opposite each corner
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    inradius = area2 / np.maximum(e.sum(axis=1), 1e-300)
    order = np.lexsort((-inradius, label))
    heads = order[np.concatenate([[True], label[order][1:] != label[order][:-1]])]
    rep = np.empty(n_patches, np.int64)
    rep[label[heads]] = heads
    q = (tri[rep] * e[rep][:, :, None]).sum(axis=1) / e[rep].sum(axis=1)[:, None]
    nq = cross[rep] / np.maximum(area2[rep], 1e-300)[:, None]
    src_face = source[rep]

    itri = in_vertices[in_faces]
    icross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    iarea2 = np.linalg.norm(icross, axis=1)
    inorm = icross / np.maximum(iarea2, 1e-300)[:, None]
    ioff = np.einsum("ij,ij->i", inorm, itri[:, 0])
    m = len(in_faces)
    base = np.zeros((n_patches, n_solids))
    coin = np.zeros((n_patches, n_solids))
    cmin = np.full(n_patches, np.iinfo(np.int64).max, np.int64)
    block = max(1, WINDING_BLOCK // max(m, 1))
    for s0 in range(0, n_patches, block):
        sl = slice(s0, min(n_patches, s0 + block))
        qs = q[sl]
        omega = solid_angles(qs, itri) / (4 * np.pi)
        dist = qs @ inorm.T - ioff[None, :]
        slab = np.abs(dist) <= tol.face
        slab &= iarea2[None, :] > 0
        weight = np.zeros_like(omega)
        if slab.any():
            pi, ti = np.nonzero(slab)
            w = _coverage(qs[pi], itri[ti], inorm[ti], tol)
            weight[pi, ti] = w
            ambiguous = (w > 0) & (w < 1) & (w != 0.5)
            for i in np.flatnonzero(ambiguous)[:20]:
                flags.append(Flag("winding_ambiguous", [int(src_face[s0 + pi[i]]), int(ti[i])],
                                  pt(qs[pi[i]]), "query point on a coplanar vertex"))
        omega = np.where(slab, 0.0, omega)
        sign = np.sign(nq[sl] @ inorm.T)
        for k in range(n_solids):
            mine = face_solid == k
            base[sl, k] = omega[:, mine].sum(axis=1)
            coin[sl, k] = (weight[:, mine] * sign[:, mine]).sum(axis=1)
        own = face_shell[src_face[sl]]
        other = (weight > 0) & (face_shell[None, :] != own[:, None])
        if other.any():
            shells = np.where(other, face_shell[None, :], np.iinfo(np.int64).max)
            cmin[sl] = shells.min(axis=1)
    w_front = base - 0.5 * coin
    w_back = base + 0.5 * coin
    off = np.abs(w_front - np.round(w_front)) > WINDING_SLACK
    for i in np.flatnonzero(off.any(axis=1))[:20]:
        flags.append(Flag("winding_not_integer", [int(src_face[i])], pt(q[i]),
                          f"winding numbers {np.round(w_front[i], 3).tolist()}: an input is not closed here"))
    return Patches(label=label, count=n_patches, w_front=w_front, w_back=w_back, coincident_shell_min=cmin,
                   shell=face_shell[src_face])


def _coverage(q: F64, tri: F64, n: F64, tol: Tolerances) -> F64:
    """How much of q's neighbourhood in the plane a coplanar triangle covers: 1 inside, 1/2 on an edge, 0 out."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    out = np.zeros(len(q))
    dists = []
    for p0, p1 in ((a, b), (b, c), (c, a)):
        edge = p1 - p0
        side = np.einsum("ij,ij->i", np.cross(edge, q - p0), n)
        length = np.linalg.norm(edge, axis=1)
        dists.append(side / np.maximum(length, 1e-300))  # > 0 inside
    d = np.stack(dists, axis=1)
    inside = np.all(d > tol.vertex, axis=1)
    near = np.abs(d) <= tol.vertex
    on_edge = (near.sum(axis=1) == 1) & np.all((d > tol.vertex) | near, axis=1)
    on_vertex = (near.sum(axis=1) >= 2) & np.all((d > tol.vertex) | near, axis=1)
    out[inside] = 1.0
    out[on_edge] = 0.5
    out[on_vertex] = 0.25  # flagged by the caller
    return out


def select_faces(patches: Patches, op: str) -> tuple[B, B, B]:
    """Per patch: keep, flip, and dropped-as-coplanar-duplicate, for op in resolve/union/intersection/difference."""
    inside_f = patches.w_front >= 0.5
    inside_b = patches.w_back >= 0.5
    if op == "resolve":
        mf = patches.w_front.sum(axis=1) >= 0.5
        mb = patches.w_back.sum(axis=1) >= 0.5
    elif op == "union":
        mf, mb = inside_f.any(axis=1), inside_b.any(axis=1)
    elif op == "intersection":
        mf, mb = inside_f.all(axis=1), inside_b.all(axis=1)
    elif op == "difference":
        mf = inside_f[:, 0] & ~inside_f[:, 1:].any(axis=1)
        mb = inside_b[:, 0] & ~inside_b[:, 1:].any(axis=1)
    else:
        raise ValueError(f"unknown operation {op!r}")
    keep = mf != mb
    flip = mf & ~mb
    # Table 1: coincident patches that survive are duplicates of each other; keep the lowest shell's
    dup = keep & (patches.coincident_shell_min < patches.shell)
    return keep & ~dup, flip, dup
