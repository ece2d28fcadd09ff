"""What the fills of one ``fill_holes`` call share: the settings and mesh every fill reads
(``FillContext``) and the fill of one loop (``Fill``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.holes.edges import MeshEdges

# Methods of the patches that lie on a surface fitted through the loop itself: determined by
# the input, not made up (the refusal of invented shells does not count them as added area).
SURFACE_METHODS = (
    "dp_plane", "dp_refined_plane", "dp_refined_sphere", "dp_refined_cylinder", "dp_refined_cone", "dp_refined_faces",
)


@dataclass(frozen=True)
class FillContext:
    """The input of one ``fill_holes`` call, as every fill reads it.

    vertices : (n, 3) float64 input vertices; mesh : edges and faces around the loops (it
    records each fill as it is added); weights : (w_A, w_P, w_R) of the DP's F (§8);
    max_dp_vertices : larger loops are split before the DP (§7); fair_min_vertices : loops
    this large get a refined patch; budget_per_vertex : a refined patch of l loop vertices
    gets at most this many·l new vertices.
    """

    vertices: np.ndarray
    mesh: MeshEdges
    weights: tuple[float, float, float]
    max_dp_vertices: int
    fair_min_vertices: int
    budget_per_vertex: float


@dataclass(frozen=True)
class Fill:
    """The patch closing one loop (or a band or planar face of several, on its first loop)."""

    loop: np.ndarray  # the loop as filled (repeated consecutive indices dropped)
    faces: np.ndarray  # (t, 3) global indices
    points: np.ndarray  # (p, 3) new vertices, numbered from the ``first_new`` the fill was made with
    method: str
    note: str | None
