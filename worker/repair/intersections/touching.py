"""Edges with four faces or more and pinch vertices in a result, made manifold: each face is joined
across each of its edges to one partner face, and each vertex gets one copy per fan of corners
joined through partners (coincident copies, until the pipeline's separate stage pushes them apart).

Partners: across an edge with two faces, the other one; at a busier edge, the other face of the
same input shell when the shell has two there (solids touching along an edge or face to face:
their faces lie in the same plane, so an order around the edge by angle cannot pair them, their
shell can: then, as before, one vertex per (vertex, sheet of faces so joined), what is left split
by fans of manifold edges), else, where one shell has four faces or more (a fold of the shell crossing itself: an
X through the edge), the face across the empty wedge beside it (the solid quadrants on either
side stay one body through the edge, as the shell that folded was one: pairing across the solid
wedges instead opens a tunnel along the edge, a handle the input did not have); so too at an
edge where some shell has other than two faces, or two running the edge the same way (layers of a
fold). Faces of one triangle twice, back to back, lie at one angle: they are ordered so that the
directions alternate. Where the sheets of the shells are joined through manifold edges (solids
touching along an edge and merging beyond its end) the split goes by fans; a busy edge that the
pairing leaves busy (its pairs' fans joined at both its ends through the busy edges beside it)
takes its other pairing, by wedges for an edge paired by shells, across the other wedges for one
paired by wedges.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .geometry import F64, I64, B, edge_table

# Rounds of swapping the pairing of the busy edges left busy (each round must leave fewer).
SWAP_ROUNDS = 4


def split_touching(vertices: F64, faces: I64, face_shell: I64, across: str = "empty") -> tuple[F64, I64, int]:
    """(vertices, faces, number of vertex copies added); unchanged when every edge has two faces or
    some edge is not touching sheets (an odd count, unbalanced winding: splitting would only hide
    an arrangement error)."""
    if len(faces) == 0:
        return vertices, faces, 0
    edges, fe = edge_table(faces)
    cnt = np.bincount(fe.ravel(), minlength=len(edges))
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel()).astype(np.int64)
    fw = np.bincount(fe.ravel(), weights=forward, minlength=len(edges))
    if (cnt == 2).all() or not ((cnt % 2 == 0) & (2 * fw == cnt)).all():
        return vertices, faces, 0
    sheets = _split_by_sheets(vertices, faces, fe, cnt, face_shell) if _shells_pair(fe, cnt, face_shell, forward) else None
    if sheets is not None and _two_faced(sheets[1]):
        return sheets
    # the shells' sheets joined through manifold edges (solids that touch along an edge and merge
    # beyond its end): split by fans of partners
    memo: dict[tuple[int, bool], list[tuple[int, int]]] = {}  # a busy edge's wedge pairs, by (edge, swapped)
    v, f, stuck = _split_by_fans(vertices, faces, edges, fe, cnt, face_shell, across, np.zeros(len(edges), bool), memo)
    swap = stuck
    for _ in range(SWAP_ROUNDS):
        if not stuck.any():
            break
        # an edge left busy (the pairs' fans joined at both its ends through the pairs of the busy
        # edges beside it) takes its other pairing: the contact line's edges then pair alike
        v2, f2, stuck2 = _split_by_fans(vertices, faces, edges, fe, cnt, face_shell, across, swap, memo)
        if stuck2.sum() >= stuck.sum():
            break
        v, f, stuck = v2, f2, stuck2
        swap = swap ^ stuck
    if stuck.any():
        # some edge still busy (a wedge unpaired: faces not alternating around it; or both pairings
        # leave it busy): the sheets, as before
        return sheets if sheets is not None else _split_by_sheets(vertices, faces, fe, cnt, face_shell)
    return v, f, len(v) - len(np.unique(faces))


def _two_faced(faces: I64) -> bool:
    """Every edge of faces (m,3) has two faces, running it opposite ways."""
    return not _misused_corners(faces)[1].any()


def _misused_corners(faces: I64) -> tuple[I64, B]:
    """(m,3) the edge of each corner (k -> k+1) of faces (m,3), and (m,3) bool: corners whose edge does
    not have exactly two faces running it opposite ways."""
    fe = edge_table(faces)[1]
    forward = faces.ravel() < faces[:, [1, 2, 0]].ravel()
    uses, runs_forward = np.bincount(fe.ravel()), np.bincount(fe.ravel(), weights=forward)
    return fe, (uses[fe] != 2) | (runs_forward[fe] != 1)


def _split_by_fans(vertices: F64, faces: I64, edges: I64, fe: I64, cnt: I64, face_shell: I64, across: str,
                   swap: B, memo: dict[tuple[int, bool], list[tuple[int, int]]]) -> tuple[F64, I64, B]:
    """One vertex copy per fan of corners joined through the partners (swap: (edges,) bool, the busy
    edges paired the other way; memo: the busy edges' pairs found by an earlier round): (vertices,
    faces, (edges,) bool the input edges whose copies do not all have two faces)."""
    partner = _partners(vertices, faces, edges, fe, cnt, face_shell, across, swap, memo)
    fan = _fans(faces, partner)
    _, first, inverse = np.unique(fan, return_index=True, return_inverse=True)
    f = inverse.reshape(-1, 3).astype(np.int64)
    bad = _misused_corners(f)[1]
    stuck = np.zeros(len(edges), bool)
    stuck[fe[bad]] = True
    return vertices[faces.ravel()[first]], f, stuck


def _shells_pair(fe: I64, cnt: I64, face_shell: I64, forward: I64) -> bool:
    """Every busy edge has two faces of each shell there, running it opposite ways (solids touching:
    no X of one shell, and each shell's two faces one sheet around its own wedge)."""
    flat, _, order, g = _corner_groups(fe, cnt, face_shell)
    busy = g >= 0
    return bool(_sheet_groups(g[busy], forward[order][busy]).all())


def _sheet_groups(g: I64, forward: I64) -> np.ndarray:
    """(groups,) bool for corners sorted by group g, each running its edge forward (1) or not (0):
    the group is two faces running the edge opposite ways. Two pieces of one face running the same
    way (one kept as it was, one flipped: an inside-out shell crossing another) bound two wedges."""
    _, start, size = np.unique(g, return_index=True, return_counts=True)
    return (size == 2) & (np.add.reduceat(forward, start) == 1) if len(g) else np.zeros(0, bool)


def _corner_groups(fe: I64, cnt: I64, face_shell: I64) -> tuple[I64, I64, I64, I64]:
    """Corners grouped by edge, and at a busy edge (more than two faces) by (edge, shell): the edge
    of each corner (3m,), its face (3m,), the stable order by group (3m,) and the groups in it."""
    flat = fe.ravel()
    face_of = np.repeat(np.arange(len(fe)), 3)
    busy = cnt[flat] > 2
    group = np.where(busy, flat * (int(face_shell.max()) + 1) + face_shell[face_of], -1 - flat)
    order = np.argsort(group, kind="stable")
    return flat, face_of, order, group[order]


def _split_by_sheets(vertices: F64, faces: I64, fe: I64, cnt: I64, face_shell: I64) -> tuple[F64, I64, int]:
    """Solids touching: one vertex per (vertex, sheet), sheets joined across two-face edges and
    across busier edges to the face of their own shell; what is still not manifold (a shell
    touching itself) split by fans (worker.repair.topology.nonmanifold)."""
    from worker.repair.topology.nonmanifold import split_nonmanifold

    m = len(faces)
    flat, face_of, order, g = _corner_groups(fe, cnt, face_shell)
    fo = face_of[order]
    size = np.bincount(np.unique(g, return_inverse=True)[1])
    first = np.concatenate([[True], g[1:] != g[:-1]])
    link = ~first & np.repeat(size == 2, size)
    a, b = fo[np.flatnonzero(link) - 1], fo[link]
    sheet = connected_components(coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(m, m)),
                                 directed=False)[1].astype(np.int64)
    key = faces * (int(sheet.max()) + 1) + sheet[:, None]
    uniq, inverse = np.unique(key.ravel(), return_inverse=True)
    split = split_nonmanifold(vertices[uniq // (int(sheet.max()) + 1)], inverse.reshape(-1, 3).astype(np.int64))
    return split.vertices, split.faces.astype(np.int64), len(split.vertices) - len(vertices)


def _partners(vertices: F64, faces: I64, edges: I64, fe: I64, cnt: I64, face_shell: I64, across: str,
              swap: B, memo: dict[tuple[int, bool], list[tuple[int, int]]]) -> I64:
    """(m,3) the face across edge k (corner k -> k+1) of each face, -1 where none pairs; at the busy
    edges in swap (edges,) bool the other pairing: by wedges where it would go by shells, across the
    other wedges where it would go by wedges. memo keeps each busy edge's pairs by (edge, swapped):
    the rounds of one split differ only in swap."""
    m = len(faces)
    flat, face_of, order, g = _corner_groups(fe, cnt, face_shell)
    fo, eo = face_of[order], flat[order]
    _, start, size = np.unique(g, return_index=True, return_counts=True)
    # a busy edge pairs by shells when each of its shells has two faces there, running it opposite
    # ways (a shell's two faces the same way are layers of a fold), else by wedges
    by_shell = np.ones(len(edges), bool)
    by_shell[eo[start[size != 2]]] = False
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel())[order]
    pair = start[size == 2]
    by_shell[eo[pair[forward[pair] == forward[pair + 1]]]] = False
    two = start[(size == 2) & by_shell[eo[start]] & ~(swap & (cnt > 2))[eo[start]]]
    a, b, e = fo[two], fo[two + 1], eo[two]
    crowded = np.flatnonzero((~by_shell | swap) & (cnt > 2))
    if len(crowded):
        by_edge = np.argsort(flat, kind="stable")
        first = np.searchsorted(flat[by_edge], crowded)
        wedge: list[tuple[int, int, int]] = []
        for ei, s0 in zip(crowded.tolist(), first.tolist(), strict=True):
            key = (ei, bool(swap[ei]))
            if key not in memo:
                memo[key] = _wedge_pairs_of(vertices, faces, edges[ei], face_of[by_edge[s0:s0 + cnt[ei]]],
                                            face_shell, across, key[1], bool(by_shell[ei]))
            wedge.extend((x, y, ei) for x, y in memo[key])
        if wedge:
            extra = np.asarray(wedge, np.int64)
            a, b, e = (np.concatenate([a, extra[:, 0]]), np.concatenate([b, extra[:, 1]]),
                       np.concatenate([e, extra[:, 2]]))
    partner = np.full((m, 3), -1, np.int64)
    for u, w in ((a, b), (b, a)):
        k = np.argmax(fe[u] == e[:, None], axis=1)
        partner[u, k] = w
    return partner


def _wedge_pairs_of(vertices: F64, faces: I64, edge: I64, fs: I64, face_shell: I64, across: str, swap: bool,
                    by_shell: bool) -> list[tuple[int, int]]:
    """_wedge_pairs at one busy edge; an edge that pairs by shells, swapped: across the wedges whose
    pairs are not the shells' (the shells' pairs where both are, or where the faces do not alternate)."""
    if not swap or not by_shell:
        return _wedge_pairs(vertices, faces, edge, fs, across, swap)
    shells = {frozenset(int(f) for f in fs[face_shell[fs] == s]) for s in np.unique(face_shell[fs]).tolist()}
    for mode in ("empty", "solid"):
        pairs = _wedge_pairs(vertices, faces, edge, fs, mode)
        if pairs and {frozenset(p) for p in pairs} != shells:
            return pairs
    return [(min(p), max(p)) for p in shells]


def _wedge_pairs(vertices: F64, faces: I64, edge: I64, fs: I64, across: str,
                 swap: bool = False) -> list[tuple[int, int]]:
    """Pairs of the faces fs around the edge bounding one empty wedge (across "empty"; "solid": one
    solid wedge): sorted by angle about the edge, each face has the solid behind its normal, on one
    side; consecutive faces whose fronts face each other (or their backs) are joined. Where an empty
    wedge has no width the solid wedges, and swap: the other wedges. Faces not alternating in
    direction: none (not oriented sheets crossing)."""
    i0, i1 = int(edge[0]), int(edge[1])
    a, b = vertices[i0], vertices[i1]
    d = (b - a) / np.linalg.norm(b - a)
    tri = faces[fs]
    other = (tri != i0) & (tri != i1)
    if other.sum() != len(fs):
        return []
    w = vertices[tri[other]] - a
    w -= np.outer(w @ d, d)
    x = w[0] / np.linalg.norm(w[0])
    theta = np.arctan2(w @ np.cross(d, x), w @ x)
    pos = np.argmax(tri == i0, axis=1)
    # running i0 -> i1 the face's normal is d x w (theta + 90 degrees): its solid lies clockwise of it
    forward = tri[np.arange(len(fs)), (pos + 1) % 3] == i1
    order = _alternating_order(theta, forward, tri[other])
    fwd = forward[order]
    if (fwd == np.roll(fwd, 1)).any():
        return []
    # the wedge from order[j] counter-clockwise to order[j + 1] is empty when order[j] runs i0 -> i1
    k = len(fs)
    far = tri[other][order]
    if (fwd & (far == np.roll(far, -1))).any():
        # an empty wedge of no width (one triangle twice, fronts facing: bodies touching face to face)
        # is not paired across: the bodies stay two
        across = "solid"
    if swap:
        across = "solid" if across == "empty" else "empty"
    return [(int(fs[order[j]]), int(fs[order[(j + 1) % k]])) for j in np.flatnonzero(fwd if across == "empty" else ~fwd).tolist()]


def _alternating_order(theta: F64, forward: B, far: I64) -> I64:
    """The faces' order by angle theta (k,), faces on one far vertex far (k,) (one triangle twice,
    back to back: a layer of no thickness, at one angle exactly) put so that the directions forward
    (k,) alternate where they can."""
    order = np.argsort(theta, kind="stable")
    new_run = far[order] != np.roll(far[order], 1)
    if new_run.all() or not new_run.any():
        return order
    # start at a face of its own angle where there is one (its direction sets the rest), else a run's first
    alone = new_run & np.roll(new_run, -1)
    order = np.roll(order, -int(np.argmax(alone if alone.any() else new_run)))
    runs = np.split(order, np.flatnonzero(far[order][1:] != far[order][:-1]) + 1)
    out: list[int] = list(runs[0])
    for run in runs[1:]:
        want = not forward[out[-1]]
        ahead = [int(i) for i in run if forward[i] == want]
        behind = [int(i) for i in run if forward[i] != want]
        while ahead or behind:
            out.extend(ahead[:1] + behind[:1])
            ahead, behind = ahead[1:], behind[1:]
    return np.asarray(out, np.int64)


def _fans(faces: I64, partner: I64) -> I64:
    """(3m,) label per corner (face f, corner j at 3f + j): corners of one vertex joined through the
    partners across the two edges of their face at that vertex, one label per (vertex, fan)."""
    m = len(faces)
    f_idx, k = np.nonzero(partner >= 0)
    g = partner[f_idx, k]
    links = []
    for j in (k, (k + 1) % 3):  # the edge's two corners in f, and the same vertices' corners in g
        vert = faces[f_idx, j]
        pos = np.argmax(faces[g] == vert[:, None], axis=1)
        links.append((3 * f_idx + j, 3 * g + pos))
    a = np.concatenate([x for x, _ in links])
    b = np.concatenate([y for _, y in links])
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(3 * m, 3 * m))
    return connected_components(graph, directed=False)[1].astype(np.int64)
