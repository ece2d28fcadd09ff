"""Topology of a cleaned mesh (Barequet & Sharir §4): non-manifold vertices split, faces
oriented per component, border loops found, on one edge sort where the faces stay as they are."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.report import Table1, TopologyReport
from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency, face_components
from worker.repair.topology.borders import BorderLoops, find_border_loops
from worker.repair.topology.nonmanifold import SplitResult, split_nonmanifold
from worker.repair.topology.orient import OrientResult, orient_faces

# From this many faces the face components are found beside the split (below, a thread buys nothing).
PARALLEL_MIN_FACES = 100_000


@dataclass(frozen=True)
class TopologyAnalysis:
    """§4 on a cleaned mesh: the split, oriented faces, their border loops and edge adjacency."""

    split: SplitResult
    oriented: OrientResult
    borders: BorderLoops
    adjacency: EdgeAdjacency  # edge_face_adjacency(oriented.faces)
    n_edges: int


def analyze_topology(vertices: np.ndarray, faces: np.ndarray,
                     sorted_ahead: Background[EdgeAdjacency] | None = None) -> TopologyAnalysis:
    """§4 on a cleaned mesh; one edge sort serves every stage that leaves the faces as they are
    (``sorted_ahead``: that sort of ``faces`` under way, as ``clean_soup`` starts it)."""
    adjacency = sorted_ahead.result() if sorted_ahead is not None else edge_face_adjacency(faces)
    # the face components need only the edge sort: on a big mesh found in a thread beside the split
    # (numpy releases the GIL), and used when the split leaves the faces as they are
    components = Background(lambda: face_components(faces, adjacency)) if len(faces) >= PARALLEL_MIN_FACES and core_to_spare() else None
    split = split_nonmanifold(vertices, faces, adjacency)
    found = components.result() if components is not None else None
    if split.nonmanifold_vertices:
        adjacency = edge_face_adjacency(split.faces)
        found = None
    oriented = orient_faces(split.faces, adjacency, found)
    n_edges = len(adjacency.edges)  # reversing faces changes no undirected edge
    if oriented.flipped.any():
        adjacency = edge_face_adjacency(oriented.faces)
    borders = find_border_loops(oriented.faces, oriented.component, adjacency)
    return TopologyAnalysis(split, oriented, borders, adjacency, n_edges)




def topology_report(topo: TopologyAnalysis) -> tuple[TopologyReport, Table1]:
    """The topology fragment of the report and the first columns of the paper's Table 1."""
    split, oriented, loops = topo.split, topo.oriented, topo.borders.loops
    report = TopologyReport(
        components=int(oriented.n_components),
        nonmanifold_edges=int(split.nonmanifold_edges),
        nonmanifold_vertices=int(split.nonmanifold_vertices),
        faces_flipped_for_consistency=int(np.count_nonzero(oriented.flipped)),
        non_orientable_components=int(np.count_nonzero(oriented.non_orientable)),
        borders=len(loops),
        border_points=int(sum(len(loop) for loop in loops)),
        border_loops_split=int(topo.borders.n_split),
    )
    table1 = Table1(vertices=len(split.vertices), edges=topo.n_edges, facets=len(oriented.faces), borders=len(loops),
                    border_points=report.border_points)
    return report, table1
