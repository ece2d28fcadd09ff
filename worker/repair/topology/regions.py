"""How many pieces the input makes once its cracks are bridged: the count a repair's closed
shells should not exceed (a crack closed as a hole on each side instead of matched leaves
two shells where there was one region)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.match.chord import search_radius, widening
from worker.repair.match.footprints import BorderSamples, sample_borders
from worker.repair.tolerances import REGION_MAX_FOOTPRINTS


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
    radius = search_radius(reach, widen, len(keep))
    region = _join_within(fp.points[keep], radius, comp, n_components)
    return len(np.unique(region))


def _join_within(points: np.ndarray, radius: np.ndarray, component: np.ndarray, n_components: int) -> np.ndarray:
    """(n_components,) int64 region of each component, two joined where a point (n, 3) of one lies
    within max(radius_i, radius_j) of a point of the other: the components of ``pairs_within``'s
    pair graph, found without its pairs (a widened curve finds ~r² of them per point, nearly all
    within its own component: 45M and 4.8 GB for one 5k-face printer bed, bench/README.md).

    Borůvka's rounds: a pair of regions within reach of each other holds a point whose nearest
    point of another region is within its own radius, and every other region differs from the
    point's in some bit of its label, so per bit one nearest-neighbour search of the points whose
    label has that bit against a tree of those without it, and back, finds a join wherever one
    exists; rounds go on until none does.
    """
    from scipy.spatial import cKDTree

    region = np.arange(n_components, dtype=np.int64)
    while True:
        _, label = np.unique(region[component], return_inverse=True)
        label = label.ravel()
        join_a, join_b = [], []
        for bit in range(int(label.max(initial=0)).bit_length()):
            has = (label >> bit) & 1 == 1
            for ask, other in ((np.flatnonzero(has), np.flatnonzero(~has)), (np.flatnonzero(~has), np.flatnonzero(has))):
                if not len(ask) or not len(other):
                    continue
                bound = np.nextafter(float(radius[ask].max()), np.inf)  # the tree's bound is strict
                dist, nearest = cKDTree(points[other]).query(points[ask], k=1, distance_upper_bound=bound)
                near = dist <= radius[ask]
                join_a.append(component[ask[near]])
                join_b.append(component[other[nearest[near]]])
        a, b = region[np.concatenate(join_a or [np.zeros(0, np.int64)])], region[np.concatenate(
            join_b or [np.zeros(0, np.int64)])]
        if not np.any(a != b):
            return region
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n_components, n_components))
        region = connected_components(graph, directed=False)[1].astype(np.int64)[region]
