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
from .coincidence import SlabPairs, coincident_faces
from .flags import Flag, pt
from .geometry import F64, I64, B, compact_labels, edge_table
from .point_winding import winding_at_points
from .propagate import edge_relations, propagate
from .tolerances import Tolerances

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
    the face pairs the narrow phase judged, and found coplanar (see point_winding.winding_at_points)."""
    rep, q, nq, inradius = _query_points(coords, triangles, label, n_patches)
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
    base, coin, cmin_q, fmin_q = winding_at_points(q[asked], nq[asked], src_face[asked], itri, face_solid,
                                                   face_shell, n_solids, tol, flags, budget, slab_pairs, icross)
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
    _flag_not_integer(w_front, src_face, q, flags)
    # layers of a shell with volume (a sheet's two sides are its surface, kept as they are)
    on_own = fmin != np.iinfo(np.int64).max
    layered = on_own & _has_volume(itri, face_shell, tol, icross)[face_shell[src_face]]
    front = np.rint(w_front.sum(axis=1))
    back = np.rint(w_back.sum(axis=1))
    apart = (front == coin_at.in_front) & (back == coin_at.behind) & (front >= 1) & (back >= 1)
    return Patches(label=label, count=n_patches, w_front=w_front, w_back=w_back, coincident_shell_min=cmin,
                   shell=face_shell[src_face], layered=layered, lower_layer=layered & (fmin < src_face),
                   on_own_face=on_own, bodies_apart=apart, same_way_min=coin_at.same_way_min)


def _query_points(coords: F64, triangles: I64, label: I64, n_patches: int) -> tuple[I64, F64, F64, F64]:
    """Per patch: its best triangle (the largest inradius), that triangle's incentre (p,3) and unit
    normal (p,3); and the inradius of every triangle (t,)."""
    tri = coords[triangles]
    e = np.stack([norm3(tri[:, (k + 1) % 3] - tri[:, (k + 2) % 3]) for k in range(3)], axis=1)  # side opposite each corner
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = norm3(cross)
    inradius = area2 / np.maximum(e.sum(axis=1), 1e-300)
    rep = _best_of_each(label, inradius, n_patches)
    q = (tri[rep] * e[rep][:, :, None]).sum(axis=1) / e[rep].sum(axis=1)[:, None]
    nq = cross[rep] / np.maximum(area2[rep], 1e-300)[:, None]
    return rep, q, nq, inradius


def _best_of_each(label: I64, score: F64, n: int) -> I64:
    """(n,) the first element of each label 0..n-1 (every one present) with its highest score."""
    best = np.full(n, -np.inf)
    np.maximum.at(best, label, score)
    top = np.flatnonzero(score == best[label])
    first = np.full(n, len(label), np.int64)
    np.minimum.at(first, label[top], top)
    return first


def _flag_not_integer(w_front: F64, src_face: I64, q: F64, flags: list[Flag]) -> None:
    """A flag for (the first 20 of) the patches whose winding numbers are not whole: an input is open there."""
    off = np.abs(w_front - np.round(w_front)) > WINDING_SLACK
    for i in np.flatnonzero(off.any(axis=1))[:20]:
        flags.append(Flag("winding_not_integer", [int(src_face[i])], pt(q[i]),
                          f"winding numbers {np.round(w_front[i], 3).tolist()}: an input is not closed here"))


def _has_volume(itri: F64, face_shell: I64, tol: Tolerances, cross: F64 | None = None) -> B:
    """(shells,) the shell encloses more than a slab of the vertex tolerance over its area. cross: the
    faces' edge cross products, when the caller has them."""
    n = int(face_shell.max()) + 1 if len(face_shell) else 0
    if cross is None:
        cross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    six_vol = np.bincount(face_shell, weights=np.einsum("ij,ij->i", itri[:, 0], cross), minlength=n)
    area = np.bincount(face_shell, weights=0.5 * norm3(cross), minlength=n)
    return np.abs(six_vol) / 6.0 > tol.vertex * area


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
