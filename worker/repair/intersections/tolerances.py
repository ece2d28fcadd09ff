"""Tolerances of the intersection engine, each with the reason for its value.

Segal & Sequin, "Numerical accuracy": every vertex has a tolerance region (a sphere), every
face a slab; a vertex lies in a plane iff its sphere lies inside the slab, clearly off it iff
they are disjoint, and the partly-overlapping case is decided by the centre and signalled.
All lengths here are multiples of one length tolerance ``tol`` (the vertex tolerance), derived
from the data unless the caller passes one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# tol = RELATIVE_TOLERANCE × bounding-box diagonal. float64 round-off of plane distances and
# of a three-plane solve is ~1e-15 of the model size; the paper asks for tolerances 100–1000×
# above round-off (so well-conditioned computations never cross them) and 100–1000× below the
# smallest feature. 1e-9 leaves ~1e5 above round-off and stays 1000× under the 1e-6-of-diagonal
# faithfulness the results are measured at, so snapping never shows in the result.
RELATIVE_TOLERANCE = 1e-9

# Floor in units of the largest coordinate: a part far from the origin has round-off set by
# its coordinates' magnitude, not its size (float64 spacing is 2.2e-16 × |x|).
COORDINATE_ROUNDOFF_FACTOR = 1e4 * 2.220446049250313e-16

# A float32 file (binary STL) knows its coordinates to one float32 step at its largest coordinate,
# however small a coordinate is (its exporter computed them in one frame: prusa_sovol_sv06_bed's
# levels lie that step apart at |z| ~ 6, where float32 itself is 30x finer). The vertex tolerance
# region must hold that uncertainty (paper, "Numerical accuracy": the sphere contains the actual
# vertex location), so the tolerance is raised to RESOLUTION_STEPS such steps: points one step off
# a plane lie in it. Only where that is FEATURE_FACTOR below the narrowest face (the paper's
# 100-1000x below the smallest feature): where both cannot hold the data is ill-conditioned at its
# own resolution and the round-off tolerance above is kept (manifold_twin_7081_left's needle strips
# are narrower than a float32 step; a tolerance between the two, tried on prusa_nebulacloud_bed,
# closed its union but moved input surface by 1.1% of the diagonal, bench/README.md). Where the union
# does not close at the raised tolerance, resolve_intersections tries round-off (a generated filleted
# box's stitched crack pinches at one step and closes at round-off).
RESOLUTION_STEPS = 1.0
FEATURE_FACTOR = 100.0

# Face slab half-width = FACE_FACTOR × tol. A triangle's plane passes through its vertices,
# so its own deviation is round-off; the slab is made wider than the vertex spheres so that
# "in the plane" (sphere inside the slab: |d| <= (FACE_FACTOR - 1) tol) has room.
FACE_FACTOR = 2.0

# New vertex on an edge crossing a plane at angle θ: its tolerance region holds the ellipse
# tol / sin θ (Fig. 19). Above MAX_VERTEX_FACTOR × tol the paper signals a tolerance error
# ("maximum vertex tolerance", 1e-6 against a vertex tolerance of 1e-9 in Fig. 20: 1000×).
MAX_VERTEX_FACTOR = 1000.0

# Points closer than MERGE_FACTOR × tol are one vertex (paper: vertices within tolerance of
# one another are merged). A merged cluster wider than MAX_MERGE_SPAN_FACTOR × tol is a chain
# of merges the paper would flag (the merged tolerance exceeds the maximum).
MERGE_FACTOR = 1.0
MAX_MERGE_SPAN_FACTOR = 4.0

# Broad phase: face boxes are grown by BOX_GROW_FACTOR × tol so that faces touching within
# tolerance (coplanar contact, a vertex on a face) still reach the narrow phase.
BOX_GROW_FACTOR = 2.0

# Reported flags are capped so a pathological mesh gives a bounded report; the total is kept.
MAX_FLAGS = 200


@dataclass(frozen=True)
class Tolerances:
    """The lengths the engine decides with, all derived from one vertex tolerance."""

    vertex: float
    face: float
    max_vertex: float
    merge: float
    box_grow: float

    @classmethod
    def from_length(cls, tol: float) -> Tolerances:
        return cls(vertex=tol, face=FACE_FACTOR * tol, max_vertex=MAX_VERTEX_FACTOR * tol,
                   merge=MERGE_FACTOR * tol, box_grow=BOX_GROW_FACTOR * tol)


def derive_tolerance(diagonal: float, max_abs_coordinate: float) -> float:
    """The vertex tolerance for data of this size: relative to the diagonal, never below round-off."""
    tol = max(RELATIVE_TOLERANCE * diagonal, COORDINATE_ROUNDOFF_FACTOR * max_abs_coordinate)
    return tol if tol > 0.0 else 1e-12


def resolution_tolerance(tol: float, resolution: float, narrowest_face: float) -> float:
    """tol raised to RESOLUTION_STEPS × resolution (how far apart the input's coordinates are known to
    lie) when the narrowest face is FEATURE_FACTOR times wider than that, else tol."""
    raised = RESOLUTION_STEPS * resolution
    return max(tol, raised) if narrowest_face >= FEATURE_FACTOR * raised else tol


def float32_step(vertices: np.ndarray) -> float:
    """One float32 step at the largest coordinate: the resolution of a float32 file's coordinates."""
    return float(np.spacing(np.float32(np.abs(vertices).max()))) if len(vertices) else 0.0
