"""Coplanar face pairs: each face is cut along the other's edges where they overlap.

Segal & Sequin, "Coplanar faces": two faces in one plane (within tolerance) do not cross along a
line; their overlap is bounded by pieces of their edges. Each edge of one face is clipped to the
other face (in the common plane, all pairs at once); the piece inside becomes a segment that cuts
that face, and splits the edge it lies along, so both faces bound the overlap by the same
vertices. The overlap is then one coincident patch on each side, decided by Table 1 in
classification. An edge running along an edge of the other face only splits both edges.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .endpoints import KIND_EDGE, KIND_VERTEX
from .geometry import F64, I64
from .narrow import NarrowResult
from .tolerances import Tolerances

KIND_CROSS = 3  # (3, edge, edge): two input edges crossing in a common plane (lower edge id first)


@dataclass(frozen=True)
class CoplanarSegments:
    """Segments s, as the narrow phase's: in face f[s] along edge onedge_g[s] of face g[s]."""

    f: I64
    g: I64
    key0: I64  # (s,3)
    key1: I64
    p0: F64  # (s,3)
    p1: F64
    onedge_f: I64  # edge of f the segment lies along (an edge on an edge), or -1
    onedge_g: I64


def _empty() -> CoplanarSegments:
    z = np.zeros(0, np.int64)
    return CoplanarSegments(z, z, np.zeros((0, 3), np.int64), np.zeros((0, 3), np.int64),
                            np.zeros((0, 3)), np.zeros((0, 3)), z, z)


def coplanar_segments(vertices: F64, faces: I64, face_edges: I64, normals: F64, pairs: I64,
                      tol: Tolerances) -> CoplanarSegments:
    """Both ways for each pair (k,2): the other face's edges clipped to the face."""
    shared = (faces[pairs[:, 0]][:, :, None] == faces[pairs[:, 1]][:, None, :]).any(axis=2).sum(axis=1)
    pairs = pairs[shared < 3]  # duplicates coincide whole: nothing to cut
    if len(pairs) == 0:
        return _empty()
    host = np.concatenate([pairs[:, 0], pairs[:, 1]])
    guest = np.concatenate([pairs[:, 1], pairs[:, 0]])
    host3, guest3 = np.repeat(host, 3), np.repeat(guest, 3)
    j = np.tile(np.arange(3), len(host))
    a_id, b_id = faces[guest3, j], faces[guest3, (j + 1) % 3]
    swap = a_id > b_id  # canonical direction: both faces of an edge compute its points alike
    a_id, b_id = np.where(swap, b_id, a_id), np.where(swap, a_id, b_id)
    edge_g = face_edges[guest3, j]
    a3, b3 = vertices[a_id], vertices[b_id]
    corners3 = vertices[faces[host3]]  # (r,3,3)
    ax1, ax2 = _projection(normals[host3])
    rows = np.arange(len(host3))
    a2 = np.column_stack([a3[rows, ax1], a3[rows, ax2]])
    b2 = np.column_stack([b3[rows, ax1], b3[rows, ax2]])
    c2 = np.stack([corners3[rows, :, ax1], corners3[rows, :, ax2]], axis=2)  # (r,3,2)
    da, db = _inside_distances(c2, a2), _inside_distances(c2, b2)  # (r,3) > 0 inside
    da = np.where(np.abs(da) <= tol.merge, 0.0, da)
    db = np.where(np.abs(db) <= tol.merge, 0.0, db)
    along = (da == 0) & (db == 0)
    out = ((da <= 0) & (db <= 0) & ~along).any(axis=1)
    enter = (da < 0) & (db > 0)
    leave = (da > 0) & (db < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = da / (da - db)
    t_lo = np.where(enter, t, 0.0).max(axis=1)
    t_hi = np.where(leave, t, 1.0).min(axis=1)
    k_lo = np.where(enter.any(axis=1), np.argmax(np.where(enter, t, -1.0), axis=1), -1)
    k_hi = np.where(leave.any(axis=1), np.argmin(np.where(leave, t, 2.0), axis=1), -1)
    length = np.linalg.norm(b3 - a3, axis=1)
    cut = ~out & ~along.any(axis=1) & ((t_hi - t_lo) * length > tol.merge)
    parts = [_inside_pieces(cut, host3, guest3, edge_g, a_id, b_id, a3, b3, t_lo, t_hi, k_lo, k_hi,
                            faces, face_edges, corners3, tol)]
    parts.append(_along_pieces(along, host3, guest3, edge_g, a_id, b_id, vertices, faces, face_edges, tol))
    return CoplanarSegments(*(np.concatenate([getattr(p, name) for p in parts]) for name in
                              ("f", "g", "key0", "key1", "p0", "p1", "onedge_f", "onedge_g")))


def _projection(normal: F64) -> tuple[I64, I64]:
    """Axes of the projection dropping each normal's dominant axis, its face counter-clockwise."""
    dom = np.argmax(np.abs(normal), axis=1)
    positive = normal[np.arange(len(normal)), dom] > 0
    return np.where(positive, (dom + 1) % 3, (dom + 2) % 3), np.where(positive, (dom + 2) % 3, (dom + 1) % 3)


def _inside_distances(c2: F64, p: F64) -> F64:
    """Signed distance (r,3) of p (r,2) to each edge k of the counter-clockwise triangle c2 (r,3,2)."""
    e = c2[:, [1, 2, 0]] - c2
    rel = p[:, None, :] - c2
    ln = np.linalg.norm(e, axis=2)
    return (e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]) / np.where(ln > 0, ln, 1.0)


def _end_keys(t: F64, k: I64, end_id: I64, p: F64, host: I64, edge_g: I64, faces: I64, face_edges: I64,
              corners3: F64, tol: Tolerances) -> I64:
    """Key of each end: the guest vertex where the edge does not cross the host's boundary, else the
    host corner within tolerance, else the crossing of the two edges."""
    keys = np.zeros((len(t), 3), np.int64)
    keys[:, 1] = end_id
    crossing = k >= 0
    near = np.linalg.norm(corners3 - p[:, None, :], axis=2)
    corner = np.argmin(near, axis=1)
    at_corner = crossing & (near[np.arange(len(t)), corner] <= tol.merge)
    keys[at_corner, 1] = faces[host[at_corner], corner[at_corner]]
    edge = crossing & ~at_corner
    edge_h = face_edges[host[edge], k[edge]]
    keys[edge, 0] = KIND_CROSS
    keys[edge, 1] = np.minimum(edge_g[edge], edge_h)
    keys[edge, 2] = np.maximum(edge_g[edge], edge_h)
    keys[~edge, 0] = KIND_VERTEX
    return keys


def _inside_pieces(sel: np.ndarray, host: I64, guest: I64, edge_g: I64, a_id: I64, b_id: I64, a3: F64, b3: F64,
                   t_lo: F64, t_hi: F64, k_lo: I64, k_hi: I64, faces: I64, face_edges: I64, corners3: F64,
                   tol: Tolerances) -> CoplanarSegments:
    """The guest edges' pieces inside the host: segments cutting the host, along the guest's edge."""
    h, e = host[sel], edge_g[sel]
    p0 = a3[sel] + (b3[sel] - a3[sel]) * t_lo[sel, None]
    p1 = a3[sel] + (b3[sel] - a3[sel]) * t_hi[sel, None]
    key0 = _end_keys(t_lo[sel], k_lo[sel], a_id[sel], p0, h, e, faces, face_edges, corners3[sel], tol)
    key1 = _end_keys(t_hi[sel], k_hi[sel], b_id[sel], p1, h, e, faces, face_edges, corners3[sel], tol)
    return CoplanarSegments(h, guest[sel], key0, key1, p0, p1, np.full(len(h), -1, np.int64), e)


def _along_pieces(along: np.ndarray, host: I64, guest: I64, edge_g: I64, a_id: I64, b_id: I64, vertices: F64,
                  faces: I64, face_edges: I64, tol: Tolerances) -> CoplanarSegments:
    """A guest edge running along a host edge: their overlap, which splits both edges (no cut)."""
    r, k = np.nonzero(along)
    if len(r) == 0:
        return _empty()
    h = host[r]
    c0, c1 = faces[h, k], faces[h, (k + 1) % 3]
    a = vertices[a_id[r]]
    d = vertices[b_id[r]] - a
    ll = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    s0 = np.einsum("ij,ij->i", vertices[c0] - a, d) / ll
    s1 = np.einsum("ij,ij->i", vertices[c1] - a, d) / ll
    # ends of the overlap on the guest edge's parameter: [max(0, min s), min(1, max s)]
    lo_c = np.where(s0 <= s1, c0, c1)
    hi_c = np.where(s0 <= s1, c1, c0)
    s_lo, s_hi = np.minimum(s0, s1), np.maximum(s0, s1)
    lo_is_a, hi_is_b = s_lo <= 0.0, s_hi >= 1.0
    lo_id = np.where(lo_is_a, a_id[r], lo_c)
    hi_id = np.where(hi_is_b, b_id[r], hi_c)
    keep = (np.minimum(s_hi, 1.0) - np.maximum(s_lo, 0.0)) * np.sqrt(ll) > tol.merge
    keep &= (lo_id != hi_id) & (face_edges[h, k] != edge_g[r])  # an edge the two faces share splits nothing
    r, h, k, lo_id, hi_id = r[keep], h[keep], k[keep], lo_id[keep], hi_id[keep]
    key0 = np.column_stack([np.full(len(r), KIND_VERTEX), lo_id, np.zeros(len(r), np.int64)])
    key1 = np.column_stack([np.full(len(r), KIND_VERTEX), hi_id, np.zeros(len(r), np.int64)])
    return CoplanarSegments(h, guest[r], key0, key1, vertices[lo_id], vertices[hi_id], face_edges[h, k], edge_g[r])


def with_coplanar(nr: NarrowResult, cs: CoplanarSegments, face_edges: I64, tol: Tolerances) -> NarrowResult:
    """The narrow phase's segments followed by the coplanar ones; each crossing of two edges in a
    common plane hinted to be the same point as those edges' crossings of the other faces' planes."""
    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a, b.astype(a.dtype)])

    ha, hb, pa, pb = _crossing_aliases(nr, cs, face_edges, tol)
    return replace(nr, seg_f=cat(nr.seg_f, cs.f), seg_g=cat(nr.seg_g, cs.g), key0=cat(nr.key0, cs.key0),
                   key1=cat(nr.key1, cs.key1), p0=cat(nr.p0, cs.p0), p1=cat(nr.p1, cs.p1),
                   onedge_f=cat(nr.onedge_f, cs.onedge_f), onedge_g=cat(nr.onedge_g, cs.onedge_g),
                   hint_a=cat(nr.hint_a, ha), hint_b=cat(nr.hint_b, hb), hint_pa=cat(nr.hint_pa, pa),
                   hint_pb=cat(nr.hint_pb, pb))


def _crossing_aliases(nr: NarrowResult, cs: CoplanarSegments, face_edges: I64,
                      tol: Tolerances) -> tuple[I64, I64, F64, F64]:
    """Pairs of keys naming one point: edge a crossing edge b in a common plane (3, a, b) is where a
    crosses the plane of each other face of b ((1, a, face), found by the transversal pairs), and
    the other way round. Computed apart (one in the plane, within the face tolerance, the other on a
    transversal plane) the two can land further apart than the merge radius: unshared, they leave
    the cuts of the faces around both edges open. Linked up to the maximum vertex tolerance."""
    z = np.zeros((0, 3), np.int64)
    keys = np.concatenate([cs.key0, cs.key1])
    pts = np.concatenate([cs.p0, cs.p1])
    cross = keys[:, 0] == KIND_CROSS
    edge_keys = np.concatenate([nr.key0, nr.key1])
    on_plane = edge_keys[:, 0] == KIND_EDGE
    if not cross.any() or not on_plane.any():
        return z, z, np.zeros((0, 3)), np.zeros((0, 3))
    ck, first = np.unique(keys[cross], axis=0, return_index=True)
    cp = pts[cross][first]
    ek, efirst = np.unique(edge_keys[on_plane], axis=0, return_index=True)
    ep = np.concatenate([nr.p0, nr.p1])[on_plane][efirst]
    m = len(face_edges)
    # faces of each edge, sorted by edge
    flat = face_edges.ravel()
    order = np.argsort(flat, kind="stable")
    by_edge, face_of = flat[order], order // 3
    rows, want = [], []
    for along, other in ((1, 2), (2, 1)):
        lo = np.searchsorted(by_edge, ck[:, other], side="left")
        hi = np.searchsorted(by_edge, ck[:, other], side="right")
        owner = np.repeat(np.arange(len(ck)), hi - lo)
        pos = np.arange(int((hi - lo).sum())) - np.repeat(np.cumsum(hi - lo) - (hi - lo), hi - lo)
        rows.append(owner)
        want.append(ck[owner, along] * m + face_of[lo[owner] + pos])
    owner, code = np.concatenate(rows), np.concatenate(want)
    ecode = ek[:, 1] * m + ek[:, 2]
    srt = np.argsort(ecode)
    at = np.clip(np.searchsorted(ecode[srt], code), 0, max(len(ecode) - 1, 0))
    found = ecode[srt][at] == code
    owner, match = owner[found], srt[at[found]]
    near = np.linalg.norm(cp[owner] - ep[match], axis=1) <= tol.max_vertex
    owner, match = owner[near], match[near]
    return ck[owner], ek[match], cp[owner], ep[match]


def onedge_checked(nr: NarrowResult, vertices: F64, edges: I64, tol: Tolerances) -> NarrowResult:
    """The narrow phase's segments with each claim "lies along edge e of the face" kept only where both
    ends lie within the maximum vertex tolerance of e. On nearly coplanar faces (each with an edge in
    the other's plane, the two edges a thin wedge apart) the interval along the planes' line reaches
    the other face's vertex, off the edge by the wedge's width: along that edge it would put the
    vertex on it and leave the face uncut; across the face it is a cut like any other."""
    def along(onedge: I64) -> np.ndarray:
        ok = onedge >= 0
        if not ok.any():
            return ok
        a, b = vertices[edges[onedge[ok], 0]], vertices[edges[onedge[ok], 1]]
        d = b - a
        ll = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        far = np.zeros(int(ok.sum()), bool)
        for p in (nr.p0[ok], nr.p1[ok]):
            t = np.clip(np.einsum("ij,ij->i", p - a, d) / ll, 0.0, 1.0)
            far |= np.linalg.norm(a + d * t[:, None] - p, axis=1) > tol.max_vertex
        out = ok.copy()
        out[ok] = ~far
        return out

    keep_f, keep_g = along(nr.onedge_f), along(nr.onedge_g)
    if (keep_f == (nr.onedge_f >= 0)).all() and (keep_g == (nr.onedge_g >= 0)).all():
        return nr
    return replace(nr, onedge_f=np.where(keep_f, nr.onedge_f, -1), onedge_g=np.where(keep_g, nr.onedge_g, -1))

