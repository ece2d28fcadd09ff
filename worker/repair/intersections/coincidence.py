"""Coincident faces at a patch's point: which other faces lie on it, and what each body's faces
there do to the winding number (Table 1's matching contours, and where bodies only touch).

A patch is cut along every coplanar face's edges (coplanar.py), so a face coplanar with it
either covers its point or not. Summing the covering faces' orientations per body (a group of
shells joined by crossings) gives each body's jump across the plane: a body whose jump is +1 is
inside just behind the patch, one at -1 just in front. When those jumps account for the whole
winding number on both sides, the bodies on the two sides are different and only touch there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import F64, I64, B, expand_ranges
from .tolerances import Tolerances

NONE = np.iinfo(np.int64).max


@dataclass(frozen=True)
class Coincidence:
    """Per patch (p,): q lies on a coplanar face of another shell, of its own shell; the sum of the
    positive per-body jumps (bodies inside behind the patch) and of the negative ones (in front),
    the patch's own face included; the lowest other shell with a face on q facing the same way."""

    on_other: B
    on_own: B
    behind: I64
    in_front: I64
    same_way_min: I64


def coincident_faces(q: F64, nq: F64, src_face: I64, itri: F64, face_shell: I64, shell_body: I64 | None,
                     coplanar: I64 | None, tol: Tolerances) -> Coincidence:
    """The coplanar faces of the input pairs coplanar (c,2) covering each patch point q (p,3) of
    normal nq lying on input face src_face; shell_body (shells,) names each shell's body (None: each
    shell its own)."""
    n_p = len(q)
    none = np.full(n_p, NONE, np.int64)
    zero = np.zeros(n_p, np.int64)
    empty = Coincidence(np.zeros(n_p, bool), np.zeros(n_p, bool), zero, zero, none)
    if coplanar is None or len(coplanar) == 0 or n_p == 0:
        return empty
    pairs = np.concatenate([coplanar, coplanar[:, ::-1]])
    pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    lo = np.searchsorted(pairs[:, 0], src_face, side="left")
    hi = np.searchsorted(pairs[:, 0], src_face, side="right")
    patch, pos = expand_ranges(lo, hi - lo)
    other = pairs[pos, 1]
    g = itri[other]
    n = np.cross(g[:, 1] - g[:, 0], g[:, 2] - g[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    near = np.abs(np.einsum("ij,ij->i", q[patch] - g[:, 0], n)) <= tol.face
    cover = np.zeros(len(patch))
    cover[near] = plane_coverage(q[patch[near]], g[near], n[near], tol)
    hit = cover > 0
    patch, other, cover, n = patch[hit], other[hit], cover[hit], n[hit]
    own_shell = face_shell[src_face]
    same = face_shell[other] == own_shell[patch]
    on_other, on_own = np.zeros(n_p, bool), np.zeros(n_p, bool)
    on_other[patch[~same]] = True
    on_own[patch[same]] = True
    sign = np.sign(np.einsum("ij,ij->i", n, nq[patch]))
    same_way_min = none.copy()
    mine = ~same & (sign > 0)
    np.minimum.at(same_way_min, patch[mine], face_shell[other[mine]])
    # per (patch, body): the covering faces' signed coverage, the patch's own face counting +1
    body = np.arange(int(face_shell.max()) + 1) if shell_body is None else shell_body
    touched = np.flatnonzero(on_other | on_own)
    rows = np.concatenate([patch, touched])
    bodies = np.concatenate([body[face_shell[other]], body[own_shell[touched]]])
    weight = np.concatenate([sign * cover, np.ones(len(touched))])
    key = rows * (int(body.max()) + 1) + bodies
    uniq, inverse = np.unique(key, return_inverse=True)
    jump = np.rint(np.bincount(inverse, weights=weight)).astype(np.int64)
    owner = uniq // (int(body.max()) + 1)
    behind = np.bincount(owner, weights=np.maximum(jump, 0), minlength=n_p).astype(np.int64)
    in_front = np.bincount(owner, weights=np.maximum(-jump, 0), minlength=n_p).astype(np.int64)
    return Coincidence(on_other, on_own, behind, in_front, same_way_min)


@dataclass(frozen=True)
class SlabPairs:
    """Which faces may lie in the slab of a point on a face, decided once per face pair (Table 1):
    the narrow phase judged every pair of faces in paired (m,) near each other, except two of one
    solid (group, or None) in a Boolean of several, and keys lists those it found coplanar. A judged
    pair that is not coplanar and has a vertex clearly off the other's plane (beyond the band, in
    units of the face tolerance, where propagate.py calls sheets ambiguous) meets at a real angle:
    never coincident, at any piece. The rest (faces within that band of each other, whose vertices
    the narrow phase decided by their centres; pairs it did not judge, a face too narrow for the
    broad phase) are left to the point's distance."""

    keys: I64  # sorted min * m + max of the coplanar pairs
    paired: B
    group: I64 | None

    @classmethod
    def of(cls, coplanar: I64, paired: B, group: I64 | None) -> SlabPairs:
        m = len(paired)
        a, b = np.minimum(coplanar[:, 0], coplanar[:, 1]), np.maximum(coplanar[:, 0], coplanar[:, 1])
        return cls(np.unique(a.astype(np.int64) * m + b), paired, group)

    def may_coincide(self, f: I64, g: I64, itri: F64, inorm: F64, ioff: F64, band: float) -> B:
        """(n,) face g may be in the slab of a point on face f: not a judged pair of faces at a real angle."""
        key = np.minimum(f, g).astype(np.int64) * len(self.paired) + np.maximum(f, g)
        at = np.clip(np.searchsorted(self.keys, key), 0, max(len(self.keys) - 1, 0))
        coplanar = self.keys[at] == key if len(self.keys) else np.zeros(len(key), bool)
        judged = self.paired[f] & self.paired[g] & (f != g) & ~coplanar
        if self.group is not None:
            judged &= self.group[f] != self.group[g]
        i = np.flatnonzero(judged)
        off_g = np.abs(np.einsum("ijk,ik->ij", itri[f[i]], inorm[g[i]]) - ioff[g[i]][:, None]).max(axis=1)
        off_f = np.abs(np.einsum("ijk,ik->ij", itri[g[i]], inorm[f[i]]) - ioff[f[i]][:, None]).max(axis=1)
        out = np.ones(len(f), bool)
        out[i] = np.maximum(off_g, off_f) <= band
        return out


def plane_coverage(q: F64, tri: F64, n: F64, tol: Tolerances) -> F64:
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


# A point just off an identical piece, on either side, at this fraction of its inradius: clear of the
# planes of the faces crossing it along its edges.
OFF_PIECE = 0.1


def one_of_identical(coords: F64, triangles: I64, source: I64, keep: B, flip: B, tri_in: F64,
                     slab: float, coincident: B) -> tuple[B, B]:
    """keep (t,) and flip (t,) with Table 1's "keep one" for coincident faces of one orientation applied
    to identical pieces: triangles (t,3) on the same three points, facing the same way, of several
    input faces (source (t,) into tri_in (m,3,3)). The cut makes them where two faces meet at so small
    an angle that the narrow phase finds them crossing, not coplanar: each piece's winding numbers
    then miss the others' jumps (the other face lies out of its slab), and all or none of them were
    kept. Each group is decided once, by the input's winding number just off the piece on either side
    (OFF_PIECE of its inradius): the first piece kept, facing out, where exactly one side is inside
    (|w| >= 3/4, resolve's nonzero rule), the others dropped. A group whose points off it are not
    clear (beyond the slab) of each of its input faces' planes on the proper side (a sliver between
    faces that part by more than its width) keeps its pieces' own verdicts, as does one with a piece
    the classification found coincident with another face (coincident (t,) bool: Table 1 decided it,
    a contact of two bodies included), but for one copy at most of those kept."""
    lowest = np.argmin(triangles, axis=1)[:, None]
    rolled = np.take_along_axis(triangles, (lowest + np.arange(3)) % 3, axis=1)  # one cycle, one row
    _, first, inverse, count = np.unique(rolled, axis=0, return_index=True, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    repeated = np.flatnonzero(count > 1)
    if len(repeated) == 0:
        return keep, flip
    from .geometry import winding_numbers

    t = coords[triangles[first[repeated]]]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    unit = cross / np.maximum(area2, 1e-300)[:, None]
    off = (OFF_PIECE * area2 / np.maximum(np.linalg.norm(t[:, [1, 2, 0]] - t, axis=2).sum(axis=1), 1e-300))[:, None] * unit
    above, below = t.mean(axis=1) + off, t.mean(axis=1) - off
    member = np.flatnonzero(np.isin(inverse, repeated))
    group = np.searchsorted(repeated, inverse[member])
    src = tri_in[source[member]]
    n_src = np.cross(src[:, 1] - src[:, 0], src[:, 2] - src[:, 0])
    n_src /= np.maximum(np.linalg.norm(n_src, axis=1), 1e-300)[:, None]
    side = np.sign(np.einsum("ij,ij->i", n_src, unit[group]))
    clear = (side * np.einsum("ij,ij->i", above[group] - src[:, 0], n_src) > slab) & (
        side * np.einsum("ij,ij->i", below[group] - src[:, 0], n_src) < -slab)
    sure = np.bincount(group, weights=~clear | coincident[member], minlength=len(repeated)) == 0
    w = winding_numbers(np.concatenate([above[sure], below[sure]]), tri_in)
    front, back = np.split(np.abs(w) >= 0.75, 2)
    keep, flip = keep.copy(), flip.copy()
    decided = member[sure[group]]
    keep[decided] = False
    head = first[repeated[sure]]
    keep[head], flip[head] = front != back, front & ~back
    # the rest keep their verdicts, but two copies of one face facing one way bound nothing twice
    rest = member[~sure[group]]
    kept = rest[keep[rest]]
    _, once = np.unique(inverse[kept], return_index=True)
    keep[kept] = False
    keep[kept[once]] = True
    return keep, flip
