"""How many pieces the input makes once its cracks are bridged: the count a repair's closed
shells should not exceed (a crack closed as a hole on each side instead of matched leaves
two shells where there was one region)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.match.chord import pairs_within_radius, search_radius, widening
from worker.repair.match.footprints import BorderSamples, sample_borders
from worker.repair.tolerances import REGION_BALL_SAMPLES, REGION_LISTED_BALL, REGION_MAX_FOOTPRINTS

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


def count_crack_regions(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray],
                        loop_component: np.ndarray, n_components: int, *, reach: float,
                        discretization: float, local_epsilon: bool = True,
                        samples: BorderSamples | None = None) -> int:
    """Connected regions of the input across its cracks: components (n_components of them)
    joined where a border footprint (§5.1, step ``discretization``) of one lies within
    ``reach`` of another's — plus the local chord error where matching votes with it
    (``local_epsilon``, ``match.chord``) — whether or not matching paired them.

    vertices : (n, 3) float64; loops : border loops; loop_component : (b,) int64; samples : their
    footprints at ``discretization`` made by the caller already (``sample_borders``).
    """
    if n_components <= 1 or not len(loops):
        return int(n_components)
    vertices = np.asarray(vertices, dtype=np.float64)
    fp = sample_borders(vertices, list(loops), discretization, given=samples).footprints
    keep = np.arange(0, len(fp.points), max(1, len(fp.points) // REGION_MAX_FOOTPRINTS))
    comp = np.asarray(loop_component, dtype=np.int64)[fp.loop[keep]]
    widen = widening(vertices, list(loops), fp)[keep] if local_epsilon else None
    tree = fp.tree if len(keep) == len(fp.points) else None
    region = _join_regions(fp.points[keep], reach, search_radius(reach, widen, len(keep)), comp, n_components, tree)
    return len(np.unique(region))


def _join_regions(points: np.ndarray, reach: float, radius: np.ndarray, component: np.ndarray, n_components: int,
                  tree: cKDTree | None = None) -> np.ndarray:
    """(n_components,) int64 region of each component, two joined where a point (n, 3) of one lies
    within max(radius_i, radius_j) ≥ reach of a point of the other: the components of the graph of
    ``pairs_within``'s pairs. Where a point's search finds few points (the support 3MF's 1,188 open
    pieces: ~25) the pairs are listed. Where it finds many, listing them is what costs (a widened
    curve finds ~r² of them per point, nearly all within its own component: 45M and 4.8 GB for one
    5k-face printer bed, bench/README.md): the pairs within ``reach`` are listed (few, and a soup's
    many components are mostly joined by them); a pair farther apart has a widened end, whose
    search finds it (``_join_within``)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points) if tree is None else tree
    listed = _mean_ball(points, radius, tree) <= REGION_LISTED_BALL
    pairs = pairs_within_radius(points, reach, radius if listed else np.full(len(points), reach), tree)
    region = _merged(np.arange(n_components, dtype=np.int64), component[pairs[:, 0]], component[pairs[:, 1]])
    return region if listed else _join_within(points, radius, np.flatnonzero(radius > reach), component, region)


def _mean_ball(points: np.ndarray, radius: np.ndarray, tree: cKDTree) -> float:
    """The mean count of points within a point's radius, from an even stride of them."""
    sample = np.arange(0, len(points), max(1, len(points) // REGION_BALL_SAMPLES))
    return float(np.mean(tree.query_ball_point(points[sample], radius[sample], return_length=True)))


def _join_within(points: np.ndarray, radius: np.ndarray, wide: np.ndarray, component: np.ndarray,
                 region: np.ndarray) -> np.ndarray:
    """``region`` (n_components,) joined further where a point of ``wide`` lies within its radius of a
    point of another region, by Borůvka's rounds: a region with such a point has one whose nearest
    point of *another* region is within its radius, and every other region differs from the point's
    in some bit of its label, so per bit one nearest-neighbour search of the wide points whose label
    has that bit against a tree of the points without it, and back, finds a join wherever one
    exists; rounds go on until none does."""
    from scipy.spatial import cKDTree

    while len(wide):
        _, label = np.unique(region[component], return_inverse=True)
        label = label.ravel()
        join_a, join_b = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        for bit in range(int(label.max(initial=0)).bit_length()):
            has = (label >> bit) & 1 == 1
            for side in (True, False):
                ask, other = wide[has[wide] == side], np.flatnonzero(has != side)
                if not len(ask) or not len(other):
                    continue
                bound = np.nextafter(float(radius[ask].max()), np.inf)  # the tree's bound is strict
                dist, nearest = cKDTree(points[other]).query(points[ask], k=1, distance_upper_bound=bound)
                near = dist <= radius[ask]
                join_a.append(component[ask[near]])
                join_b.append(component[other[nearest[near]]])
        a, b = np.concatenate(join_a), np.concatenate(join_b)
        if not np.any(region[a] != region[b]):
            break
        region = _merged(region, a, b)
    return region


def _merged(region: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``region`` (n_components,) with the regions of components a (k,) and b (k,) joined pairwise."""
    n = len(region)
    graph = coo_matrix((np.ones(len(a)), (region[a], region[b])), shape=(n, n))
    return connected_components(graph, directed=False)[1].astype(np.int64)[region]
