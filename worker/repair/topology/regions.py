"""How many pieces the input makes once its cracks are bridged: the count a repair's closed
shells should not exceed (a crack closed as a hole on each side instead of matched leaves
two shells where there was one region)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.match.chord import pairs_within, widening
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
    pairs = pairs_within(fp.points[keep], reach, widen, fp.tree if len(keep) == len(fp.points) else None)
    a, b = comp[pairs[:, 0]], comp[pairs[:, 1]]
    cross = a != b
    graph = coo_matrix((np.ones(int(cross.sum())), (a[cross], b[cross])), shape=(n_components, n_components))
    return int(connected_components(graph, directed=False)[0])
