"""The shared vertex table of the cut: input vertices plus the points the narrow phase found, merged
within tolerance (paper, "Numerical accuracy": vertices that come within tolerance of one another
are merged into one), and the registry of points lying on each input edge (Fig. 12: all uses of an
edge are split at once)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .coplanar import KIND_CROSS
from .endpoints import KIND_EDGE, KIND_VERTEX
from .flags import Flag, pt
from .geometry import F64, I64
from .narrow import NarrowResult
from .tolerances import MAX_MERGE_SPAN_FACTOR, Tolerances


@dataclass
class PointTable:
    """Point ids < n_input are input vertices (after vertex_remap); the rest are new, in ``extra``."""

    vertices: F64
    vertex_remap: I64  # (n,) input vertex -> surviving input vertex
    extra: list[tuple[float, float, float]] = field(default_factory=list)
    edge_points: dict[int, set[int]] = field(default_factory=dict)  # undirected input edge -> point ids on it
    triple: dict[tuple[int, int, int], int] = field(default_factory=dict)
    merged: int = 0

    def coords(self, pid: int) -> F64:
        n = len(self.vertices)
        return self.vertices[pid] if pid < n else np.asarray(self.extra[pid - n])

    def add(self, p: F64) -> int:
        self.extra.append((float(p[0]), float(p[1]), float(p[2])))
        return len(self.vertices) + len(self.extra) - 1

    def all_coords(self) -> F64:
        if not self.extra:
            return self.vertices.copy()
        return np.vstack([self.vertices, np.asarray(self.extra, np.float64)])


def build_points(
    vertices: F64, edges: I64, nr: NarrowResult, tol: Tolerances, flags: list[Flag],
) -> tuple[PointTable, I64, I64]:
    """Merge the segment endpoints; return the table and the point ids (s,) of each segment's two ends."""
    n = len(vertices)
    keys = np.concatenate([nr.key0, nr.key1, nr.hint_a, nr.hint_b]).reshape(-1, 3)
    coords = np.concatenate([nr.p0, nr.p1, nr.hint_pa, nr.hint_pb]).reshape(-1, 3)
    table = PointTable(vertices=vertices, vertex_remap=np.arange(n, dtype=np.int64))
    s = len(nr.seg_f)
    if len(keys) == 0:
        return table, np.zeros(0, np.int64), np.zeros(0, np.int64)
    ukeys, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    ucoords = coords[first]
    is_vert = ukeys[:, 0] == KIND_VERTEX
    ucoords[is_vert] = vertices[ukeys[is_vert, 1]]
    u = len(ukeys)
    tree = cKDTree(ucoords)
    close = tree.query_pairs(tol.merge, output_type="ndarray")
    h = len(nr.hint_a)
    hints = np.column_stack([inverse[2 * s:2 * s + h], inverse[2 * s + h:]]) if h else np.zeros((0, 2), np.int64)
    links = np.concatenate([close.reshape(-1, 2), hints]).astype(np.int64)
    graph = coo_matrix((np.ones(len(links), np.int8), (links[:, 0], links[:, 1])), shape=(u, u))
    _, cluster = connected_components(graph, directed=False)
    # representative per cluster: its lowest input vertex if it holds one (input vertices never move)
    vert_id = np.where(is_vert, ukeys[:, 1], np.iinfo(np.int64).max)
    order = np.lexsort((vert_id, cluster))
    c_sorted = cluster[order]
    heads = order[np.concatenate([[True], c_sorted[1:] != c_sorted[:-1]])]
    rep_of_cluster = np.empty(cluster.max() + 1, np.int64)
    rep_of_cluster[cluster[heads]] = heads
    pid_of_cluster = np.empty(cluster.max() + 1, np.int64)
    for c, head in zip(cluster[heads], heads, strict=True):
        if is_vert[head]:
            pid_of_cluster[c] = ukeys[head, 1]
        else:
            pid_of_cluster[c] = table.add(ucoords[head])
    pid = pid_of_cluster[cluster]
    # input vertices merged into another
    moved = is_vert & (pid != ukeys[:, 1])
    table.vertex_remap[ukeys[moved, 1]] = pid[moved]
    table.merged = int(u - len(heads))
    span = np.linalg.norm(ucoords - ucoords[rep_of_cluster[cluster]], axis=1)
    for i in np.flatnonzero(span > MAX_MERGE_SPAN_FACTOR * tol.vertex)[:50]:
        flags.append(Flag("merge_chain", [], pt(ucoords[i]),
                          f"merged points {float(span[i]):.3g} apart (more than the maximum vertex tolerance)"))
    # edge registry: every edge-crossing key puts its point on that edge (unless it is the edge's end)
    on_edges = [(i, int(ukeys[i, 1])) for i in np.flatnonzero(ukeys[:, 0] == KIND_EDGE)]
    cross = np.flatnonzero(ukeys[:, 0] == KIND_CROSS)  # two edges crossing in a common plane: on both
    on_edges += [(i, int(ukeys[i, c])) for i in cross for c in (1, 2)]
    for i, e in on_edges:
        p = int(pid[i])
        a, b = int(table.vertex_remap[edges[e, 0]]), int(table.vertex_remap[edges[e, 1]])
        if p != a and p != b:
            table.edge_points.setdefault(e, set()).add(p)
    p0 = pid[inverse[:s]]
    p1 = pid[inverse[s:2 * s]]
    for onedge, ok in ((nr.onedge_f, nr.onedge_f >= 0), (nr.onedge_g, nr.onedge_g >= 0)):
        for e, a_, b_ in zip(onedge[ok], p0[ok], p1[ok], strict=True):
            ea, eb = int(table.vertex_remap[edges[e, 0]]), int(table.vertex_remap[edges[e, 1]])
            for p in (int(a_), int(b_)):
                if p != ea and p != eb:
                    table.edge_points.setdefault(int(e), set()).add(p)
    return table, p0.astype(np.int64), p1.astype(np.int64)


def merge_close_points(table: PointTable, seg_p0: I64, seg_p1: I64, interior: dict[int, set[int]],
                       tol: Tolerances) -> tuple[I64, I64, dict[int, set[int]]]:
    """Merge new points (triple points found in different faces, several planes through one point)
    lying within tolerance of another point; input vertices win. Rewrites every registry."""
    n = len(table.vertices)
    if not table.extra:
        return seg_p0, seg_p1, interior
    coords = table.all_coords()
    used = set(int(p) for p in seg_p0) | set(int(p) for p in seg_p1)
    for pts in interior.values():
        used |= pts
    for pts in table.edge_points.values():
        used |= pts
    ids = np.fromiter(sorted(used), np.int64)
    if len(ids) < 2 or ids.max() < n:
        return seg_p0, seg_p1, interior
    close = cKDTree(coords[ids]).query_pairs(tol.merge, output_type="ndarray").reshape(-1, 2)
    close = close[(ids[close[:, 0]] >= n) | (ids[close[:, 1]] >= n)]  # input vertices were merged before
    if len(close) == 0:
        return seg_p0, seg_p1, interior
    graph = coo_matrix((np.ones(len(close), np.int8), (close[:, 0], close[:, 1])), shape=(len(ids), len(ids)))
    _, cluster = connected_components(graph, directed=False)
    rep = np.full(cluster.max() + 1, np.iinfo(np.int64).max)
    np.minimum.at(rep, cluster, ids)
    remap = np.arange(len(coords), dtype=np.int64)
    remap[ids] = rep[cluster]
    table.merged += int((remap[ids] != ids).sum())
    moved = (remap < n) & (np.arange(len(coords)) < n)
    table.vertex_remap = np.where(moved[table.vertex_remap], remap[table.vertex_remap], table.vertex_remap)
    for key, p in list(table.triple.items()):
        table.triple[key] = int(remap[p])
    for e, pts in table.edge_points.items():
        table.edge_points[e] = {int(remap[p]) for p in pts}
    interior = {s: {int(remap[p]) for p in pts} for s, pts in interior.items()}
    return remap[seg_p0], remap[seg_p1], interior
