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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.geometry import norm3

from .budget import WorkBudget
from .coincidence import SlabPairs, coincident_faces, expand_ranges, plane_coverage
from .geometry import F64, I64, B, compact_labels, edge_table
from .narrow import Flag, pt
from .propagate import AMBIGUOUS_GAP, edge_relations, propagate
from .tolerances import Tolerances
from .winding import FAR_FACTOR, face_clusters, far_field, solid_angle_pairs

# Query points x clusters (or point-face pairs) evaluated per block (bounds memory).
WINDING_BLOCK = 1_000_000
# Pairs whose solid angles are computed at once within a chunk of WINDING_BLOCK.
SOLID_ANGLE_BLOCK = 1 << 17
# A winding number further than this from an integer means the solids are not closed there.
WINDING_SLACK = 0.05
# Up to this many patches each is queried: chaining them costs a pass over every edge, more than a few
# queries (two 100k spheres: 4 patches).
DIRECT_PATCHES = 16
# resolve's inside: |winding number| at least this (1 and more inside, 1/2 beside an open sheet, 0 out).
RESOLVE_INSIDE = 0.75


@dataclass
class Patches:
    label: I64  # (t,) patch per output triangle
    count: int
    w_front: F64  # (p, k) winding number of each solid just in front of (normal side) each patch
    w_back: F64
    coincident_shell_min: I64  # (p,) lowest other shell coincident with the patch, or max int
    shell: I64  # (p,) shell of the patch's representative face
    crossed: I64 | None = None  # (shells,) group of shells joined by crossings (transversal segments)
    # (p,) the patch lies on another face of its own shell (a fold of the shell onto itself, a fill
    # lying on a face), and one of those faces is lower than its own
    layered: B | None = None
    lower_layer: B | None = None
    on_own_face: B | None = None  # (p,) lies on another face of its own shell (any shell, with volume or not)
    # (p,) the bodies whose faces coincide at the patch make its winding numbers on both sides: the
    # bodies behind it and those in front are different ones, each touching the other there
    bodies_apart: B | None = None
    same_way_min: I64 | None = None  # (p,) lowest other shell coincident with the patch facing its way


def find_patches(triangles: I64, source: I64, separators: I64, face_shell: I64) -> tuple[I64, int]:
    """Label triangles by patch: joined across edges with two faces of one shell that are not separators."""
    edges, fe = edge_table(triangles)
    count = np.bincount(fe.ravel(), minlength=len(edges))
    split = count != 2
    if len(separators):
        key = edges[:, 0] * (edges.max() + 1) + edges[:, 1]
        skey = separators[:, 0] * (edges.max() + 1) + separators[:, 1]
        split |= np.isin(key, skey)
    m = len(triangles)
    if m == 0:
        return np.zeros(0, np.int64), 0
    # faces of different input shells meeting at an edge are separate patches
    flat = fe.ravel()
    shells = face_shell[source][np.repeat(np.arange(m), 3)]
    order = np.argsort(flat, kind="stable")  # the half-edges edge by edge, each edge's in face order
    starts = np.cumsum(count) - count
    s_sorted = shells[order]
    lo = np.minimum.reduceat(s_sorted, starts)
    hi = np.maximum.reduceat(s_sorted, starts)
    split |= lo != hi
    # every edge left joins its two faces: the patches are the components of those links (labelled by
    # their first face, whatever the links' order)
    join = starts[~split]
    a, b = order[join] // 3, order[join + 1] // 3
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(m, m))
    n, label = compact_labels(connected_components(graph, directed=False)[1])
    return label, n


def classify_patches(
    coords: F64, triangles: I64, source: I64, label: I64, n_patches: int,
    in_vertices: F64, in_faces: I64, face_solid: I64, face_shell: I64, n_solids: int,
    tol: Tolerances, flags: list[Flag], budget: WorkBudget | None = None, coplanar: I64 | None = None,
    shell_body: I64 | None = None, slab_pairs: SlabPairs | None = None,
) -> Patches:
    """Winding numbers of every solid in front of and behind each patch: queried at one patch of
    each group joined by edge relations (propagate.py) and at every patch that may coincide with
    another face (coplanar (c,2): the input's coplanar pairs), chained to the others. shell_body
    (shells,): the body of each shell (shells joined by crossings), for where bodies touch. slab_pairs:
    the face pairs the narrow phase judged, and found coplanar (see _winding)."""
    tri = coords[triangles]
    e = np.stack([norm3(tri[:, (k + 1) % 3] - tri[:, (k + 2) % 3]) for k in range(3)], axis=1)  # side opposite each corner
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = norm3(cross)
    inradius = area2 / np.maximum(e.sum(axis=1), 1e-300)
    rep = _best_of_each(label, inradius, n_patches)
    q = (tri[rep] * e[rep][:, :, None]).sum(axis=1) / e[rep].sum(axis=1)[:, None]
    nq = cross[rep] / np.maximum(area2[rep], 1e-300)[:, None]
    src_face = source[rep]

    itri = in_vertices[in_faces]
    icross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    if n_patches <= DIRECT_PATCHES:
        rel = edge_relations(coords, triangles[:0], label[:0], face_solid[:0], face_shell[:0], n_solids, tol.face)
    else:
        rel = edge_relations(coords, triangles, label, face_solid[source], face_shell[source], n_solids, tol.face)
    # each patch's jump (w_back - w_front) and coincident shell, as its edges see them: a patch whose
    # edges disagree, or whose point q lies on a coplanar face its edges do not show, is queried
    big = np.iinfo(np.int64).max
    jump = np.zeros((n_patches, n_solids), np.int64)
    jump[rel.patch] = rel.jump
    cmin = np.full(n_patches, big, np.int64)
    cmin[rel.patch] = rel.coincident
    seen = np.zeros(n_patches, bool)
    seen[rel.patch] = True
    coin_at = coincident_faces(q, nq, src_face, itri, face_shell, shell_body, coplanar, tol)
    on_other, on_own = coin_at.on_other, coin_at.on_own
    # the edges show coincidence with other shells only: a layer of the patch's own shell (a fill folded
    # onto a face) needs the query, which names the lowest such face (Table 1's "keep one")
    unsure = ~seen | (on_other != (cmin != big)) | on_own
    unsure[rel.patch[(jump[rel.patch] != rel.jump).any(axis=1) | (cmin[rel.patch] != rel.coincident)]] = True
    pot, query, root = propagate(n_patches, rel, unsure, inradius[rep])
    asked = np.flatnonzero(query)
    base, coin, cmin_q, fmin_q = _winding(q[asked], nq[asked], src_face[asked], itri, face_solid, face_shell,
                                          n_solids, tol, flags, budget, slab_pairs, icross)
    w_front = np.zeros((n_patches, n_solids))
    w_back = np.zeros((n_patches, n_solids))
    w_front[asked] = base - 0.5 * coin
    w_back[asked] = base + 0.5 * coin
    cmin[asked] = cmin_q
    fmin = np.full(n_patches, big, np.int64)  # chained patches lie on no face of their own shell (else queried)
    fmin[asked] = fmin_q
    # the others: their group's root plus the chained differences
    chained = np.flatnonzero(~query)
    w_front[chained] = w_front[root[chained]] + pot[chained]
    w_back[chained] = w_front[chained] + jump[chained]
    off = np.abs(w_front - np.round(w_front)) > WINDING_SLACK
    for i in np.flatnonzero(off.any(axis=1))[:20]:
        flags.append(Flag("winding_not_integer", [int(src_face[i])], pt(q[i]),
                          f"winding numbers {np.round(w_front[i], 3).tolist()}: an input is not closed here"))
    # layers of a shell with volume (a sheet's two sides are its surface, kept as they are)
    on_own = fmin != np.iinfo(np.int64).max
    layered = on_own & _has_volume(itri, face_shell, tol, icross)[face_shell[src_face]]
    front = np.rint(w_front.sum(axis=1))
    back = np.rint(w_back.sum(axis=1))
    apart = (front == coin_at.in_front) & (back == coin_at.behind) & (front >= 1) & (back >= 1)
    return Patches(label=label, count=n_patches, w_front=w_front, w_back=w_back, coincident_shell_min=cmin,
                   shell=face_shell[src_face], layered=layered, lower_layer=layered & (fmin < src_face),
                   on_own_face=on_own, bodies_apart=apart, same_way_min=coin_at.same_way_min)


def _best_of_each(label: I64, score: F64, n: int) -> I64:
    """(n,) the first element of each label 0..n-1 (every one present) with its highest score."""
    best = np.full(n, -np.inf)
    np.maximum.at(best, label, score)
    top = np.flatnonzero(score == best[label])
    first = np.full(n, len(label), np.int64)
    np.minimum.at(first, label[top], top)
    return first


def _has_volume(itri: F64, face_shell: I64, tol: Tolerances, cross: F64 | None = None) -> B:
    """(shells,) the shell encloses more than a slab of the vertex tolerance over its area. cross: the
    faces' edge cross products, when the caller has them."""
    n = int(face_shell.max()) + 1 if len(face_shell) else 0
    if cross is None:
        cross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    six_vol = np.bincount(face_shell, weights=np.einsum("ij,ij->i", itri[:, 0], cross), minlength=n)
    area = np.bincount(face_shell, weights=0.5 * norm3(cross), minlength=n)
    return np.abs(six_vol) / 6.0 > tol.vertex * area


def _winding(
    q: F64, nq: F64, src_face: I64, itri: F64, face_solid: I64, face_shell: I64, n_solids: int,
    tol: Tolerances, flags: list[Flag], budget: WorkBudget | None = None, pairs: SlabPairs | None = None,
    icross: F64 | None = None,
) -> tuple[F64, F64, I64, I64]:
    """Winding number of each solid at the query points, faces in their slab excluded (base), the
    slab faces' signed coverage (coin), the lowest other shell coincident with each point and the
    lowest other face of its own shell coincident with it.

    With pairs (SlabPairs), a face the narrow phase judged to meet the point's face at a real angle is
    never in the point's slab (Table 1 is decided per face pair): a face at a tiny angle, within the
    slab near the common line and not beyond, is summed by its solid angle at every piece of the face,
    so those pieces agree. icross: the faces' edge cross products, when the caller has them.

    Faces near a point are summed exactly (solid angles); clusters of faces far from it (distance
    over FAR_FACTOR × their radius) by their multipole expansion to second order (Jacobson et al.'s
    fast winding number), which is accurate to well under the 1/2 the rounding needs."""
    n_q = len(q)
    m = len(itri)
    base = np.zeros((n_q, n_solids))
    coin = np.zeros((n_q, n_solids))
    cmin = np.full(n_q, np.iinfo(np.int64).max, np.int64)
    fmin = np.full(n_q, np.iinfo(np.int64).max, np.int64)
    if n_q == 0 or m == 0:
        return base, coin, cmin, fmin
    if icross is None:
        icross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    iarea2 = norm3(icross)
    inorm = icross / np.maximum(iarea2, 1e-300)[:, None]
    ioff = np.einsum("ij,ij->i", inorm, itri[:, 0])
    clusters = face_clusters(itri, face_solid, icross)
    order, starts, centre, radius, csolid = (clusters.order, clusters.starts, clusters.centre, clusters.radius,
                                             clusters.group)
    sizes = clusters.sizes
    n_cl = len(sizes)
    block = max(1, WINDING_BLOCK // max(n_cl, 1))
    if budget is not None:
        # predicted work before doing it: far field points x clusters, near field points x faces
        budget.far_field(n_q * n_cl)
        near_total = 0
        for s0 in range(0, n_q, block):
            r = centre[None, :, :] - q[s0:s0 + block, None, :]
            near = np.einsum("bck,bck->bc", r, r) <= (FAR_FACTOR * radius[None, :] + tol.face) ** 2
            near_total += int((near * sizes[None, :]).sum())
        budget.near_field(near_total)
    for s0 in range(0, n_q, block):
        sl = slice(s0, min(n_q, s0 + block))
        qs = q[sl]
        wf, near = far_field(qs, clusters, tol.face)
        for k in range(n_solids):
            base[sl, k] += wf[:, csolid == k].sum(axis=1)
        # exact sums over the near clusters' faces
        bi, ci = np.nonzero(near)
        owner, pos = expand_ranges(starts[ci], sizes[ci])
        pi = bi[owner]
        ti = order[pos]
        if len(ti) == 0:
            continue
        for c0 in range(0, len(ti), WINDING_BLOCK):
            pp, tt = pi[c0:c0 + WINDING_BLOCK], ti[c0:c0 + WINDING_BLOCK]
            qq = qs[pp]
            omega = _solid_angle_pairs(qq, itri, tt) / (4 * np.pi)
            dist = np.einsum("ij,ij->i", qq, inorm[tt]) - ioff[tt]
            slab = (np.abs(dist) <= tol.face) & (iarea2[tt] > 0)
            if pairs is not None:  # judged only where the point's distance put the face in its slab
                cand = np.flatnonzero(slab)
                slab[cand] = pairs.may_coincide(src_face[s0 + pp[cand]], tt[cand], itri, inorm, ioff,
                                                AMBIGUOUS_GAP * tol.face)
            w = np.zeros(len(tt))
            if slab.any():
                si = np.flatnonzero(slab)
                w[si] = plane_coverage(qq[si], itri[tt[si]], inorm[tt[si]], tol)
                ambiguous = (w[si] > 0) & (w[si] < 1) & (w[si] != 0.5)
                for i in si[ambiguous][:20]:
                    flags.append(Flag("winding_ambiguous", [int(src_face[s0 + pp[i]]), int(tt[i])],
                                      pt(qq[i]), "query point on a coplanar vertex"))
            omega = np.where(slab, 0.0, omega)
            sign = np.sign(np.einsum("ij,ij->i", nq[sl][pp], inorm[tt]))
            sol = face_solid[tt]
            idx = (s0 + pp) * n_solids + sol
            base.ravel()[:] += np.bincount(idx, weights=omega, minlength=n_q * n_solids)
            coin.ravel()[:] += np.bincount(idx, weights=w * sign, minlength=n_q * n_solids)
            own = face_shell[src_face[s0 + pp]]
            other = (w > 0) & (face_shell[tt] != own)
            if other.any():
                np.minimum.at(cmin, s0 + pp[other], face_shell[tt[other]])
            layer = (w > 0) & (face_shell[tt] == own) & (tt != src_face[s0 + pp])
            if layer.any():
                np.minimum.at(fmin, s0 + pp[layer], tt[layer])
    return base, coin, cmin, fmin


def _solid_angle_pairs(q: F64, itri: F64, faces: I64) -> F64:
    """Solid angle of triangle itri[faces[i]] seen from q[i], pairwise, SOLID_ANGLE_BLOCK pairs at a
    time (the same values, a block's temporaries at once rather than the whole chunk's)."""
    out = np.empty(len(q))
    for s0 in range(0, len(q), SOLID_ANGLE_BLOCK):
        part = slice(s0, s0 + SOLID_ANGLE_BLOCK)
        out[part] = solid_angle_pairs(q[part], itri[faces[part]])
    return out


def select_faces(patches: Patches, op: str, itself: B | None = None) -> tuple[B, B, B]:
    """Per patch: keep, flip, and dropped-as-coplanar-duplicate, for op in resolve/union/intersection/difference.
    itself (p,): patches where a shell touches itself, kept as contact too (touching_itself; None: none)."""
    inside_f = patches.w_front >= 0.5
    inside_b = patches.w_back >= 0.5
    if op == "resolve":
        # nonzero rule, |w| >= 1: a fold of a shell over itself (a pocket wound -1) is solid, as a slicer
        # fills it; ±1/2 (beside an open sheet) is not inside
        mf = np.abs(patches.w_front.sum(axis=1)) >= RESOLVE_INSIDE
        mb = np.abs(patches.w_back.sum(axis=1)) >= RESOLVE_INSIDE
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
    contact = np.zeros(len(keep), bool)
    none = np.iinfo(np.int64).max
    layered = patches.layered if patches.layered is not None else np.zeros(len(keep), bool)
    lower = patches.lower_layer if patches.lower_layer is not None else np.zeros(len(keep), bool)
    if op == "resolve":
        # outside on both sides: a flat sheet or an inside-out shell in empty space; it encloses
        # nothing of the union but removing it would lose input surface: kept as it is. Not layers of
        # a shell folded onto itself (coincident pieces, wound oppositely in pairs): they bound
        # nothing and are dropped together, as Table 1 drops opposite coincident faces
        keep |= ~mf & ~mb & ~layered & (patches.coincident_shell_min == none)
        contact = touching_contact(patches, itself)
        keep |= contact
    flip = mf & ~mb
    # Table 1: coincident patches that survive are duplicates of each other; keep the lowest shell's,
    # and of one shell's layers the lowest face's (the others were all given its verdict)
    dup = keep & ~contact & ((patches.coincident_shell_min < patches.shell) | lower)
    if patches.same_way_min is not None:
        # a body's side of a contact made by several of its shells' faces (an overlap of crossing
        # shells lying on the other body): one copy, the lowest shell's
        dup |= contact & (patches.same_way_min < patches.shell)
    return keep & ~dup, flip, dup


def touching_contact(patches: Patches, itself: B | None = None) -> B:
    """(p,) patches where bodies touch face to face and nothing else: coincident with another
    shell's patch of opposite orientation, the bodies behind the patch and those in front of it
    different ones (patches.bodies_apart: shells joined by crossings are one body), each side's
    winding number made by the faces at the patch alone. The repair keeps such contact as it is, each
    body its own copy (Table 1 would drop both: the bodies fuse): a print is the same, and the
    input's surface stays where it was. Without bodies_apart: winding number exactly 1 on both
    sides, the two shells not crossing each other elsewhere (patches.crossed). itself (p,): patches
    where a shell touches itself so, contact as well (touching_itself)."""
    other = patches.coincident_shell_min != np.iinfo(np.int64).max
    touches_itself = np.zeros(patches.count, bool) if itself is None else itself
    if patches.bodies_apart is not None:
        return (other & patches.bodies_apart) | touches_itself
    front = np.abs(np.round(patches.w_front.sum(axis=1)))
    back = np.abs(np.round(patches.w_back.sum(axis=1)))
    contact = other & (front == 1) & (back == 1)
    if patches.crossed is not None and contact.any():
        # two shells that also cross (directly or through others) become one body: their contact
        # would be a wall inside it, so it fuses (Table 1)
        i = np.flatnonzero(contact)
        g = patches.crossed
        contact[i] = g[patches.shell[i]] != g[patches.coincident_shell_min[i]]
    return contact | touches_itself


def touching_itself(patches: Patches, of_input: B) -> B:
    """(p,) patches of_input (p,) (made of the input's own surface, not of the repair's fills) lying on
    a layer of their own shell, on no other shell, with winding number 1 on both sides (within
    WINDING_SLACK): the shell touches itself face to face (two slabs joined into one shell, a slot of
    no width), its two layers back to back inside it. Kept as contact between two shells is: fused,
    the input surface would move by the slabs' thickness where the input's own winding number (1, as
    on any contact) does not say it is inside anything (bench/README.md, issue 10's nebulacloud bed).
    A fill lying on a face of its shell is the repair's, not a wall of the input: it fuses (kept, the
    fills' slivers of the unseen seeds' drums and a hollow box made them worse: bench/README.md, contact4)."""
    if patches.on_own_face is None:
        return np.zeros(patches.count, bool)
    other = patches.coincident_shell_min != np.iinfo(np.int64).max
    front = np.abs(np.abs(patches.w_front.sum(axis=1)) - 1.0) <= WINDING_SLACK
    back = np.abs(np.abs(patches.w_back.sum(axis=1)) - 1.0) <= WINDING_SLACK
    return patches.on_own_face & ~other & of_input & front & back
