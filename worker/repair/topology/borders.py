"""Border loops of the (broken) boundary (Barequet & Sharir §4).

Each oriented facet is the formal sum of its directed edges; adding them all up with
e + (−e) = 0 leaves the border edges, here the half-edges whose undirected edge has a
single face. They form edge-disjoint directed cycles running the way their faces run
(face (a, b, c) with border edge a→b ⇒ the loop goes a then b).

Where several border edges leave one vertex (pinches that could not be split, stitching
in later passes) an incoming edge is continued by the outgoing edge of the same fan:
walk around the vertex through the faces, from the incoming edge's face, until the next
border edge. Cycles that still pass a vertex twice are broken into simple ones (§4).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from worker.repair.topology.adjacency import (
    EdgeAdjacency,
    edge_face_adjacency,
    face_edges,
    next_halfedge,
)
from worker.repair.topology.components import connected_labels

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BorderLoops:
    """loops : b arrays (l_i,) int64 — vertices of directed simple cycles; loop i runs
        loops[i][k] → loops[i][(k + 1) % l_i] and starts at its smallest vertex id; loops are
        sorted by (first, second) vertex
    loop_component : (b,) int64 — component of the face owning each loop's first edge
    loop_edges : b arrays (l_i,) int64 — face owning the border edge loops[i][k] → loops[i][k + 1]
    n_split : non-simple cycles broken into simple ones
    n_open : border chains that close no directed cycle (only next to non-orientable or
        non-manifold edges, where the border edges do not balance at a vertex); not in loops
    """

    loops: tuple[np.ndarray, ...]
    loop_component: np.ndarray
    loop_edges: tuple[np.ndarray, ...]
    n_split: int
    n_open: int


def _fan_successors(
    faces: np.ndarray, adj: EdgeAdjacency, is_border: np.ndarray, start: np.ndarray
) -> np.ndarray:
    """For border half-edges ``start`` (k,), the next border half-edge around their end vertex.

    Walks the fan from the face of each incoming edge across consistent manifold edges;
    -1 where the walk meets a non-manifold or inconsistent edge first.
    """
    src = faces.reshape(-1)
    found = np.full(len(start), -1, dtype=np.int64)
    active = np.arange(len(start))
    cur = next_halfedge(start)
    steps = int(np.bincount(src).max()) + 1
    for _ in range(steps):
        hit = is_border[cur]
        found[active[hit]] = cur[hit]
        t = adj.twin[cur]
        go = ~hit & (t >= 0)
        go[go] = src[t[go]] != src[cur[go]]
        active, cur = active[go], next_halfedge(t[go])
        if len(active) == 0:
            break
    return found


def _rank_within(keys: np.ndarray) -> np.ndarray:
    """Position of each element among the equal keys before it, in index order: (k,) int64."""
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    start = np.empty(len(sk), dtype=bool)
    start[:1] = True
    np.not_equal(sk[1:], sk[:-1], out=start[1:])
    group_start = np.maximum.accumulate(np.where(start, np.arange(len(sk)), 0))
    rank = np.empty(len(sk), dtype=np.int64)
    rank[order] = np.arange(len(sk)) - group_start
    return rank


def _successors(faces: np.ndarray, adj: EdgeAdjacency, bh: np.ndarray) -> np.ndarray:
    """Successor of each border half-edge among the border half-edges: (b,) int64, -1 if none."""
    nb = len(bh)
    src_all = faces.reshape(-1)
    src = src_all[bh]
    dst = face_edges(faces)[bh, 1]
    nv = int(faces.max()) + 1
    out_deg = np.bincount(src, minlength=nv)
    in_deg = np.bincount(dst, minlength=nv)
    out_order = np.argsort(src, kind="stable")
    out_first = np.concatenate([[0], np.cumsum(out_deg)[:-1]])

    succ = np.full(nb, -1, dtype=np.int64)
    simple = (out_deg[dst] == 1) & (in_deg[dst] == 1)
    succ[simple] = out_order[out_first[dst[simple]]]

    multi = np.flatnonzero(~simple & (out_deg[dst] > 0))
    if len(multi):
        is_border = np.zeros(len(src_all), dtype=bool)
        is_border[bh] = True
        pos = np.full(len(src_all), -1, dtype=np.int64)
        pos[bh] = np.arange(nb)
        found = _fan_successors(faces, adj, is_border, bh[multi])
        cand = np.where(found >= 0, pos[np.maximum(found, 0)], -1)
        # an outgoing edge claimed twice (only through inconsistent fans) goes to the fallback
        claimed = np.bincount(cand[cand >= 0], minlength=nb)
        cand[(cand >= 0) & (claimed[np.maximum(cand, 0)] > 1)] = -1
        succ[multi] = cand

        # fallback: pair the leftover incoming and outgoing edges of each vertex in index order
        taken = np.zeros(nb, dtype=bool)
        taken[succ[succ >= 0]] = True
        ins = multi[succ[multi] < 0]
        outs = np.flatnonzero(~taken)
        if len(ins) and len(outs):
            kin = dst[ins] * (nb + 1) + _rank_within(dst[ins])
            kout = src[outs] * (nb + 1) + _rank_within(src[outs])
            o = np.argsort(kout)
            at = np.minimum(np.searchsorted(kout[o], kin), len(o) - 1)
            ok = kout[o][at] == kin
            succ[ins[ok]] = outs[o][at[ok]]
    return succ


def _list_positions(succ: np.ndarray, head: np.ndarray, label: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Position of every edge in its cycle counted from the cycle's head (pointer jumping)."""
    nb = len(succ)
    nxt = np.append(succ, nb)
    nxt[:nb][succ == head[label]] = nb
    dist = np.append((nxt[:nb] != nb).astype(np.int64), 0)
    while np.any(nxt[:nb] != nb):
        dist = dist + dist[nxt]
        nxt = nxt[nxt]
    return length[label] - 1 - dist[:nb]


def _split_at_repeats(verts: list[int], owners: list[int]) -> list[tuple[list[int], list[int]]]:
    """Break a closed walk into simple cycles at its repeated vertices (§4)."""
    pieces = []
    stack_v: list[int] = []
    stack_f: list[int] = []
    where: dict[int, int] = {}
    for v, fc in zip(verts, owners, strict=True):
        if v in where:
            p = where[v]
            for u in stack_v[p:]:
                del where[u]
            pieces.append((stack_v[p:], stack_f[p:]))
            del stack_v[p:], stack_f[p:]
        where[v] = len(stack_v)
        stack_v.append(v)
        stack_f.append(fc)
    pieces.append((stack_v, stack_f))
    return pieces


def _rotate_to_min(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = int(np.argmin(v))
    return np.roll(v, -k), np.roll(f, -k)


def find_border_loops(
    faces: np.ndarray, component: np.ndarray, adjacency: EdgeAdjacency | None = None
) -> BorderLoops:
    """Border edges (single-face edges) chained into directed simple cycles (§4).

    faces : (m, 3) int64 — consistently oriented where possible
    component : (m,) int64 — component id of each face (orient_faces(...).component)
    adjacency : ``edge_face_adjacency(faces)``, if the caller has it already
    """
    f = np.asarray(faces, dtype=np.int64)
    comp = np.asarray(component, dtype=np.int64)
    empty = BorderLoops((), np.zeros(0, np.int64), (), 0, 0)
    if len(f) == 0:
        return empty
    adj = adjacency or edge_face_adjacency(f)
    bh = np.flatnonzero(adj.halfedge_count == 1)
    if len(bh) == 0:
        return empty
    nb = len(bh)
    src = f.reshape(-1)[bh]
    succ = _successors(f, adj, bh)

    n_lab, lab = connected_labels(np.arange(nb), np.where(succ >= 0, succ, np.arange(nb)), nb)
    open_lab = np.zeros(n_lab, dtype=bool)
    open_lab[lab[succ < 0]] = True
    n_open = int(open_lab.sum())
    if n_open:
        log.debug("%d border chains close no cycle", n_open)
        keep = ~open_lab[lab]
        new_index = np.cumsum(keep) - 1
        bh, src, lab = bh[keep], src[keep], lab[keep]
        succ = new_index[succ[keep]]
        _, lab = np.unique(lab, return_inverse=True)
        n_lab = int(lab.max()) + 1 if len(lab) else 0
        nb = len(bh)
        if nb == 0:
            return BorderLoops((), np.zeros(0, np.int64), (), 0, n_open)

    idx = np.arange(nb)
    min_src = np.full(n_lab, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(min_src, lab, src)
    at_min = src == min_src[lab]
    head = np.full(n_lab, nb, dtype=np.int64)
    np.minimum.at(head, lab[at_min], idx[at_min])
    length = np.bincount(lab, minlength=n_lab)
    position = _list_positions(succ, head, lab, length)

    loop_order = np.lexsort((src[succ[head]], min_src))
    loop_rank = np.empty(n_lab, dtype=np.int64)
    loop_rank[loop_order] = np.arange(n_lab)
    order = np.lexsort((position, loop_rank[lab]))
    seq_v = src[order]
    seq_f = bh[order] // 3
    ends = np.cumsum(length[loop_order])
    begins = ends - length[loop_order]
    spans = list(zip(begins.tolist(), ends.tolist(), strict=True))
    loops_v = [seq_v[a:b] for a, b in spans]
    loops_f = [seq_f[a:b] for a, b in spans]
    loop_component = comp[seq_f[begins]]

    # a cycle is non-simple when one of its vertices starts two of its edges
    nv = int(f.max()) + 1
    svk = np.sort(lab * nv + src)
    repeated = np.unique(svk[1:][svk[1:] == svk[:-1]] // nv)
    n_split = len(repeated)
    if n_split:
        nonsimple = set(loop_rank[repeated].tolist())
        out_v: list[np.ndarray] = []
        out_f: list[np.ndarray] = []
        for i, (lv, lf) in enumerate(zip(loops_v, loops_f, strict=True)):
            if i not in nonsimple:
                out_v.append(lv)
                out_f.append(lf)
                continue
            for pv, pf in _split_at_repeats(lv.tolist(), lf.tolist()):
                rv, rf = _rotate_to_min(np.array(pv, np.int64), np.array(pf, np.int64))
                out_v.append(rv)
                out_f.append(rf)
        resort = sorted(range(len(out_v)), key=lambda i: (int(out_v[i][0]), int(out_v[i][1])))
        loops_v = [out_v[i] for i in resort]
        loops_f = [out_f[i] for i in resort]
        loop_component = comp[np.array([lf[0] for lf in loops_f], dtype=np.int64)]
        log.debug("broke %d non-simple border cycles into simple ones", n_split)

    return BorderLoops(tuple(loops_v), loop_component, tuple(loops_f), n_split, n_open)
