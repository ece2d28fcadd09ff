"""Fast generalized winding numbers (Barill, Dickson, Schmidt, Levin and Jacobson, "Fast winding
numbers for soups and clouds", 2018): faces grouped into clusters of nearby faces; a cluster far
from a point (beyond FAR_FACTOR of its radius) is summed by its multipole expansion to second
order, the faces of the near ones by their exact solid angles.

Two forms: one grid of clusters of about CLUSTER_FACES faces (``face_clusters``, ``far_field``: the
engine's classification, ``point_winding.winding_at_points``, whose few query points each test every cluster), and a tree of nested
grid cells (``fast_winding_numbers``: many query points on the surface, each descending only into
the cells near it; faces longer than a leaf cell are split first, which leaves the sum unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import norm3

from .geometry import F64, I64, expand_ranges

# Query points x clusters (or point-face pairs) evaluated per block (bounds memory).
WINDING_BLOCK = 1_000_000
# Faces per cluster (per leaf cell of the tree, on average over a surface), and the distance (in
# cluster radii) beyond which a cluster is summed by its expansion instead of face by face.
CLUSTER_FACES = 32
FAR_FACTOR = 3.0
# Query points descending the tree together (bounds memory: points x near cells x 8 children).
TREE_POINTS = 8192
# Levels of the tree at most below the whole box, and faces per cell beyond which a cell is split.
MAX_DEPTH = 16
LEAF_FACES = 8
SPLIT_FRACTION = 1 / 32


@dataclass(frozen=True)
class FaceClusters:
    """Cluster c is faces order[starts[c]:starts[c+1]] of one group (a solid), with its area-weighted
    centre (c, 3), radius (c,) (its farthest vertex), area vector (c, 3), second moment (c, 3, 3)
    about its centre, and group (c,)."""

    order: I64
    starts: I64
    centre: F64
    radius: F64
    area_vector: F64
    second: F64
    group: I64

    @property
    def sizes(self) -> I64:
        return np.diff(self.starts)


def face_clusters(tri: F64, face_group: I64, cross: F64 | None = None) -> FaceClusters:
    """Clusters of about CLUSTER_FACES faces of tri (m, 3, 3): cells of one grid over the faces'
    centroids, never mixing two groups (face_group (m,)). cross (m, 3): the faces' edge cross
    products (tri[:, 1] - tri[:, 0]) x (tri[:, 2] - tri[:, 0]), when the caller has them."""
    lo = np.array([tri[:, :, k].min() for k in range(3)])  # columns: numpy's reductions over axes of 3 are slow
    hi = np.array([tri[:, :, k].max() for k in range(3)])
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    cell = diag * np.sqrt(CLUSTER_FACES / max(len(tri), 1))
    cen = centroids(tri)
    ijk = np.floor((cen - lo) / cell).astype(np.int64)
    dims = np.array([ijk[:, k].max() for k in range(3)]) + 1
    return _clusters_by_key(tri, face_group, face_group * int(dims.prod()) + _cell_key(ijk, dims), cen, cross)


def centroids(tri: F64) -> F64:
    """(m, 3) ``tri.mean(axis=1)`` of tri (m, 3, 3): the same sum in the same order, ((a + b) + c) / 3."""
    return (tri[:, 0] + tri[:, 1] + tri[:, 2]) / 3  # type: ignore[no-any-return]


def _cell_key(ijk: I64, dims: I64) -> I64:
    return ijk[:, 0] + dims[0] * (ijk[:, 1] + dims[1] * ijk[:, 2])  # type: ignore[no-any-return]


def _clusters_by_key(tri: F64, face_group: I64, key: I64, cen: F64 | None = None,
                     cross: F64 | None = None) -> FaceClusters:
    """One cluster per distinct key (m,), in key order, with its expansion. Each cluster's sums run
    over its faces in the order of their index (bincount over the faces as they are: the order the
    stable sort by key leaves them in), cen and cross: the faces' centroids and edge cross products."""
    m = len(tri)
    cen = centroids(tri) if cen is None else cen
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.concatenate([[0], np.flatnonzero(ks[1:] != ks[:-1]) + 1, [m]])
    n_cl = len(starts) - 1
    cl = np.empty(m, np.int64)  # the cluster of each face
    cl[order] = np.repeat(np.arange(n_cl), np.diff(starts))
    avec = 0.5 * (np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) if cross is None else cross)
    area = norm3(avec)

    def summed(w: F64) -> F64:
        return np.bincount(cl, weights=w, minlength=n_cl).astype(np.float64)

    wsum = summed(area)
    plain: F64 = np.stack([summed(cen[:, k]) for k in range(3)], axis=1)
    plain = plain / np.diff(starts).astype(np.float64)[:, None]
    weighted = np.stack([summed(cen[:, k] * area) for k in range(3)], axis=1)
    centre = np.where(wsum[:, None] > 0, weighted / np.maximum(wsum, 1e-300)[:, None], plain)
    at = centre[cl]
    reach = np.maximum(np.maximum(norm3(tri[:, 0] - at), norm3(tri[:, 1] - at)), norm3(tri[:, 2] - at))
    radius = np.maximum.reduceat(reach[order], starts[:-1]) if m else np.zeros(0)
    nvec: F64 = np.stack([summed(avec[:, k]) for k in range(3)], axis=1)
    rel = cen - at
    second = np.zeros((n_cl, 3, 3))
    for a in range(3):
        for b in range(3):
            second[:, a, b] = summed(rel[:, a] * avec[:, b])
    return FaceClusters(order.astype(np.int64), starts.astype(np.int64), centre, radius, nvec, second,
                        face_group[order[starts[:-1]]].astype(np.int64))


def far_field(q: F64, clusters: FaceClusters, margin: float) -> tuple[F64, np.ndarray]:
    """Winding number (b, c) of each cluster at each point q (b, 3) by its expansion, 0 at the near
    ones, and near (b, c) bool: within FAR_FACTOR of the cluster's radius, plus margin."""
    r = clusters.centre[None, :, :] - q[:, None, :]  # (b, c, 3)
    d2 = np.einsum("bck,bck->bc", r, r)
    near = d2 <= (FAR_FACTOR * clusters.radius[None, :] + margin) ** 2
    far = ~near
    d = np.sqrt(np.where(far, d2, 1.0))
    inv3 = 1.0 / d ** 3
    second = clusters.second
    w1 = np.einsum("bck,ck->bc", r, clusters.area_vector) * inv3
    w2 = (np.einsum("cii->c", second)[None, :] * inv3
          - 3.0 * (np.einsum("bci,cij->bcj", r, second) * r).sum(axis=2) * inv3 / d2)
    return np.where(far, (w1 + w2) / (4 * np.pi), 0.0), near


def _expansion_pairs(q: F64, c: FaceClusters, idx: I64) -> F64:
    """far_field's expansion for the (point q[i], cluster idx[i]) pairs."""
    r = c.centre[idx] - q
    d2 = np.einsum("ik,ik->i", r, r)
    inv3 = 1.0 / (d2 * np.sqrt(d2))
    second = c.second[idx]
    w1 = np.einsum("ik,ik->i", r, c.area_vector[idx]) * inv3
    w2 = np.einsum("ikk->i", second) * inv3 - 3.0 * np.einsum("ij,ijk,ik->i", r, second, r) * inv3 / d2
    return (w1 + w2) / (4 * np.pi)  # type: ignore[no-any-return]


@dataclass(frozen=True)
class _Tree:
    """Nested grid cells, level 0 the whole box, each cell of a level split in eight on the next
    while it holds more than CLUSTER_FACES faces. For each cluster c of a level: leaf[c] (no
    children), else its children, clusters of the next level,
    children[children_start[c]:children_start[c] + children_count[c]]."""

    levels: list[FaceClusters]
    leaf: list[np.ndarray]
    children: list[I64]
    children_start: list[I64]
    children_count: list[I64]
    tri: F64  # the faces, long ones split
    group: I64


def _build_tree(tri: F64, group: I64) -> _Tree:
    lo, hi = tri.min(axis=(0, 1)), tri.max(axis=(0, 1))
    extent = float((hi - lo).max()) or 1.0
    tri, group = _split_long(tri, group, float(np.linalg.norm(hi - lo)) * SPLIT_FRACTION)
    ijk = np.minimum(np.floor((tri.mean(axis=1) - lo) / (extent / 2 ** MAX_DEPTH)), 2 ** MAX_DEPTH - 1).astype(np.int64)
    levels: list[FaceClusters] = []
    leaves: list[np.ndarray] = []
    children: list[I64] = []
    starts: list[I64] = []
    counts: list[I64] = []
    active = np.arange(len(tri))
    cluster_of_face = np.zeros(len(tri), np.int64)
    for level in range(MAX_DEPTH + 1):
        cell = ijk[active] >> (MAX_DEPTH - level)
        dims = np.full(3, 1 << level, np.int64)
        c = _clusters_by_key(tri[active], group[active], group[active] * int(dims.prod()) + _cell_key(cell, dims))
        c = FaceClusters(active[c.order], c.starts, c.centre, c.radius, c.area_vector, c.second, c.group)
        if levels:  # each new cluster's parent: the cluster of its first face one level up, gathered by parent
            parent = cluster_of_face[c.order[c.starts[:-1]]]
            by_parent = np.argsort(parent, kind="stable")
            children.append(by_parent.astype(np.int64))
            counts.append(np.bincount(parent, minlength=len(levels[-1].sizes)).astype(np.int64))
            starts.append(np.searchsorted(parent[by_parent], np.arange(len(levels[-1].sizes))).astype(np.int64))
        cluster_of_face[c.order] = np.repeat(np.arange(len(c.sizes)), c.sizes)
        leaf = (c.sizes <= LEAF_FACES) | (level == MAX_DEPTH)
        levels.append(c)
        leaves.append(leaf)
        active = np.sort(c.order[np.repeat(~leaf, c.sizes)])
        if len(active) == 0:
            break
    return _Tree(levels, leaves, children, starts, counts, tri, group)


def _split_long(tri: F64, group: I64, longest: float) -> tuple[F64, I64]:
    """Faces with an edge over ``longest`` halved across their longest edge until none is: the same
    surface, so the same winding number everywhere."""
    done_tri, done_group = [], []
    while len(tri):
        edge = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)  # edge k runs corner k -> k+1
        long = edge.max(axis=1) > longest
        done_tri.append(tri[~long])
        done_group.append(group[~long])
        tri, group, edge = tri[long], group[long], edge[long]
        # corners rolled so that the longest edge runs corner 0 -> 1, then split at its midpoint
        k = edge.argmax(axis=1)
        rolled = tri[np.arange(len(tri))[:, None], (k[:, None] + np.arange(3)) % 3]
        mid = 0.5 * (rolled[:, 0] + rolled[:, 1])
        first = np.stack([rolled[:, 0], mid, rolled[:, 2]], axis=1)
        second = np.stack([mid, rolled[:, 1], rolled[:, 2]], axis=1)
        tri, group = np.concatenate([first, second]), np.concatenate([group, group])
    return np.concatenate(done_tri), np.concatenate(done_group)


def fast_winding_numbers(points: F64, tri: F64, face_group: I64 | None = None, n_groups: int = 1,
                         far_factor: float = FAR_FACTOR) -> F64:
    """Winding number (p, n_groups) of each group of the triangles tri (t, 3, 3) (face_group (t,),
    all one group when None) at each point (p, 3). Descends the tree from the whole box: a cell
    farther than FAR_FACTOR of its radius is summed by its expansion, a near one by its children,
    a near leaf by the exact solid angles of its faces."""
    out = np.zeros((len(points), n_groups))
    if len(points) == 0 or len(tri) == 0:
        return out
    group = np.zeros(len(tri), np.int64) if face_group is None else np.asarray(face_group, np.int64)
    tree = _build_tree(tri, group)
    for s0 in range(0, len(points), TREE_POINTS):
        q = points[s0:s0 + TREE_POINTS]
        w = out[s0:s0 + len(q)]
        point = np.repeat(np.arange(len(q)), len(tree.levels[0].sizes))
        cluster = np.tile(np.arange(len(tree.levels[0].sizes)), len(q))
        exact_point, exact_face = [], []
        for level, c in enumerate(tree.levels):
            r = c.centre[cluster] - q[point]
            near = np.einsum("ik,ik->i", r, r) <= (far_factor * c.radius[cluster]) ** 2
            far = ~near
            w += _summed(point[far], c.group[cluster[far]], _expansion_pairs(q[point[far]], c, cluster[far]), w.shape)
            at_leaf = near & tree.leaf[level][cluster]
            owner, pos = expand_ranges(c.starts[cluster[at_leaf]], c.sizes[cluster[at_leaf]])
            exact_point.append(point[at_leaf][owner])
            exact_face.append(c.order[pos])
            down = near & ~at_leaf
            if level + 1 == len(tree.levels) or not down.any():
                break
            owner, pos = expand_ranges(tree.children_start[level][cluster[down]], tree.children_count[level][cluster[down]])
            point, cluster = point[down][owner], tree.children[level][pos]
        point, face = np.concatenate(exact_point), np.concatenate(exact_face)
        for c0 in range(0, len(face), WINDING_BLOCK):
            pp, ff = point[c0:c0 + WINDING_BLOCK], face[c0:c0 + WINDING_BLOCK]
            w += _summed(pp, tree.group[ff], solid_angle_pairs(q[pp], tree.tri[ff]) / (4 * np.pi), w.shape)
    return out


def _summed(point: I64, group: I64, value: F64, shape: tuple[int, ...]) -> F64:
    """value summed by (point, group) into an array of shape (points, groups)."""
    summed = np.bincount(point * shape[1] + group, weights=value, minlength=shape[0] * shape[1]).astype(np.float64)
    return summed.reshape(shape)


def solid_angle_pairs(q: F64, tri: F64) -> F64:
    """Solid angle of triangle tri[i] seen from q[i] (Van Oosterom & Strackee), pairwise."""
    a = tri[:, 0] - q
    b = tri[:, 1] - q
    c = tri[:, 2] - q
    la, lb, lc = norm3(a), norm3(b), norm3(c)
    det = np.einsum("ik,ik->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ik,ik->i", a, b) * lc + np.einsum("ik,ik->i", a, c) * lb
           + np.einsum("ik,ik->i", b, c) * la)
    return 2.0 * np.arctan2(det, den)
