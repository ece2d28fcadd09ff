"""Membership propagated across the edges where patches meet (paper, "Propagation of membership
information"): one point-in-solid query per connected group of patches instead of one per patch.

Around an edge, the winding number of each solid is constant in each sector between the faces
through the edge and changes by one across each face, down when crossing it from back to front.
Sorting the faces around the edge by angle therefore gives every patch's front winding number
relative to its neighbours' (integers), which is the paper's inside/outside tag carried across
cut edges ("s · n_t > 0: the contour is outside the transversal object"). The relations are
chained from one queried root per connected group; a group whose relations disagree somewhere
(a cycle that does not sum to zero) is queried patch by patch instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from .geometry import F64, I64, B, edge_table

# Faces around an edge whose apexes lie within the face tolerance of each other's half-plane are
# one sheet (coincident faces of touching or overlapping solids); a gap up to this many times the
# face tolerance is ambiguous, and the edge gives no relation.
AMBIGUOUS_GAP = 10.0


@dataclass(frozen=True)
class Relations:
    """w_front[b[r]] - w_front[a[r]] == delta[r] (r, solids) for patches a, b meeting at an edge; and
    for every patch side seen at such an edge (patch[s]): w_back - w_front (jump[s], (s, solids)) and
    the lowest shell (other than its own) coincident with it there (coincident[s], or max int)."""

    a: I64
    b: I64
    delta: I64
    patch: I64
    jump: I64
    coincident: I64


def edge_relations(coords: F64, triangles: I64, label: I64, tri_solid: I64, tri_shell: I64, n_solids: int,
                   tol_face: float) -> Relations:
    """Relations between the patches around every edge where two patches meet and the faces around
    it are well ordered: apexes further than tol_face from the edge's line, sheets (faces within
    tol_face of one another, coincident) clearly apart, each solid's crossings summing to zero
    around the edge, as they do where the solid is closed."""
    z = np.zeros(0, np.int64)
    empty = Relations(z, z, np.zeros((0, n_solids), np.int64), z, np.zeros((0, n_solids), np.int64), z)
    if len(triangles) == 0:
        return empty
    edges, fe = edge_table(triangles)
    flat = fe.ravel()
    order = np.argsort(flat, kind="stable")
    e_sorted = flat[order]
    starts = np.flatnonzero(np.concatenate([[True], e_sorted[1:] != e_sorted[:-1]]))
    counts = np.diff(np.concatenate([starts, [len(e_sorted)]]))
    lab = label[order // 3]
    mixed = np.minimum.reduceat(lab, starts) != np.maximum.reduceat(lab, starts)
    sel = order[np.repeat(mixed, counts)]
    if len(sel) == 0:
        return empty
    t, k = sel // 3, sel % 3
    e_id = flat[sel]
    # edge k of a triangle runs from corner k to k+1; its apex is corner k+2
    p, q = coords[edges[e_id, 0]], coords[edges[e_id, 1]]
    u = q - p
    u /= np.maximum(np.linalg.norm(u, axis=1), 1e-300)[:, None]
    d = coords[triangles[t, (k + 2) % 3]] - p
    d -= np.einsum("ij,ij->i", d, u)[:, None] * u
    reach = np.linalg.norm(d, axis=1)
    # a frame across each edge from its direction alone, so every face of the edge uses the same one
    axis = np.eye(3)[np.argmin(np.abs(u), axis=1)]
    x = np.cross(u, axis)
    x /= np.maximum(np.linalg.norm(x, axis=1), 1e-300)[:, None]  # zero only for an edge of no length
    y = np.cross(u, x)
    theta = np.arctan2(np.einsum("ij,ij->i", d, y), np.einsum("ij,ij->i", d, x))
    tri = coords[triangles[t]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    # +1: the face's front is the side of increasing angle (u x d points along the turn)
    sigma = np.sign(np.einsum("ij,ij->i", normal, np.cross(u, d))).astype(np.int64)
    good = (reach > tol_face) & (sigma != 0)
    by = np.lexsort((theta, e_id))
    t, e_id, theta, sigma, good, reach = t[by], e_id[by], theta[by], sigma[by], good[by], reach[by]
    n = len(t)
    g_start = np.flatnonzero(np.concatenate([[True], e_id[1:] != e_id[:-1]]))
    g_count = np.diff(np.concatenate([g_start, [n]]))
    group = np.repeat(np.arange(len(g_start)), g_count)
    last = g_start + g_count - 1
    # the gap before each face (from the previous one, cyclically), as a distance across at the apexes
    prev = np.arange(n) - 1
    prev[g_start] = last
    gap = theta - theta[prev]
    gap[g_start] += 2 * np.pi
    gap_len = gap * np.minimum(reach, reach[prev])
    new_sheet = gap_len > tol_face
    # a sheet across the cut of the angle (the first face and the last) is not followed: no relation
    ok = np.logical_and.reduceat(good, g_start) & (g_count >= 2) & new_sheet[g_start]
    new_sheet[g_start] = True
    ambiguous = (gap_len > tol_face) & (gap_len <= AMBIGUOUS_GAP * tol_face)
    ok &= ~np.logical_or.reduceat(ambiguous, g_start)
    # winding change crossing each sheet in the direction of increasing angle, per solid
    change = np.zeros((n, n_solids), np.int64)
    change[np.arange(n), tri_solid[t]] = -sigma
    sheet = np.cumsum(new_sheet) - 1
    s_start = np.flatnonzero(new_sheet)
    s_change = np.add.reduceat(change, s_start, axis=0)
    after = np.cumsum(s_change, axis=0)
    s_group = group[s_start]
    g_sheet = np.searchsorted(s_start, g_start)  # each group's first sheet
    after -= (after[g_sheet] - s_change[g_sheet])[s_group]
    ok &= ~after[np.searchsorted(s_start, last, side="right") - 1].any(axis=1)
    before = after - s_change
    front = np.where((sigma > 0)[:, None], after[sheet], before[sheet])
    back = np.where((sigma > 0)[:, None], before[sheet], after[sheet])
    # the lowest other shell in each face's sheet
    shell = tri_shell[t]
    big = np.iinfo(np.int64).max
    s_min = np.minimum.reduceat(shell, s_start)
    s_min2 = np.minimum.reduceat(np.where(shell == s_min[sheet], big, shell), s_start)
    other = np.where(shell == s_min[sheet], s_min2[sheet], s_min[sheet])
    keep = ok[group]
    first = g_start[group]
    rel = keep & (np.arange(n) != first)
    return Relations(label[t[first[rel]]], label[t[rel]], front[rel] - front[first[rel]],
                     label[t[keep]], (back - front)[keep], other[keep])


def propagate(n_patches: int, rel: Relations, excluded: B, priority: F64) -> tuple[I64, B, I64]:
    """Potentials (p, solids): w_front of each patch minus that of its group's root; which patches
    must be queried themselves: the roots (highest priority of each connected group), the excluded
    ones, and every patch of a group whose relations disagree; and the root (p,) of each patch."""
    n_solids = rel.delta.shape[1]
    use = ~excluded[rel.a] & ~excluded[rel.b]
    a, b, delta = rel.a[use], rel.b[use], rel.delta[use]
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n_patches, n_patches))
    n_comp, comp = connected_components(graph, directed=False)
    best = np.lexsort((-priority, comp))
    root = best[np.concatenate([[True], comp[best][1:] != comp[best][:-1]])]
    # one breadth-first walk from a virtual node joined to every root
    virtual = n_patches
    ra = np.concatenate([a, np.full(len(root), virtual)])
    rb = np.concatenate([b, root])
    walk = coo_matrix((np.ones(len(ra), np.int8), (ra, rb)), shape=(n_patches + 1, n_patches + 1)).tocsr()
    order, pred = breadth_first_order(walk, virtual, directed=False, return_predecessors=True)
    # the relation each tree edge came by, either way round
    key = np.concatenate([a * (n_patches + 1) + b, b * (n_patches + 1) + a])
    sign = np.concatenate([np.ones(len(a), np.int64), -np.ones(len(a), np.int64)])
    idx = np.concatenate([np.arange(len(a)), np.arange(len(a))])
    srt = np.argsort(key, kind="stable")
    key, sign, idx = key[srt], sign[srt], idx[srt]
    nodes = order[1:]
    parents = pred[nodes]
    tree = parents != virtual
    pos = np.searchsorted(key, parents[tree] * (n_patches + 1) + nodes[tree])
    step = np.zeros((len(nodes), n_solids), np.int64)
    step[tree] = sign[pos][:, None] * delta[idx[pos]]
    pot = np.zeros((n_patches + 1, n_solids), np.int64)
    pot_rows = pot.tolist()
    for node, parent, s in zip(nodes.tolist(), parents.tolist(), step.tolist(), strict=True):
        pot_rows[node] = [pp + ss for pp, ss in zip(pot_rows[parent], s, strict=True)]
    pot = np.asarray(pot_rows, np.int64).reshape(n_patches + 1, n_solids)[:n_patches]
    wrong = (pot[b] - pot[a] != delta).any(axis=1)
    bad = np.zeros(n_comp, bool)
    bad[comp[a[wrong]]] = True
    query = excluded | bad[comp]
    query[root] = True
    root_of = np.empty(n_comp, np.int64)
    root_of[comp[root]] = root
    return pot, query, root_of[comp]
